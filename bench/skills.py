"""Benchmark of skills' DMP and GMM-GMR against movement_primitives (DMP) and gmr (GMM/GMR) on the same
data and hyperparameters (accuracy of both and time ratios, ours / theirs), plus BC's leave-one-out on
the PICK demos.
The shapes section reproduces noisy curved 2-D demos (tests/skills/synth.py `curved_shape`, half of them
moving at their first sample), trimmed and untrimmed, and measures what each step of GMM-GMR costs.

    OMP_NUM_THREADS=1 .venv/bin/python bench/skills.py [--seed N]
    (the comparisons need `pip install movement_primitives gmr pytransform3d`; a library that is not
    installed is skipped with a message)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from functools import partial
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
# this file is named skills.py: drop its folder from the path so that `import skills` is the package
ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "skills")]

import numpy as np  # noqa: E402
from synth import SHAPES, curved_shape, reaches  # noqa: E402

import skills  # noqa: E402
from skills import metrics  # noqa: E402
from skills.evaluation import leave_one_out  # noqa: E402
from skills.gmm import fit_gmm, gmr  # noqa: E402
from skills.preprocess import align, resample, resample_phase  # noqa: E402

try:
    from movement_primitives.dmp import DMP as MPDMP
except ImportError as exc:
    MPDMP = None
    print(f"movement_primitives not installed ({exc}): its comparisons are skipped")
try:
    from gmr import GMM
except ImportError as exc:
    GMM = None
    print(f"gmr not installed ({exc}): its comparisons are skipped")


def best(fn, repeat=20):
    """Best wall time of `repeat` calls (s) and the last result."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def line(name, ours, theirs, goal=None):
    ratio = f"{ours / theirs:6.2f}x" if theirs else "      "
    goal_txt = f"  goal {goal * 1e3:g} ms {'OK' if ours <= goal else 'MISSED'}" if goal else ""
    theirs_txt = f"{theirs * 1e3:9.3f} ms" if theirs else "        -   "
    print(f"{name:<34} ours {ours * 1e3:9.3f} ms  theirs {theirs_txt}  ratio {ratio}{goal_txt}")


def dmp_data(n=1000):
    t = np.linspace(0, 10, n)
    s = t / 10
    mj = s**3 * (10 - 15 * s + 6 * s**2)
    y = np.column_stack([0.3 + 0.2 * mj, -0.2 + 0.3 * mj, 0.2 + 0.05 * np.sin(np.pi * mj), 0.1 * np.sin(2 * np.pi * s),
                         0.4 * mj, 0.2 * np.sin(np.pi * s) ** 2])
    return t, y


def bench_dmp():
    print("== DMP: 6-D, 50 basis functions, 1000 samples ==")
    t, y = dmp_data()
    demo = skills.Demo.from_arrays(t, y)
    dt = t[1] - t[0]
    ours = skills.DMP(n_basis=50, fit_dt=dt, trim=False)
    fit_ours, _ = best(lambda: ours.fit([demo]))
    theirs = MPDMP(n_dims=6, execution_time=t[-1], dt=dt, n_weights_per_dim=50)
    fit_theirs, _ = best(lambda: theirs.imitate(t, y))
    line("fit (whole Learner.fit)", fit_ours, fit_theirs, 2e-3)
    grid = np.linspace(0, t[-1], 1000)
    roll_ours, y_ours = best(lambda: ours.rollout(y[0], y[-1], t[-1], grid))
    theirs.configure(start_y=y[0], goal_y=y[-1])
    roll_theirs, (_, y_theirs) = best(lambda: theirs.open_loop(), repeat=3)
    line("1000-step rollout (ours: rollout())", roll_ours, roll_theirs, 1e-3)
    gen_ours, _ = best(lambda: ours.generate(duration=t[-1], dt=dt))
    line("1000-step generate() incl. decoding", gen_ours, None)
    ref = np.stack([np.interp(grid, t, col) for col in y.T], axis=1)
    print(f"reproduction max error: ours {np.abs(y_ours - ref).max():.2e}, "
          f"movement_primitives {np.abs(y_theirs[:1000] - ref).max():.2e}")
    goal = y[-1] + 0.1
    y_new = ours.rollout(y[0], goal, t[-1], grid)
    theirs.configure(start_y=y[0], goal_y=goal)
    y_new_theirs = theirs.open_loop()[1]
    print(f"endpoint error at a new goal: ours {np.abs(y_new[-1] - goal).max():.2e}, "
          f"movement_primitives {np.abs(y_new_theirs[-1] - goal).max():.2e}")
    bump = skills.Demo.from_arrays(np.linspace(0, 1, 101), np.column_stack([np.linspace(0, 1, 101),
                                                                            0.1 * np.sin(np.pi * np.linspace(0, 1, 101)) ** 2]))
    for form in ("pastor", "classic"):
        traj = skills.DMP(formulation=form, trim=False).fit([bump]).generate(goal=[1.0, 0.02])
        print(f"formulation {form:<8}: bump dimension (start = end) re-targeted by 2 cm peaks at "
              f"{np.abs(traj.y[:, 1]).max():.3g} (demo 0.1)")


