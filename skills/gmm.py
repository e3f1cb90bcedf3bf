"""GMM-GMR: a Gaussian mixture over [phase, motion features] (sklearn), regression of the features on the
phase (GMR, vectorised: means and covariances at every phase), K by BIC, and re-targeting.

Re-targeting to a new start and goal:
- task-parameterised (`task_parameterized=True`): the mixture is fitted jointly over the features seen from a start frame
  and from a goal frame (each demo's own start and goal poses, or points for generic skills); at
  generation GMR runs in each frame, each frame's Gaussians are mapped to the new frame pose and their
  product gives the trajectory (Calinon's TP-GMR);
- plain (default), in two steps. First the endpoint anchoring: GMR smooths the ends, so its mean misses
  the demos' mean start and goal (by 0.7 and 0.1 mm on the 2-D shapes of bench/skills.py); the miss is
  corrected only near the ends, over the first and last `endpoint_blend` of the phase with minimum-jerk
  weights, which leaves the regression as it is elsewhere. (Spreading the correction over the whole
  motion, as a linear blend or the scaling below does, measured 15 % worse than the raw GMR there.)
  Then the spatial re-targeting from the demos' mean start s and goal g to the new s' and g': per
  feature, the curve is moved by the start offset times 1 - w and the goal offset times w, w(phase) the
  share of the motion that follows the goal. The fixed rule for w scales the curve by (g' - s') / (g - s)
  about the start when the motion is mostly the way from start to goal (|g - s| at least half the
  feature's range), and blends the start offset into the goal offset along the phase for any other
  feature. (Scaled from 10 % of the range, the POUR's height, 2 cm from start to goal under a 7 cm dip
  while tipping, was multiplied by the new goal's height difference: the dip ranged 3.2 to 16.3 cm for
  goals 2 cm lower to 2 cm higher, against 5.8 to 7.9 cm in the demos; shifted, 6.2 to 8.0 cm.) The
  demos say more where their spans differ: w is learned from them (`_goal_slopes`), as the slope of each
  feature on the start-to-goal span at each phase, a Bayesian regression with the fixed rule as its
  prior (`retarget_prior`: the prior standard deviation of the departure, 0.25). The POUR demos tip the
  bottle 104 mm (x) before their end whatever the glass's distance (1.2 mm standard deviation over 8
  demos); for a glass 5.7 cm nearer than their mean (trees/pour_drink.yaml's seed 3003, x span scaled
  by 0.72), the fixed rule tipped 34 mm off that horizontally, along the jet, and spilled over the
  glass's far rim; learned, 8.5 mm. Leave-one-out, the fixed rule's RMSE was 22.4 mm on POUR, 23.6 mm
  on PICK and 54.7 mm on PLACE, and PLACE's jerk J 8.8 m^2/s^5 (docs/skills.md's tables give the
  learned rule's); with a prior of 0.5 PLACE got worse (55.8 mm), as a feature whose spans barely vary
  among 7 demos (the heights) was extrapolated. Both rules end exactly on s' and g'.

The time factor (`time_factor`, the thesis' gamma) is temporal: the default duration of a generated
motion is time_factor times the demos' mean duration (GMR runs on the phase, so the same curve is
traversed slower or faster).

Plain is the default because it measured better with few demos: leave-one-out on 4 synthetic reaches
(3 for training), K = 5: RMSE 1.3 cm and exact endpoints plain, against 2.4 cm and 3 cm endpoint
errors task-parameterised (whose frames' covariances need more demos than 3 to be estimated).
reg_covar = 1e-4 (1 cm in standard deviation) keeps those covariances from collapsing.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation
from sklearn.mixture import GaussianMixture

from .base import Endpoint, Episode, Learner, Progress
from .errors import SkillError, check
from .rotations import log_map
from .trajectory import min_jerk


def responsibilities(weights, means, covariances, x, n_in: int = 1) -> np.ndarray:
    """(K, M): the share of each of the K Gaussians at each of the M inputs x (M, n_in) or (M,), from
    their marginals over the first `n_in` dimensions."""
    x = np.asarray(x, dtype=float).reshape(len(x), n_in)
    s_ii = covariances[:, :n_in, :n_in]
    diff = x[None, :, :] - means[:, None, :n_in]  # (K, M, n_in)
    maha = np.einsum("kmi,kij,kmj->km", diff, np.linalg.inv(s_ii), diff)
    _, logdet = np.linalg.slogdet(s_ii)
    log_h = np.log(weights)[:, None] - 0.5 * (maha + logdet[:, None] + n_in * np.log(2 * np.pi))
    h = np.exp(log_h - log_h.max(axis=0))
    return h / h.sum(axis=0)


def gmr(weights, means, covariances, x, n_in: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian mixture regression of the last dimensions on the first `n_in` ones.

    weights (K,), means (K, n), covariances (K, n, n), x (M, n_in) or (M,): returns the conditional
    mixture's mean (M, n - n_in) and covariance (M, n - n_in, n - n_in) at every x (moment matching).
    """
    x = np.asarray(x, dtype=float).reshape(len(x), n_in)
    mu_o = means[:, n_in:]
    s_ii, s_oi = covariances[:, :n_in, :n_in], covariances[:, n_in:, :n_in]
    s_oo = covariances[:, n_in:, n_in:]
    s_ii_inv = np.linalg.inv(s_ii)
    diff = x[None, :, :] - means[:, None, :n_in]  # (K, M, n_in)
    h = responsibilities(weights, means, covariances, x, n_in)
    gain = s_oi @ s_ii_inv  # (K, O, n_in)
    cond_mean = mu_o[:, None, :] + np.einsum("koi,kmi->kmo", gain, diff)  # (K, M, O)
    cond_cov = s_oo - gain @ np.swapaxes(s_oi, 1, 2)  # (K, O, O)
    mean = np.einsum("km,kmo->mo", h, cond_mean)
    second = np.einsum("km,kop->mop", h, cond_cov) + np.einsum("km,kmo,kmp->mop", h, cond_mean, cond_mean)
    return mean, second - np.einsum("mo,mp->mop", mean, mean)


