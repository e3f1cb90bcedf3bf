"""The learners: reproduction, re-targeting, temporal scaling, exact DMP rollout, GMR, BC, rhythmic, replay."""

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp, trapezoid
from scipy.spatial.transform import Rotation
from scipy.stats import multivariate_normal
from synth import curved_shape, lasa_like, min_jerk, reach, reaches, shake

import skills
from skills import metrics
from skills.demos import load_demos
from skills.gmm import gmr
from skills.preprocess import align, resample_phase, trim_idle


def endpoints(d):
    return (d.y[0, :3], d.y[0, 3:7]), (d.y[-1, :3], d.y[-1, 3:7])


@pytest.fixture(scope="module")
def demos():
    return reaches(6)


def rmse_in_time(traj, demo) -> float:
    """RMSE against the demo at the trajectory's own times (no phase alignment: the time base counts)."""
    ref = np.stack([np.interp(traj.t, demo.t - demo.t[0], col) for col in demo.y.T], axis=1)
    return metrics.rmse(traj.y, ref)


def padded(demo, seconds=1.0, noise=0.0, seed=0):
    """`demo` with `seconds` of idle samples (its first and last, plus `noise`) before and after."""
    dt = demo.t[1] - demo.t[0]
    k = int(round(seconds / dt))
    rng = np.random.default_rng(seed)
    y = np.vstack([demo.y[:1] + rng.normal(0, noise, (k, demo.dim)), demo.y,
                   demo.y[-1:] + rng.normal(0, noise, (k, demo.dim))])
    return skills.Demo.from_arrays(demo.t[0] + dt * np.arange(len(y)), y, source="<padded>")


@pytest.mark.parametrize("cls", [skills.DMP, skills.GMMGMR])
def test_trimmed_fit_keeps_the_time_base(cls):
    # moves at its first sample, slowly, padded with 1 s at rest (measurement noise) each side
    motion_only = curved_shape("s", demos=1)[0]
    demo = padded(motion_only, noise=0.02)
    trimmed = trim_idle(demo)
    for idle in (trimmed.t[0] - demo.t[0], demo.t[-1] - trimmed.t[-1]):  # and the slow start or end
        assert 0.95 <= idle <= 1.0 + 0.06 * motion_only.duration
    dt, ends = demo.t[1] - demo.t[0], {"start": demo.y[0], "goal": demo.y[-1]}
    untrimmed = cls(trim=False, fit_dt=dt).fit([demo]).generate(**ends, duration=demo.duration, dt=dt)
    model = cls(fit_dt=dt).fit([demo])
    recorded = model.generate(**ends, duration=demo.duration, dt=dt, span="recorded")
    motion = model.generate(**ends, dt=dt)
    assert recorded.motion == pytest.approx((trimmed.t[0] - demo.t[0], trimmed.t[-1] - demo.t[0]), abs=dt)
    assert recorded.duration == pytest.approx(demo.duration) and untrimmed.motion == (0.0, untrimmed.t[-1])
    assert motion.duration == pytest.approx(trimmed.duration, abs=dt) and motion.motion == (0.0, motion.t[-1])
    # over the demo's own time the trimmed fit follows the demo as the untrimmed one does (mm)
    assert rmse_in_time(recorded, demo) < max(2 * rmse_in_time(untrimmed, demo), 0.5)
    stretched = cls(fit_dt=dt).fit([demo]).generate(**ends, duration=demo.duration, dt=dt)
    assert rmse_in_time(stretched, demo) > 2 * rmse_in_time(recorded, demo)  # the motion stretched over idle time


@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_default_trim_keeps_the_whole_motion_and_drops_idle_samples(noise):
    """LASA-like demos (slow ends, no idle samples) are kept whole; the same demos padded with 1 s at rest
    each side (exact repeats, or 0.01 mm of noise on a 40 to 70 mm range) lose the padding and keep their
    motion, to within the slow start and end that stays within 0.2 % of the range (old default: cut
    either way)."""
    for demo in lasa_like("s", demos=3, noise=0.01):
        assert trim_idle(demo) is demo
        assert trim_idle(demo, min_idle=0.0).duration < demo.duration - 0.2  # the old default's cut
        idle = padded(demo, noise=noise)
        trimmed = trim_idle(idle)
        assert 0.95 <= trimmed.t[0] - idle.t[0] <= 1.0 + 0.06 * demo.duration
        assert 0.95 <= idle.t[-1] - trimmed.t[-1] <= 1.0 + 0.06 * demo.duration
    # the learners: the default DMP reproduces a LASA-like demo in time as well as untrimmed
    dt = demo.t[1] - demo.t[0]
    runs = {trim: skills.DMP(trim=trim).fit([demo]).generate(start=demo.y[0], goal=demo.y[-1], duration=demo.duration,
                                                              dt=dt) for trim in (True, False)}
    assert rmse_in_time(runs[True], demo) == pytest.approx(rmse_in_time(runs[False], demo), abs=1e-9)