def bench_gmm():
    print("== GMM: K = 8, 10 demos x 500 samples; GMR at 500 phases ==")
    demos = reaches(10)
    x = np.vstack([np.column_stack([np.linspace(0, 1, 500), skills.preprocess.resample_phase(d, 500)[:, [0, 1, 2, 7]] *
                                    [1, 1, 1, 1e-3]]) for d in demos])
    fit_ours, ours = best(lambda: fit_gmm(x, 8, 1e-6), repeat=5)
    theirs = GMM(n_components=8, random_state=0)
    fit_theirs, _ = best(lambda: theirs.from_samples(x), repeat=3)
    line("EM fit (sklearn, time-based init)", fit_ours, fit_theirs, 0.3)
    full, _ = best(lambda: skills.GMMGMR(n_components=8, n_phases=500, trim=False).fit(demos), repeat=3)
    line("GMMGMR.fit (plain, whole)", full, None, 0.3)
    full_tp, _ = best(lambda: skills.GMMGMR(n_components=8, n_phases=500, trim=False,
                                            task_parameterized=True).fit(demos), repeat=3)
    line("GMMGMR.fit (task-parameterised)", full_tp, None)
    phases = np.linspace(0, 1, 500)
    reg_ours, (mean, cov) = best(lambda: gmr(ours.weights_, ours.means_, ours.covariances_, phases))
    model = GMM(n_components=8, priors=ours.weights_, means=ours.means_, covariances=ours.covariances_)

    def theirs_gmr():
        mean_t = model.predict(np.array([0]), phases[:, None])
        cov_t = np.array([model.condition([0], [p]).to_mvn().covariance for p in phases])
        return mean_t, cov_t

    reg_theirs, (mean_t, cov_t) = best(theirs_gmr, repeat=3)
    line("GMR means + covariances, 500", reg_ours, reg_theirs, 2e-3)
    print(f"GMR agreement on the same mixture: mean {np.abs(mean - mean_t).max():.1e}, "
          f"covariance {np.abs(cov - cov_t).max():.1e}")
    print(f"mean log-likelihood: ours {ours.score(x):.3f}, gmr's own fit "
          f"{np.mean(np.log(theirs.to_probability_density(x) + 1e-300)):.3f}")


def in_time(t, y, demo) -> float:
    """RMSE of samples y at times t against the demo at the same times (the time base counts)."""
    return metrics.rmse(y, np.stack([np.interp(t, demo.t - demo.t[0], col) for col in demo.y.T], axis=1))


def shape_demos(seed):
    return {name: curved_shape(name, seed=seed) for name in SHAPES}


def ours_dmp(demo, options, span):
    dt = demo.t[1] - demo.t[0]
    model = skills.DMP(n_basis=50, fit_dt=dt, **options).fit([demo])
    return model.generate(start=demo.y[0], goal=demo.y[-1], duration=demo.duration, dt=dt, span=span)


def theirs_dmp(demo):
    mp = MPDMP(n_dims=2, execution_time=demo.duration, dt=demo.t[1] - demo.t[0], n_weights_per_dim=50)
    mp.imitate(demo.t - demo.t[0], demo.y)
    mp.configure(start_y=demo.y[0], goal_y=demo.y[-1])
    return mp.open_loop()


def bench_shapes_dmp(shapes):
    print(f"== shapes, DMP: {sum(map(len, shapes.values()))} noisy curved 2-D demos (mm), 50 basis "
          "functions, each reproduced over its own duration ==")
    variants = {"untrimmed": ({"trim": False}, "motion"), "trimmed": ({}, "recorded"),
                "trimmed, motion stretched over the demo (the old time base)": ({}, "motion")}
    errors = {name: [] for name in [*variants, "movement_primitives"]}
    times = {name: 0.0 for name in errors}
    for demo in (d for demos in shapes.values() for d in demos):
        for name, (options, span) in variants.items():
            elapsed, traj = best(partial(ours_dmp, demo, options, span), repeat=3)
            errors[name].append(in_time(traj.t, traj.y, demo))
            times[name] += elapsed
        if MPDMP is not None:
            elapsed, (t_mp, y_mp) = best(partial(theirs_dmp, demo), repeat=3)
            errors["movement_primitives"].append(in_time(t_mp[:len(demo.t)], y_mp[:len(demo.t)], demo))
            times["movement_primitives"] += elapsed
    report(errors, times, "movement_primitives", "fit + generate")


