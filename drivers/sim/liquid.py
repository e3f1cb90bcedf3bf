"""Liquid in the bottles as a small pool of spheres emitted at the spout only while pouring.

Why not fill the bottles with free spheres: 100 settled spheres cost about 1 ms a step (2x real time).
Instead each bottle holds a count of drops. While a bottle is uncapped (its cap weld off) and tilted past
a threshold that grows as it empties (40 deg full, 100 deg empty), drops leave the spout at a rate set by
the tilt beyond the threshold, with the spout's own velocity plus a small outflow speed along the neck.
From then on they are ordinary physics: they fly, hit the glass walls, the rim, the lid, the table.
A drop is retired (parked under the table with gravity compensated, so it costs no contacts) once it has
landed: counted `in_glass` when it is inside the glass below the rim and slow, `spilled` when it rests or
lands anywhere else. Whether a pour succeeds is decided by where the spout is and how the arm moves, which
is what a pour should be judged on; only the flow out of the bottle is modelled, not the liquid at rest.
An uncovered glass tipped past 60 deg loses its contents to `spilled`.
A spilt drop over the table leaves a puddle under where it landed (or came to rest), and a tipped glass
one where it lies: a flat disc PUDDLE_DEPTH high holding the drops' volume (geoms `puddle<i>`, drawn,
never touched, so that a camera sees the spill at no physics cost). Puddles that touch merge into one of
their joint area (volume-weighted centre), and a puddle runs round the standing glass, not under it, so
what the puddles show is what was spilt on the table. A drop off the table (on the floor, which is not
drawn) shows nowhere.
What the glass holds is shown to the cameras as a surface at LEVEL_PER_DROP per drop (geom `glass_liquid`,
drawn and never touched), so a depth camera looking into the glass can measure it.
"""

from __future__ import annotations

import mujoco
import numpy as np

FILL = 30                     # drops in a full bottle
RATE_MAX = 40.0               # drops per second at full flow
OUTFLOW = 0.12                # m/s along the neck
GLASS_INNER_RADIUS = 0.032
GLASS_HEIGHT = 0.10
GLASS_BASE_RADIUS = 0.035
GLASS_FLOOR = 0.006           # the inside bottom above the glass's base
LEVEL_PER_DROP = 0.002        # m of level a drop adds in the glass
ML_PER_DROP = 1e6 * np.pi * GLASS_INNER_RADIUS**2 * LEVEL_PER_DROP   # 6.43 mL: the thesis' 100 mL is 15.5 drops
PARK_Z = -0.3
PUDDLE_DEPTH = 0.003          # m: spilt water stands about 3 mm high on a table; a drop spreads to a 26 mm radius