def test_dmp_reproduces_single_demo():
    d = reach([0.3, -0.2, 0.2], [0.45, 0.15, 0.1])
    model = skills.DMP(trim=False).fit([d])
    start, goal = endpoints(d)
    row = metrics.compare(model.generate(start, goal, duration=d.duration), d)
    assert row["RMSE_pos"] < 1e-4 and row["RMSE_ori"] < 0.05 and row["EE_pos"] < 1e-6


@pytest.mark.parametrize("formulation", ["pastor", "classic"])
def test_dmp_new_goals_within_1e4(demos, formulation):
    model = skills.DMP(formulation=formulation).fit(demos)
    rng = np.random.default_rng(3)
    for _ in range(5):
        goal_p = np.array([0.45, 0.15, 0.1]) + rng.uniform(-0.15, 0.15, 3)
        goal_q = Rotation.from_rotvec(rng.uniform(-0.5, 0.5, 3))
        traj = model.generate(start=(np.array([0.3, -0.2, 0.2]), [0, 0, 0, 1]), goal=(goal_p, goal_q.as_quat()))
        assert np.linalg.norm(traj.position[-1] - goal_p) <= 1e-4
        assert (Rotation.from_quat(traj.orientation[-1]).inv() * goal_q).magnitude() < 1e-4
        assert traj.gripper[0] > 800 and traj.gripper[-1] < 250


def test_dmp_pastor_does_not_blow_up_when_start_equals_end():
    """A dimension that starts and ends at the same value (a bump): classic divides by g - y0."""
    t = np.linspace(0, 1, 101)
    y = np.column_stack([t**3 * (10 - 15 * t + 6 * t**2), 0.1 * np.sin(np.pi * t) ** 2])
    demo = skills.Demo.from_arrays(t, y)
    new_goal = [1.0, 0.02]
    peaks = {}
    for form in ("pastor", "classic"):
        traj = skills.DMP(formulation=form, trim=False).fit([demo]).generate(goal=new_goal)
        peaks[form] = np.abs(traj.y[:, 1]).max()
    assert peaks["pastor"] < 0.2  # the bump keeps its size
    assert peaks["classic"] > 10 * peaks["pastor"]  # weights ~ 1/(g - y0) amplify the new offset


def test_dmp_temporal_scaling_keeps_shape(demos):
    model = skills.DMP().fit(demos)
    start, goal = endpoints(demos[0])
    fast, slow = (model.generate(start, goal, duration=d) for d in (1.0, 4.0))
    assert slow.duration == pytest.approx(4.0) and fast.duration == pytest.approx(1.0)
    assert np.abs(resample_phase(fast.as_demo(), 100)[:, :3] - resample_phase(slow.as_demo(), 100)[:, :3]).max() < 1e-3


def test_dmp_rollout_at_least_as_accurate_as_1ms_euler():
    t = np.linspace(0, 1.5, 151)
    demo = skills.Demo.from_arrays(t, np.column_stack([np.sin(2 * t) * t, np.cos(3 * t)]))
    model = skills.DMP(trim=False).fit([demo])
    y0, g, tau = demo.y[0], np.array([1.0, -0.5]), 1.5
    k, d = model._gains
    alpha_s = model.hyperparameters["alpha_s"]

    def rhs(time, state):  # the raw (uncorrected) Pastor system
        y, v = state[:2], state[2:]
        s = np.exp(-alpha_s * time / tau)
        f = (model._basis(np.array([s])) @ model.weights)[0]
        return np.concatenate([v / tau, (k * (g - y) - d * v - k * (g - y0) * s + k * f) / tau])

    grid = np.linspace(0, tau, 151)
    exact = solve_ivp(rhs, (0, tau), np.r_[y0, 0, 0], t_eval=grid, rtol=1e-11, atol=1e-12).y[:2].T
    model.hyperparameters["goal_correction"] = False
    ours = model.rollout(y0, g, tau, grid)
    state, euler = np.r_[y0, 0, 0], [np.r_[y0]]
    for i in range(1, 1501):
        state = state + 1e-3 * rhs((i - 1) * 1e-3, state)
        if i % 10 == 0:
            euler.append(state[:2].copy())
    err_ours, err_euler = np.abs(ours - exact).max(), np.abs(np.array(euler) - exact).max()
    assert err_ours <= err_euler and err_ours < 1e-4


