"""Benchmark of skills' DMP and GMM-GMR against movement_primitives (DMP) and gmr (GMM/GMR) on the same
data and hyperparameters, plus BC training time. Prints accuracy of both and time ratios (ours / theirs).

    OMP_NUM_THREADS=1 .venv/bin/python bench/skills.py     (needs `pip install movement_primitives gmr`)
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
# this file is named skills.py: drop its folder from the path so that `import skills` is the package
ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "skills")]

import numpy as np  # noqa: E402
from gmr import GMM  # noqa: E402
from movement_primitives.dmp import DMP as MPDMP  # noqa: E402
from synth import reaches  # noqa: E402

import skills  # noqa: E402
from skills.gmm import fit_gmm, gmr  # noqa: E402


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


def bench_bc():
    print("== BC: 6 demos ==")
    demos = reaches(6)
    train, model = best(lambda: skills.BehaviorCloning().fit(demos), repeat=1)
    line("BC training", train, None, 5.0)


if __name__ == "__main__":
    bench_dmp()
    bench_gmm()
    bench_bc()