def time_based_init(x: np.ndarray, k: int, reg: float) -> dict:
    """Initial weights, means and precisions from k equal phase bins (the first column is the phase)."""
    bins = np.minimum((x[:, 0] * k).astype(int), k - 1)
    means, precisions, weights = [], [], []
    for j in range(k):
        part = x[bins == j] if np.count_nonzero(bins == j) > x.shape[1] else x
        means.append(part.mean(axis=0))
        precisions.append(np.linalg.inv(np.cov(part.T) + reg * 10 * np.eye(x.shape[1])))
        weights.append(len(part))
    weights = np.array(weights, dtype=float)
    return {"weights_init": weights / weights.sum(), "means_init": np.array(means),
            "precisions_init": np.array(precisions)}


def fit_gmm(x: np.ndarray, k: int, reg: float, max_iter: int = 100, seed: int = 0) -> GaussianMixture:
    gmm = GaussianMixture(k, covariance_type="full", reg_covar=reg, max_iter=max_iter, random_state=seed,
                          **time_based_init(x, k, reg))
    return gmm.fit(x)


def select_by_bic(x: np.ndarray, candidates, reg: float, progress: Progress) -> GaussianMixture:
    """Fit one mixture per candidate K and keep the one with the lowest BIC."""
    best, best_bic = None, np.inf
    candidates = list(candidates)
    for i, k in enumerate(candidates):
        gmm = fit_gmm(x, k, reg)
        bic = gmm.bic(x)
        if bic < best_bic:
            best, best_bic = gmm, bic
        progress((i + 1) / len(candidates), f"gmm K={k} BIC={bic:.0f}")
    return best