class Liquid:
    """Drops in flight and the counts (per bottle remaining, in the glass, spilled)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, bottles=("bottle_a", "bottle_b")):
        self.m, self.d = model, data
        self.drops = [model.body(f"drop{i}").id for i in range(_count(model, mujoco.mjtObj.mjOBJ_BODY, "drop"))]
        self._qadr = [model.jnt_qposadr[model.body_jntadr[b]] for b in self.drops]
        self._vadr = [model.jnt_dofadr[model.body_jntadr[b]] for b in self.drops]
        self._park = [model.body_pos[b].copy() for b in self.drops]
        self.bottles = {name: (model.body(name).id, model.site(f"{name}_spout").id, model.equality(f"{name}_cap").id)
                        for name in bottles}
        self.glass = model.body("glass").id
        self.lid = model.equality("glass_lid").id
        self.surface = model.geom("glass_liquid").id
        self.puddle_geoms = [model.geom(f"puddle{i}").id for i in range(_count(model, mujoco.mjtObj.mjOBJ_GEOM, "puddle"))]
        table = model.geom("table").id
        self._table = (model.geom_pos[table][:2] - model.geom_size[table][:2],
                       model.geom_pos[table][:2] + model.geom_size[table][:2],
                       float(model.geom_pos[table][2] + model.geom_size[table][2]))
        self.reset()

    def reset(self, fill: int | dict[str, int] = FILL) -> None:
        """Every drop retired; each bottle holds `fill` drops (one count, or one per bottle; at most FILL)."""
        self.initial = {name: int(fill[name] if isinstance(fill, dict) else fill) for name in self.bottles}
        self.remaining = dict(self.initial)
        self._credit = dict.fromkeys(self.bottles, 0.0)
        self.in_glass = 0
        self.spilled = 0
        self.puddles: list[tuple[np.ndarray, int]] = []   # (centre x, y; drops) on the table
        self.active: dict[int, float] = {}  # pool index -> emission time
        for i in range(len(self.drops)):
            self._retire(i)
        self._shown: int | None = None
        self._show_level()
        self._show_puddles()

    @property
    def on_table(self) -> int:
        """Spilt drops lying on the table (as puddles): the rest of `spilled` fell off it."""
        return sum(drops for _, drops in self.puddles)

    def spill(self, xy, drops: int = 1) -> None:
        """`drops` spilt at `xy` (base frame, m): a puddle there when over the table."""
        self.spilled += drops
        low, high, _ = self._table
        if not (np.all(xy >= low) and np.all(xy <= high)):
            return
        self.puddles.append((np.asarray(xy, float)[:2].copy(), int(drops)))
        self._merge()
        self._show_puddles()

    def _around_glass(self, centre: np.ndarray, drops: int) -> np.ndarray:
        """`centre` moved out from the standing glass's axis until the puddle only touches its base: liquid
        runs round the glass, not under it."""
        axis = self.d.xpos[self.glass][:2]
        away = centre - axis
        clear = GLASS_BASE_RADIUS + puddle_radius(drops)
        distance = np.linalg.norm(away)
        if distance >= clear or self.d.xmat[self.glass].reshape(3, 3)[2, 2] < 0.9:
            return centre
        return axis + clear * (away / distance if distance > 1e-6 else np.array([1.0, 0.0]))

    def _merge(self) -> None:
        """Puddles that overlap become one (their areas add, the centre volume-weighted), as do the two
        nearest while there are more puddles than geoms to show them."""
        self.puddles = [(self._around_glass(c, n), n) for c, n in self.puddles]
        while len(self.puddles) > 1:
            pairs = [(np.linalg.norm(a[0] - b[0]) - puddle_radius(a[1]) - puddle_radius(b[1]), i, j)
                     for i, a in enumerate(self.puddles) for j, b in enumerate(self.puddles) if i < j]
            gap, i, j = min(pairs)
            if gap >= 0 and len(self.puddles) <= len(self.puddle_geoms):
                return
            (a, n), (b, k) = self.puddles[i], self.puddles[j]
            self.puddles[i] = (self._around_glass((n * a + k * b) / (n + k), n + k), n + k)
            del self.puddles[j]

    def _show_puddles(self) -> None:
        top = self._table[2]
        # a cylinder is drawn as a polygon of `numslices` sides: its radius is set so that the polygon has
        # the puddle's area
        n = int(self.m.vis.quality.numslices)
        drawn = np.sqrt(2 * np.pi / (n * np.sin(2 * np.pi / n)))
        for g, geom in enumerate(self.puddle_geoms):
            if g < len(self.puddles):
                centre, drops = self.puddles[g]
                self.m.geom_pos[geom] = (centre[0], centre[1], top + PUDDLE_DEPTH / 2)
                self.m.geom_size[geom, :2] = (drawn * puddle_radius(drops), PUDDLE_DEPTH / 2)
                self.m.geom_rgba[geom, 3] = 1.0
            else:
                self.m.geom_pos[geom] = (0.0, 0.0, PARK_Z)
                self.m.geom_rgba[geom, 3] = 0.0

    def tilt(self, bottle: str) -> float:
        """Angle (rad) between the bottle's axis and up."""
        body = self.bottles[bottle][0]
        return float(np.arccos(np.clip(self.d.xmat[body].reshape(3, 3)[2, 2], -1, 1)))

    def update(self, dt: float) -> None:
        """Emit from open tilted bottles, retire landed drops, spill an open tipped glass."""
        for name, (body, spout, cap) in self.bottles.items():
            if self.d.eq_active[cap] or self.remaining[name] <= 0:
                self._credit[name] = 0.0
                continue
            threshold = np.radians(40 + 60 * (1 - self.remaining[name] / FILL))
            flow = np.clip((self.tilt(name) - threshold) / np.radians(30), 0.0, 1.0)
            self._credit[name] = self._credit[name] + RATE_MAX * flow * dt if flow > 0 else 0.0
            while self._credit[name] >= 1 and self.remaining[name] > 0 and self._emit(body, spout):
                self._credit[name] -= 1
                self.remaining[name] -= 1
        self._classify()
        glass_up = self.d.xmat[self.glass].reshape(3, 3)[2, 2]
        if not self.d.eq_active[self.lid] and glass_up < np.cos(np.radians(60)) and self.in_glass:
            self.spill(self.d.xpos[self.glass][:2], self.in_glass)
            self.in_glass = 0
        self._show_level()

    def _show_level(self) -> None:
        """The surface geom from the glass's floor up to the level of `in_glass` drops (hidden when empty);
        written only when `in_glass` changed."""
        if self.in_glass == self._shown:
            return
        self._shown = self.in_glass
        height = min(self.in_glass * LEVEL_PER_DROP, GLASS_HEIGHT - GLASS_FLOOR - 0.004)
        self.m.geom_size[self.surface, 1] = max(height / 2, 1e-4)
        self.m.geom_pos[self.surface, 2] = GLASS_FLOOR + height / 2
        self.m.geom_rgba[self.surface, 3] = 1.0 if self.in_glass else 0.0

    def _emit(self, body: int, spout: int) -> bool:
        free = next((i for i in range(len(self.drops)) if i not in self.active), None)
        if free is None:
            return False
        axis = self.d.xmat[body].reshape(3, 3)[:, 2]
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.m, self.d, mujoco.mjtObj.mjOBJ_SITE, spout, vel, 0)
        qa, va = self._qadr[free], self._vadr[free]
        self.d.qpos[qa:qa + 3] = self.d.site_xpos[spout] + 0.008 * axis
        self.d.qpos[qa + 3:qa + 7] = (1, 0, 0, 0)
        self.d.qvel[va:va + 3] = vel[3:] + OUTFLOW * axis
        self.d.qvel[va + 3:va + 6] = 0
        self.m.body_gravcomp[self.drops[free]] = 0
        self.active[free] = self.d.time
        return True

    def _classify(self) -> None:
        if not self.active:
            return
        R = self.d.xmat[self.glass].reshape(3, 3)
        origin = self.d.xpos[self.glass]
        for i, born in list(self.active.items()):
            qa, va = self._qadr[i], self._vadr[i]
            p = self.d.qpos[qa:qa + 3]
            speed = np.linalg.norm(self.d.qvel[va:va + 3])
            local = R.T @ (p - origin)
            age = self.d.time - born
            if np.hypot(local[0], local[1]) < GLASS_INNER_RADIUS and 0 < local[2] < GLASS_HEIGHT and \
                    (speed < 0.15 or local[2] < 0.03):
                self.in_glass += 1
                self._retire(i)
            elif p[2] < 0.008 or age > 3.0 or (speed < 0.03 and age > 0.3):
                self.spill(p[:2].copy())
                self._retire(i)

    def _retire(self, i: int) -> None:
        qa, va = self._qadr[i], self._vadr[i]
        self.d.qpos[qa:qa + 3] = self._park[i]
        self.d.qpos[qa + 3:qa + 7] = (1, 0, 0, 0)
        self.d.qvel[va:va + 6] = 0
        self.m.body_gravcomp[self.drops[i]] = 1
        self.active.pop(i, None)


def puddle_radius(drops: int) -> float:
    """Radius (m) of the puddle that `drops` spilt drops make on the table."""
    return float(np.sqrt(drops * ML_PER_DROP * 1e-6 / (np.pi * PUDDLE_DEPTH)))


def _count(model: mujoco.MjModel, kind: mujoco.mjtObj, prefix: str) -> int:
    """How many of `prefix`0, `prefix`1, ... the model has."""
    n = 0
    while mujoco.mj_name2id(model, kind, f"{prefix}{n}") >= 0:
        n += 1
    return n