def test_gmr_matches_analytic_two_component_case():
    weights = np.array([0.3, 0.7])
    means = np.array([[0.0, 1.0], [1.0, -1.0]])
    covs = np.array([[[0.2, 0.1], [0.1, 0.3]], [[0.3, -0.2], [-0.2, 0.4]]])
    x = np.linspace(-0.5, 1.5, 7)
    mean, cov = gmr(weights, means, covs, x)
    grid = np.linspace(-8, 8, 40001)
    for xi, m, c in zip(x, mean, cov, strict=True):
        points = np.column_stack([np.full_like(grid, xi), grid])
        p = sum(w * multivariate_normal(mu, s).pdf(points) for w, mu, s in zip(weights, means, covs, strict=True))
        p /= trapezoid(p, grid)
        true_mean = trapezoid(grid * p, grid)
        true_var = trapezoid((grid - true_mean) ** 2 * p, grid)
        assert m[0] == pytest.approx(true_mean, abs=1e-6) and c[0, 0] == pytest.approx(true_var, abs=1e-6)


def test_gmm_reproduces_and_retargets(demos):
    model = skills.GMMGMR(n_components=6).fit(demos)
    start, goal = endpoints(demos[1])
    assert metrics.compare(model.generate(start, goal, duration=demos[1].duration), demos[1])["RMSE_pos"] < 0.025
    new_goal = np.array([0.5, 0.25, 0.05])
    traj = model.generate(start, (new_goal, [0, 0, 0.3, 0.954]))
    assert np.linalg.norm(traj.position[-1] - new_goal) < 1e-6  # the spatial re-targeting ends on the goal
    mean, cov = model.regress(np.linspace(0, 1, 500))
    assert mean.shape == (500, 6) and cov.shape == (500, 6, 6)
    assert (np.linalg.eigvalsh(cov) > 0).all()


@pytest.mark.parametrize("shape", ["s", "loop"])
def test_gmm_is_as_accurate_as_its_raw_regression_and_ends_exactly(shape):
    demos = curved_shape(shape)
    phases, aligned = align(demos, 500)
    mean_demo = aligned.mean(axis=0)
    model = skills.GMMGMR(n_components=8, trim=False).fit(demos)
    traj = model.generate(dt=model.mean_duration / 499)  # at the phases of the mean demo
    assert len(traj) == 500 and np.allclose(traj.y[[0, -1]], mean_demo[[0, -1]], atol=1e-9)  # exact ends
    raw = metrics.rmse(model.regress(phases)[0], mean_demo)
    assert np.linalg.norm(model.regress(phases[:1])[0] - mean_demo[0]) > 0.1  # the raw regression misses
    assert metrics.rmse(traj.y, mean_demo) <= 1.002 * raw  # anchoring: +0.13 % on "loop", -3 % on "s"
    assert model.generate(duration=None).duration == pytest.approx(model.mean_duration, abs=0.01)
    model.hyperparameters["time_factor"] = 1.5  # the time factor: slower, same curve
    slow = model.generate()
    assert slow.duration == pytest.approx(1.5 * model.mean_duration, abs=0.01)
    assert np.abs(resample_phase(slow.as_demo(), 500) - resample_phase(traj.as_demo(), 500)).max() < 0.05


def test_tp_gmm_reaches_new_goals():
    train = reaches(8, seed=2)
    model = skills.GMMGMR(n_components=6, task_parameterized=True).fit(train)
    for held in reaches(3, seed=11):
        start, goal = endpoints(held)
        traj = model.generate(start, goal, duration=held.duration)
        assert np.linalg.norm(traj.position[-1] - goal[0]) < 0.025
        assert metrics.compare(traj, held)["RMSE_pos"] < 0.025


def test_gmm_bic_selects_k(demos):
    model = skills.GMMGMR(max_components=5).fit(demos[:3])
    assert 2 <= model.n_components <= 5