class GMMGMR(Learner):
    """GMM-GMR. Hyperparameters: n_components (None: BIC over 2..max_components), max_components,
    task_parameterized, reg_covar, n_phases (samples per demo used for fitting), endpoint_blend (share
    of the phase at each end over which the regression is anchored to the demos' start and goal),
    time_factor (default duration / the demos' mean duration)."""

    method = "gmm"

    def __init__(self, n_components: int | None = None, max_components: int = 10,
                 task_parameterized: bool = False, reg_covar: float = 1e-4, n_phases: int = 200,
                 endpoint_blend: float = 0.1, retarget_prior: float = 0.25, time_factor: float = 1.0, **common):
        if n_components is not None and int(n_components) < 1:
            raise SkillError(f"gmm: n_components must be at least 1, got {n_components}")
        check("gmm", "max_components", max_components, int(max_components) >= 2, "at least 2")
        check("gmm", "n_phases", n_phases, int(n_phases) >= 2, "at least 2")
        check("gmm", "reg_covar", reg_covar, float(reg_covar) > 0, "> 0")
        check("gmm", "endpoint_blend", endpoint_blend, 0 < float(endpoint_blend) <= 0.5, "in (0, 0.5]")
        check("gmm", "time_factor", time_factor, float(time_factor) > 0, "> 0")
        check("gmm", "retarget_prior", retarget_prior, float(retarget_prior) > 0, "> 0")
        super().__init__(n_components=None if n_components is None else int(n_components),
                         max_components=int(max_components), task_parameterized=bool(task_parameterized),
                         reg_covar=float(reg_covar), n_phases=int(n_phases),
                         endpoint_blend=float(endpoint_blend), retarget_prior=float(retarget_prior),
                         time_factor=float(time_factor), **common)

    # ---- frames ------------------------------------------------------------------------------------
    def _to_frame(self, f: np.ndarray, frame: Endpoint, goal: Endpoint) -> np.ndarray:
        """Features (orientation relative to `goal`) as seen from `frame`."""
        if not self.pose:
            return f - frame.features
        position = frame.rotation.inv().apply(f[:, :3] - frame.position)
        rotations = goal.rotation * Rotation.from_rotvec(f[:, 3:6])
        return np.column_stack([position, log_map(rotations, frame.rotation)])

    def _from_frame(self, mean: np.ndarray, cov: np.ndarray, frame: Endpoint, goal: Endpoint):
        """Gaussians in `frame` coordinates mapped to features relative to `goal` (linearised for the
        orientation: a numerical Jacobian of the rotation-vector map)."""
        if not self.pose:
            return mean + frame.features, cov
        rot = frame.rotation.as_matrix()
        relative = goal.rotation.inv() * frame.rotation

        def orient(r):
            return (relative * Rotation.from_rotvec(r)).as_rotvec()

        centre = orient(mean[:, 3:6])
        eps = 1e-6
        jac = np.stack([(orient(mean[:, 3:6] + eps * np.eye(3)[i]) - centre) / eps for i in range(3)], axis=2)
        a = np.zeros((len(mean), 6, 6))
        a[:, :3, :3] = rot
        a[:, 3:, 3:] = jac
        out_mean = np.column_stack([mean[:, :3] @ rot.T + frame.position, centre])
        return out_mean, a @ cov @ np.swapaxes(a, 1, 2)

    # ---- fitting -----------------------------------------------------------------------------------
    def _fit(self, episodes: list[Episode], progress: Progress) -> None:
        hp = self.hyperparameters
        rows = []
        for ep in episodes:
            phases = np.linspace(0.0, 1.0, hp["n_phases"])
            f = np.stack([np.interp(phases * ep.t[-1], ep.t, col) for col in ep.f.T], axis=1)
            parts = ([self._to_frame(f, ep.start, ep.goal), self._to_frame(f, ep.goal, ep.goal)]
                     if hp["task_parameterized"] else [f])
            rows.append(np.column_stack([phases, *parts]))
        x = np.vstack(rows)
        if hp["n_components"] is None:
            gmm = select_by_bic(x, range(2, hp["max_components"] + 1), hp["reg_covar"], progress)
        else:
            gmm = fit_gmm(x, hp["n_components"], hp["reg_covar"])
            progress(1.0, f"gmm K={hp['n_components']}")
        self.weights, self.means, self.covariances = gmm.weights_, gmm.means_, gmm.covariances_
        if not hp["task_parameterized"]:
            self.feature_range = np.ptp(x[:, 1:], axis=0)
            self.demo_start = np.mean([ep.f[0] for ep in episodes], axis=0)
            self.demo_goal = np.mean([ep.f[-1] for ep in episodes], axis=0)
            self.goal_slopes = self._goal_slopes(np.stack([row[:, 1:] for row in rows]), phases)

    def _goal_slopes(self, f: np.ndarray, phases: np.ndarray) -> np.ndarray:
        """(K, F): the learned re-targeting weight's departure from the fixed rule, per Gaussian.

        At each phase, per feature, the slope of the demos' features `f` (n_demos, n_phases, F), their
        start taken off, on their start-to-goal spans (how far the feature follows the goal rather than
        the start) is a Bayesian linear regression: its departure from the fixed rule has the prior
        standard deviation `retarget_prior`, so it is trusted only where the spans vary more than the
        residual scatter of the demos (a feature whose spans barely vary keeps the fixed rule). The
        departure is then expressed in the Gaussians' responsibilities: smooth in the phase, as the
        regression is (the per-phase slope carries the demos' tremor)."""
        prior = self._fixed_weight(self._anchor(self.regress(phases)[0], phases), phases)
        n = len(f)
        if n < 3:  # no residual left to tell a slope from scatter
            return np.zeros((self.n_components, f.shape[2]))
        spread = f[:, -1] - f[:, 0]
        spread = spread - spread.mean(axis=0)                                  # (n_demos, F)
        y = f - f[:, :1]
        y = y - y.mean(axis=0)
        sxx = (spread**2).sum(axis=0)
        known = sxx > n * (1e-9 * np.maximum(self.feature_range, 1e-12)) ** 2
        sxx = np.where(known, sxx, 1.0)
        sxy = np.einsum("nf,npf->pf", spread, y)
        scatter = ((y - spread[:, None, :] * (sxy / sxx)) ** 2).sum(axis=0) / (n - 2)
        ridge = scatter / self.hyperparameters["retarget_prior"] ** 2
        departure = np.where(known, (sxy - sxx * prior) / (sxx + ridge), 0.0)
        h = responsibilities(self.weights, self.means, self.covariances, phases).T
        return np.linalg.lstsq(h, departure, rcond=None)[0]

    @property
    def n_components(self) -> int:
        return len(self.weights)

    def regress(self, phases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """GMR mean (M, F) and covariance (M, F, F) of the modelled features at `phases` in [0, 1]
        (for task-parameterised models: the start-frame then the goal-frame features)."""
        return gmr(self.weights, self.means, self.covariances, phases)

    # ---- generating --------------------------------------------------------------------------------
    def _generate(self, start: Endpoint, goal: Endpoint, duration: float | None, dt: float):
        hp = self.hyperparameters
        duration = hp["time_factor"] * self.mean_duration if duration is None else float(duration)
        t = np.linspace(0.0, duration, int(round(duration / dt)) + 1)
        phases = t / duration
        mean, cov = self.regress(phases)
        if hp["task_parameterized"]:
            return t, self._product(mean, cov, start, goal)[0]
        return t, self._retarget(self._anchor(mean, phases), phases, start.features, goal.features)

    def _product(self, mean, cov, start: Endpoint, goal: Endpoint):
        """Product of the start-frame and goal-frame Gaussians mapped to the new frames."""
        n = mean.shape[1] // 2
        gaussians = [self._from_frame(mean[:, sl], cov[:, sl, sl], frame, goal)
                     for sl, frame in ((slice(0, n), start), (slice(n, 2 * n), goal))]
        precisions = [np.linalg.inv(c) for _, c in gaussians]
        cov_out = np.linalg.inv(precisions[0] + precisions[1])
        info = sum(np.einsum("mij,mj->mi", p, m) for p, (m, _) in zip(precisions, gaussians, strict=True))
        return np.einsum("mij,mj->mi", cov_out, info), cov_out

    def _anchor(self, mean: np.ndarray, phases: np.ndarray) -> np.ndarray:
        """The regressed mean corrected near its ends to start and end on the demos' mean start and goal."""
        return self._pin(mean, phases, self.demo_start, self.demo_goal)

    def _pin(self, curve: np.ndarray, phases: np.ndarray, first, last) -> np.ndarray:
        """`curve` (M, F) at `phases` (from 0 to 1) corrected over the first and last `endpoint_blend` of
        the phase, with minimum-jerk weights, to start at `first` and end at `last`."""
        width = self.hyperparameters["endpoint_blend"]
        near_start = min_jerk(1.0 - phases / width)[:, None]
        near_goal = min_jerk(1.0 - (1.0 - phases) / width)[:, None]
        return curve + (first - curve[0]) * near_start + (last - curve[-1]) * near_goal

    def _fixed_weight(self, mean: np.ndarray, phases: np.ndarray) -> np.ndarray:
        """The re-targeting weight of the fixed rule (M, F): the anchored `mean` scaled between start and
        goal where the motion is mostly the way from start to goal (|g - s| at least half the feature's
        range), else the start offset blended into the goal offset along the phase."""
        span = self.demo_goal - self.demo_start
        stretch = np.abs(span) >= 0.5 * np.maximum(self.feature_range, 1e-12)
        return np.where(stretch, (mean - self.demo_start) / np.where(stretch, span, 1.0), phases[:, None])

    def _goal_weight(self, mean: np.ndarray, phases: np.ndarray) -> np.ndarray:
        """(M, F): how far each feature of the anchored `mean` at `phases` (from 0 to 1) follows a new goal
        (1) rather than a new start (0): the fixed rule plus the departure learned from the demos, pinned
        to 0 at the start and 1 at the goal."""
        learned = responsibilities(self.weights, self.means, self.covariances, phases).T @ self.goal_slopes
        return self._fixed_weight(mean, phases) + self._pin(learned, phases, 0.0, 0.0)

    def _retarget(self, mean: np.ndarray, phases: np.ndarray, s_new: np.ndarray, g_new: np.ndarray):
        """Spatial re-targeting of the anchored mean from the demos' start and goal to new ones."""
        w = self._goal_weight(mean, phases)
        return mean + (s_new - self.demo_start) * (1 - w) + (g_new - self.demo_goal) * w

    # ---- state -------------------------------------------------------------------------------------
    def _state(self) -> dict[str, np.ndarray]:
        state = {"weights": self.weights, "means": self.means, "covariances": self.covariances}
        if not self.hyperparameters["task_parameterized"]:
            state.update(feature_range=self.feature_range, demo_start=self.demo_start, demo_goal=self.demo_goal,
                         goal_slopes=self.goal_slopes)
        return state

    def _load_state(self, arrays: dict[str, np.ndarray]) -> None:
        self.weights, self.means, self.covariances = arrays["weights"], arrays["means"], arrays["covariances"]
        if not self.hyperparameters["task_parameterized"]:
            self.feature_range, self.demo_start, self.demo_goal, self.goal_slopes = (
                arrays["feature_range"], arrays["demo_start"], arrays["demo_goal"], arrays["goal_slopes"])
            wanted = (len(self.weights), self.means.shape[1] - 1)
            if self.goal_slopes.shape != wanted:  # the sizes come from the file: check them first
                raise ValueError(f"goal_slopes of shape {self.goal_slopes.shape} for {wanted}")
