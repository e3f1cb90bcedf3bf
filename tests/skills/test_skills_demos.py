"""Demo CSV loading (and its errors) and preprocessing."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synth import POSE_HEADER, reach, write_csv

import skills
from skills.preprocess import align, phase, resample, trim_idle
from skills.rotations import continuous_quaternions, exp_map, log_map

GOOD = [f"{0.1 * i},0.3,0,0.2,0,0,0,1,850" for i in range(6)]


def write(tmp_path, lines, name="demo.csv"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_load_file_and_folder(tmp_path):
    write_csv(tmp_path / "a.csv", reach([0.3, 0, 0.2], [0.4, 0.1, 0.1]))
    write_csv(tmp_path / "b.csv", reach([0.3, 0, 0.2], [0.45, 0.1, 0.1], duration=1.5))
    demos = skills.load_demos(tmp_path)
    assert [d.source for d in demos] == [str(tmp_path / "a.csv"), str(tmp_path / "b.csv")]
    assert demos[0].pose and demos[0].dim == 8 and len(demos[0].sha256) == 64
    assert demos[1].duration == pytest.approx(1.5)
    assert len(skills.load_demos(tmp_path / "a.csv")) == 1


def test_columns_in_any_order_and_small_norm_errors_normalised(tmp_path):
    lines = ["gripper,qw,qz,qy,qx,z,y,x,t"] + [f"850,1.01,0,0,0,0.2,0,0.3,{0.1 * i}" for i in range(6)]
    demo = skills.load_demos(write(tmp_path, lines))[0]
    assert np.allclose(np.linalg.norm(demo.y[:, 3:7], axis=1), 1.0)
    assert demo.y[0, 0] == 0.3 and demo.t[-1] == pytest.approx(0.5)


@pytest.mark.parametrize("lines, message", [
    (["t,x,y,z,qx,qy,qz,gripper"] + GOOD, ":1: missing column(s) qw"),
    ([POSE_HEADER] + GOOD[:3] + ["0.1,0.3,0,0.2,0,0,0,1,850"] + GOOD[4:], ":5: time 0.1 does not increase"),
    ([POSE_HEADER] + GOOD[:2] + ["0.2,nan,0,0.2,0,0,0,1,850"] + GOOD[3:], ":4: column x: nan is not a finite"),
    ([POSE_HEADER] + GOOD[:2] + ["0.2,abc,0,0.2,0,0,0,1,850"] + GOOD[3:], ":4: column x: 'abc' is not a number"),
    ([POSE_HEADER] + GOOD[:4] + ["0.4,0.3,0,0.2,0,0,0,2,850"] + GOOD[5:], ":6: quaternion norm 2.000"),
    ([POSE_HEADER] + GOOD[:3], ":4: 3 data rows, at least 5 needed"),
    ([POSE_HEADER] + GOOD[:2] + ["0.2,0.3,0"] + GOOD[3:], ":4: 3 fields, the header has 9"),
    ([], ":1: empty file"),
])
def test_bad_csv_names_file_and_line(tmp_path, lines, message):
    path = write(tmp_path, lines)
    with pytest.raises(skills.DemoError) as err:
        skills.load_demos(path)
    assert str(err.value).startswith(str(path)) and message in str(err.value)


def test_missing_path_and_empty_folder(tmp_path):
    with pytest.raises(skills.DemoError, match="no such file"):
        skills.load_demos(tmp_path / "nope")
    with pytest.raises(skills.DemoError, match="no \\*.csv"):
        skills.load_demos(tmp_path)


def test_from_arrays_checks():
    t = np.linspace(0, 1, 10)
    assert skills.Demo.from_arrays(t, np.sin(t)).dim == 1
    with pytest.raises(skills.DemoError, match="sample 3: time"):
        skills.Demo.from_arrays(np.r_[t[:3], t[2], t[4:]], np.zeros((10, 2)))
    with pytest.raises(skills.DemoError, match="NaN"):
        skills.Demo.from_arrays(t, np.r_[np.zeros(9), np.nan])
    with pytest.raises(skills.DemoError, match="7 or 8 columns"):
        skills.Demo.from_arrays(t, np.zeros((10, 5)), pose=True)


def test_hemisphere_flips():
    q = Rotation.from_rotvec(np.outer(np.linspace(0, 3, 30), [0, 0, 1])).as_quat()
    flipped = q * np.where(np.arange(30) % 3 == 1, -1.0, 1.0)[:, None]
    fixed = continuous_quaternions(flipped)
    assert np.allclose(fixed, q)
    demo = skills.Demo.from_arrays(np.arange(30.0), np.column_stack([np.zeros((30, 3)), flipped]), pose=True)
    assert (np.einsum("ij,ij->i", demo.y[1:, 3:7], demo.y[:-1, 3:7]) > 0).all()


def test_log_exp_maps_are_inverse():
    ref = Rotation.from_rotvec([0.2, -0.4, 1.0])
    rots = Rotation.random(20, random_state=1)
    v = log_map(rots, ref)
    assert np.allclose((exp_map(v, ref).inv() * rots).magnitude(), 0, atol=1e-9)
    assert np.allclose(log_map(ref, ref), 0)


def test_resample_slerp_and_phase():
    demo = skills.Demo.from_arrays([0, 1, 2, 3, 4], np.column_stack([
        np.arange(5.0) / 10, np.zeros((5, 2)), Rotation.from_rotvec(np.outer([0, 0.4, 0.8, 1.2, 1.6], [1, 0, 0])).as_quat(),
        np.full(5, 850.0)]), pose=True)
    fine = resample(demo, 0.5)
    assert len(fine.t) == 9 and np.allclose(fine.y[:, 0], fine.t / 10)
    angles = Rotation.from_quat(fine.y[:, 3:7]).as_rotvec()[:, 0]
    assert np.allclose(angles, 0.4 * fine.t)  # Slerp: constant angular rate between samples
    assert np.allclose(phase(fine.t), np.linspace(0, 1, 9))


def test_trim_idle_keeps_motion_and_gripper_change():
    demo = reach([0.3, 0, 0.2], [0.4, 0.1, 0.1], duration=2.0, rest=1.0, close_at=0.5)
    trimmed = trim_idle(demo)
    assert 1.7 <= trimmed.duration <= 2.05 and len(trimmed.t) < len(demo.t)
    # a grasp while the arm stands still is not idle
    t = np.linspace(0, 3, 31)
    y = np.column_stack([np.zeros((31, 3)), np.tile([0, 0, 0, 1.0], (31, 1)), 850.0 * np.clip(2 - t, 0, 1)])
    assert trim_idle(skills.Demo.from_arrays(t, y, pose=True)).duration == pytest.approx(1.0)


def test_align_demos_of_different_durations():
    demos = [reach([0.3, 0, 0.2], [0.4, 0.1, 0.1], duration=d) for d in (1.0, 2.0)]
    phases, samples = align(demos, 50)
    assert samples.shape == (2, 50, 8)
    assert np.allclose(samples[0, :, :7], samples[1, :, :7], atol=1e-4)  # same shape, different durations
    assert np.allclose(samples[0, :, 7], samples[1, :, 7], atol=10)