def test_bc_reaches_goal_and_stops(demos):
    model = skills.BehaviorCloning().fit(demos)
    start, goal = endpoints(demos[0])
    traj = model.generate(start, goal)
    assert np.linalg.norm(traj.position[-1] - goal[0]) < 1e-9
    assert traj.duration == pytest.approx(model.mean_duration, abs=0.02)  # the demos' time base, no settling
    assert metrics.compare(traj, demos[0])["RMSE_pos"] < 0.015
    for held in reaches(3, seed=11):  # re-targets to demos it did not see
        start, goal = endpoints(held)
        traj = model.generate(start, goal, duration=held.duration)
        assert np.linalg.norm(traj.position[-1] - goal[0]) < 1e-9 and traj.duration == pytest.approx(held.duration)
        assert metrics.compare(traj, held)["RMSE_pos"] < 0.015
    far_goal = goal[0] + [0.3, 0.3, 0.3]  # far outside the demos: reached, without leaving the region
    far = model.generate(start, (far_goal, goal[1]))
    margin = (model.upper - model.lower)[:3] / 4
    assert np.linalg.norm(far.position[-1] - far_goal) < 1e-9
    assert (far.position <= np.maximum(model.upper[:3], far_goal + margin)).all()
    assert (far.position >= np.minimum(model.lower[:3], np.minimum(start[0], far_goal) - margin)).all()


def test_rhythmic_learns_frequency_amplitude_and_stops_smoothly():
    demo = shake(freq=2.0, amp=0.04)
    model = skills.RhythmicDMP().fit([demo])
    assert model.frequency == pytest.approx(2.0, rel=1e-3)
    start = (demo.y[0, :3], demo.y[0, 3:7])
    traj = model.generate(start=start, duration=demo.duration)
    assert metrics.compare(traj, demo)["RMSE_pos"] < 0.003
    assert np.ptp(traj.position[:, 1]) == pytest.approx(0.08, rel=0.05)
    six = model.generate(start=start, goal=start)
    model.hyperparameters["cycles"] = 3
    three = model.generate(start=start)
    assert three.duration == pytest.approx(1.5, rel=1e-2) and six.duration > 3.5
    v = np.gradient(three.position, three.t, axis=0)
    assert np.abs(v[[0, -1]]).max() < 0.01 and np.allclose(three.position[-1], start[0], atol=1e-6)


def test_replay_is_the_demo(demos):
    model = skills.Replay(demo_index=2, trim=False).fit(demos)
    traj = model.generate(start=np.zeros(7) + [0, 0, 0, 0, 0, 0, 1])  # ignored
    assert np.abs(traj.position - resample_phase(demos[2], len(traj))[:, :3]).max() < 1e-3


def test_generic_dimensions_and_bad_inputs():
    t = np.linspace(0, 2, 201)
    demo = skills.Demo.from_arrays(t, np.column_stack([np.sin(t), t**2, np.cos(t), 0 * t]))
    for cls in (skills.DMP, skills.GMMGMR):
        traj = cls().fit([demo]).generate(goal=[1, 2, 3, 4])
        assert traj.y.shape[1] == 4 and not traj.pose
        with pytest.raises(skills.SkillError, match="expected 4"):
            cls().fit([demo]).generate(goal=[1, 2])
    with pytest.raises(skills.SkillError, match="not a pose"):
        _ = traj.position
    model = skills.DMP().fit(reaches(2))
    for bad in ([1, 2, 3], ([0, 0], [0, 0, 0, 1]), (np.zeros(3), np.zeros(4))):
        with pytest.raises(skills.SkillError, match="goal"):
            model.generate(goal=bad)
    with pytest.raises(skills.SkillError, match="dt"):
        model.generate(dt=0)
    with pytest.raises(skills.SkillError, match="mix"):
        skills.DMP().fit([demo, *reaches(1)])
    pose7 = np.r_[0.4, 0.1, 0.1, 0, 0, 0, 1.0]
    assert model.generate(goal=pose7).pose  # 7-vector pose
    assert model.generate(goal={"position": pose7[:3], "orientation": pose7[3:]}).pose


def test_rhythmic_ignores_the_slow_motion_around_the_shake():
    # as the recorded SHAKE demos do: rest, lift the glass 5 cm, shake at 2.4 Hz, rest
    demo = shake(duration=5.0, freq=2.4, amp=0.006)
    t, y = demo.t, demo.y.copy()
    y[:, 2] += 0.05 * min_jerk(np.clip((t - 0.3) / 0.8, 0, 1))
    lifted = skills.Demo.from_arrays(t, y, pose=True)
    model = skills.RhythmicDMP().fit([lifted])
    assert model.frequency == pytest.approx(2.4, rel=0.02)
    traj = model.generate(start=(y[0, :3], y[0, 3:7]), duration=demo.duration)
    assert np.ptp(traj.position[:, 1]) == pytest.approx(0.012, rel=0.1)


