"""Demonstrations and model files hold values a cell can have (red-team D2, D4, D7): a position of 10^30 m
trained a model; a model whose `n_basis` was the string "50", whose `dim` was 10^9 or whose default goal
was 10^30 m away loaded without complaint; and a `.npy` header claiming 10^11 x 6 raised MemoryError. Each
is refused naming the file, the field and the bound. The arm reaches about 0.7 m from its base: a demo or
model position more than 1.5 m away is a unit mistake (millimetres) or garbage."""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

import skills
from bt_runtime.cli.main import main
from skills.demos import MAX_REACH_M

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "data" / "demos" / "pick" / "pick_000.csv"


def demo_with(tmp_path, change) -> Path:
    """The shipped demo pick_000.csv, its data rows (line 2 on) passed through `change(row_index, fields)`."""
    lines = DEMO.read_text().splitlines()
    rows = [",".join(change(i, line.split(","))) for i, line in enumerate(lines[1:])]
    path = tmp_path / "demos" / "pick_000.csv"
    path.parent.mkdir(exist_ok=True)
    path.write_text("\n".join([lines[0], *rows]) + "\n")
    return path


def at(row: int, column: int, value: str):
    return lambda i, fields: [value if (i, k) == (row, column) else f for k, f in enumerate(fields)]


@pytest.mark.parametrize("change, message", [
    (at(400, 1, "1e30"), r"pick_000.csv:402: position \[1e\+30, .*\] is 1e\+30 m from the arm's base, more than 1.5 m"),
    (lambda i, f: [f[0], *(str(float(v) * 1000) for v in f[1:4]), *f[4:]],    # millimetres
     r"pick_000.csv:2: position \[369.094, 0, 197.308\] is 419 m from the arm's base"),
    (at(10, 8, "900"), r"pick_000.csv:12: gripper 900 is outside 0 \(closed\) .. 850 \(open\)"),
    (at(10, 8, "-1"), r"pick_000.csv:12: gripper -1 is outside 0"),
])
def test_an_implausible_demo_value_is_refused_with_its_line(tmp_path, change, message):
    with pytest.raises(skills.DemoError, match=message):
        skills.load_demos(demo_with(tmp_path, change))


def test_train_refuses_a_demo_at_ten_to_the_thirty_metres_and_writes_no_model(tmp_path, capsys):
    demos = demo_with(tmp_path, at(400, 1, "1e30")).parent
    assert main(["train", "pick", "--method", "dmp", "--demos", str(demos), "--out", str(tmp_path / "D.npz")]) == 2
    assert "pick_000.csv:402: position" in capsys.readouterr().err and not (tmp_path / "D.npz").exists()


def test_a_demo_within_the_reach_bound_is_read(tmp_path):
    edge = str(MAX_REACH_M - 0.01)
    (demo,) = skills.load_demos(demo_with(tmp_path, lambda i, f: [f[0], edge, "0", "0", *f[4:]] if i == 0 else f))
    assert demo.y[0, 0] == pytest.approx(MAX_REACH_M - 0.01)


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("models") / "pick_dmp.npz"
    skills.DMP(n_basis=20).fit(skills.load_demos(DEMO)).save(path)
    return path


def rewrite(good: Path, out: Path, meta=None, **arrays) -> Path:
    data = dict(np.load(good))
    doc = json.loads(str(data["__meta__"]))
    for key, value in (meta or {}).items():
        doc["hyperparameters" if key == "n_basis" else key] = (
            {**doc["hyperparameters"], "n_basis": value} if key == "n_basis" else value)
    np.savez(out, **{**data, **arrays, "__meta__": np.array(json.dumps(doc))})
    return out


@pytest.mark.parametrize("meta, arrays, message", [
    ({"n_basis": "50"}, {}, r"dmp n_basis must be an integer, got '50'"),
    ({"dim": 10**9}, {}, r"dim 1000000000 for a pose model, which has 8"),
    ({"dim": "8"}, {}, r"metadata field dim is '8', not of its type"),
    ({"pose": 1}, {}, r"metadata field pose is 1, not of its type"),
    ({}, {"common__default_goal": np.array([1e30, 0, 0.2, 1, 0, 0, 0])},
     r"common__default_goal is 1e\+30 m from the arm's base, more than 1.5 m"),
    ({}, {"common__default_start": np.array([0.3, 2.0, 0.2, 1, 0, 0, 0])}, r"common__default_start is 2.0\d* m"),
    ({}, {"common__gripper_profile": np.full(201, 1e6)}, r"common__gripper_profile leaves 0 .. 850"),
    ({}, {"common__mean_duration": np.array(1e30)}, r"common__mean_duration 1e\+30 s is not in \(0, 2000\]"),
    ({}, {"common__idle_shares": np.array([0.7, 0.6])}, r"common__idle_shares \[0.7, 0.6\] are not two shares"),
])
def test_an_implausible_model_is_refused_naming_the_field(good, tmp_path, meta, arrays, message):
    path = rewrite(good, tmp_path / "bad_dmp.npz", meta, **arrays)
    with pytest.raises(skills.ModelError, match=rf"bad_dmp.npz: {message}"):
        skills.load_model(path)


def test_the_good_model_loads(good):
    assert skills.load_model(good).dim == 8


def test_an_array_header_claiming_more_than_it_holds_is_not_a_model_file(good, tmp_path):
    """D4: 10^11 x 6 floats (4.4 TiB) claimed, 2 400 bytes held: passes the zip directory's size check."""
    path = tmp_path / "claims_dmp.npz"
    shutil.copy(good, path)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**11, 6)})
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("lies.npy", header.getvalue() + bytes(2400))
    with pytest.raises(skills.ModelError, match=r"claims_dmp.npz: not a model file \(.*lies.npy: its header claims "
                                                r"shape \(100000000000, 6\) of float64, 4800000000000 bytes, and it "
                                                r"holds 2400\)"):
        skills.load_model(path)