def report(errors, times, baseline, what):
    """Mean RMSE and total time per variant, with ratios to `baseline` when it was measured."""
    base = errors.get(baseline) or None
    for name, values in errors.items():
        if not values:
            continue
        rmse, elapsed = float(np.mean(values)), times[name]
        ratios = (f"  RMSE ratio {rmse / np.mean(base):5.2f}  time ratio {elapsed / times[baseline]:5.2f}"
                  if base and name != baseline else "")
        print(f"  {name:<58} RMSE {rmse:7.3f} mm  {what} {elapsed * 1e3:8.1f} ms{ratios}")


def phase_samples(demos, n=None):
    """[phase, y] rows of every demo: all its samples, or `n` at equal phases."""
    return np.vstack([np.column_stack([np.linspace(0, 1, n), resample_phase(d, n)]) if n else
                      np.column_stack([(d.t - d.t[0]) / d.duration, d.y]) for d in demos])


def raw_gmr(x, phases, k):
    mixture = fit_gmm(x, k, 1e-4)
    return gmr(mixture.weights_, mixture.means_, mixture.covariances_, phases)[0]


def learner_gmr(demos, phases, k, options, span):
    model = skills.GMMGMR(n_components=k, **options).fit(demos)
    return resample_phase(model.generate(span=span).as_demo(), len(phases))


def library_gmr(demos, phases, k):
    return GMM(n_components=k, random_state=0).from_samples(phase_samples(demos)).predict(
        np.array([0]), phases[:, None])


def bench_shapes_gmm(shapes, k=8):
    print(f"== shapes, GMM-GMR: K = {k}, {len(shapes)} shapes x 4 demos, reproducing the mean demonstration; "
          "each step added to the raw GMR ==")
    errors, times = {}, {}
    raw, learner, library = "raw GMR of all samples", "GMMGMR untrimmed (+ anchoring, re-targeting)", "gmr library"
    for demos in shapes.values():
        phases, aligned = align(demos, 1000)
        resampled = [resample(d, 0.01) for d in demos]
        steps = {raw: partial(raw_gmr, phase_samples(demos), phases, k),
                 "  + resampling at fit_dt = 0.01 s": partial(raw_gmr, phase_samples(resampled), phases, k),
                 "  + n_phases = 200 per demo": partial(raw_gmr, phase_samples(resampled, 200), phases, k),
                 learner: partial(learner_gmr, demos, phases, k, {"trim": False}, "motion"),
                 "GMMGMR trimmed (recorded time base)": partial(learner_gmr, demos, phases, k, {}, "recorded")}
        if GMM is not None:
            steps[f"{library}, same samples and K"] = partial(library_gmr, demos, phases, k)
        for name, fn in steps.items():
            elapsed, y = best(fn, repeat=3)
            errors.setdefault(name, []).append(metrics.rmse(y, aligned.mean(axis=0)))
            times[name] = times.get(name, 0.0) + elapsed
    report(errors, times, raw, "fit + regress")
    if GMM is not None:
        print("  against the gmr library:")
        report({n: errors[n] for n in errors if "GMMGMR" in n or library in n}, times,
               f"{library}, same samples and K", "fit + regress")


def bench_bc():
    print("== BC: leave-one-out on the PICK demos (ends: distance of the generated end from the held-out goal) ==")
    demos = skills.load_demos(ROOT / "data" / "demos" / "pick")
    rows, generated, references = leave_one_out(demos, {"BC": skills.BehaviorCloning})
    ends = np.array([np.linalg.norm(g.position[-1] - r.y[-1, :3]) for g, r in zip(generated["BC"], references,
                                                                                 strict=True)])
    print(f"  ends mean {ends.mean() * 1e3:.1f} mm, worst fold {ends.max() * 1e3:.1f} mm (goal 20 mm: "
          f"{'OK' if ends.max() <= 0.02 else 'MISSED'}); RMSE_pos {rows['BC']['RMSE_pos'] * 1e3:.1f} mm; "
          f"training {rows['BC']['t_train']:.2f} s per fold")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="of the noisy 2-D shapes (0)")
    shapes = shape_demos(parser.parse_args().seed)
    bench_shapes_dmp(shapes)
    bench_shapes_gmm(shapes)
    if MPDMP is not None:
        bench_dmp()
    if GMM is not None:
        bench_gmm()
    bench_bc()