@pytest.mark.parametrize("window", [0.05, 0.1, 0.3])
def test_dmp_derivatives_are_scipy_savgol(window):
    # the DMP's own Savitzky-Golay operators (for speed) give scipy's savgol_filter(mode="interp")
    from scipy.signal import savgol_filter

    f = np.cumsum(np.random.default_rng(0).normal(size=(400, 3)), axis=0)
    model = skills.DMP(derivative_window=window)
    samples = int(round(window / 0.01)) // 2 * 2 + 1
    for deriv, ours in zip((1, 2), model._derivatives(f, 0.01), strict=True):
        ref = savgol_filter(f, samples, 3, deriv=deriv, delta=0.01, axis=0)
        assert np.abs(ours - ref).max() < 1e-9 * np.abs(ref).max()


def test_gmm_pour_tips_where_the_demos_do_on_a_nearer_glass():
    # The POUR demos tip the bottle about 104 mm (x) and 30 mm (y) before their end, whatever the glass's
    # distance; the fixed rule scaled that by the nearer goal's span (0.72 for this one: the pour of trees/
    # pour_drink.yaml's seed 3003) and tipped 34 mm too far along the jet, spilling over the far rim.
    demos = load_demos(Path(__file__).resolve().parents[2] / "data" / "demos" / "pour")
    quat = [0.43072, 0.56116, 0.43021, -0.56080]
    start, goal = ([0.30, 0.08, 0.22], quat), ([0.43744, 0.09885, 0.20987], quat)

    def tipped(y):   # the TCP where the bottle first reaches 80 deg, from the end (m); y: poses (N, 7+)
        rotations = Rotation.from_quat(y[:, 3:7])
        tilt = (rotations * rotations[0].inv()).magnitude()
        return y[np.flatnonzero(tilt >= np.radians(80))[0], :3] - y[-1, :3]

    wanted = np.mean([tipped(d.y) for d in demos], axis=0)
    traj = skills.GMMGMR().fit(demos).generate(start, goal, duration=9.59)
    assert np.allclose(traj.position[[0, -1]], [start[0], goal[0]], atol=1e-9)
    assert np.linalg.norm((tipped(traj.y) - wanted)[:2]) < 0.012   # 8.5 mm; 34 mm with the fixed rule


@pytest.mark.slow
def test_bc_pour_on_the_demos_line_tips_where_the_held_out_demo_does(tmp_path):
    # The POUR demos carry the bottle to the glass in their first third and tip it there. Along a
    # minimum-jerk line over the whole pour, BC (world frame) tipped the bottle 48 and 42 mm from where
    # held-out demos 1 and 2 did (a drop spilled past the glass in prepare_mixture at level 1, seed
    # 3003); along the demos' own progress 9 and 4 mm.
    demos = load_demos(Path(__file__).resolve().parents[2] / "data" / "demos" / "pour")

    def tipped(y):   # the TCP where the bottle first reaches 60 deg
        rotations = Rotation.from_quat(y[:, 3:7])
        tilt = (rotations * rotations[0].inv()).magnitude()
        return y[np.flatnonzero(tilt >= np.radians(60))[0], :3]

    for held_out in (1, 2):
        reference = trim_idle(demos[held_out])
        model = skills.BehaviorCloning(frame="world", line="demos").fit(demos[:held_out] + demos[held_out + 1:])
        traj = model.generate(reference.y[0], reference.y[-1], duration=reference.duration)
        assert np.allclose(traj.position[[0, -1]], reference.y[[0, -1], :3], atol=1e-9)
        assert np.linalg.norm(tipped(traj.y) - tipped(reference.y)) < 0.015
    model.save(tmp_path / "bc.npz")   # the line's progress is part of the model
    assert np.allclose(skills.load_model(tmp_path / "bc.npz").generate().y, model.generate().y, rtol=0, atol=1e-12)


def test_bc_line_demos_needs_demos_that_go_somewhere():
    still = [reach(np.zeros(3), np.zeros(3)) for _ in range(2)]
    with pytest.raises(skills.SkillError, match="line 'demos'"):
        skills.BehaviorCloning(line="demos").fit(still)
