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
GLASS_FLOOR = 0.006           # the inside bottom above the glass's base
LEVEL_PER_DROP = 0.002        # m of level a drop adds in the glass
ML_PER_DROP = 1e6 * np.pi * GLASS_INNER_RADIUS**2 * LEVEL_PER_DROP   # 6.43 mL: the thesis' 100 mL is 15.5 drops
PARK_Z = -0.3


class Liquid:
    """Drops in flight and the counts (per bottle remaining, in the glass, spilled)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, bottles=("bottle_a", "bottle_b")):
        self.m, self.d = model, data
        self.drops = [model.body(f"drop{i}").id for i in range(_pool_size(model))]
        self._qadr = [model.jnt_qposadr[model.body_jntadr[b]] for b in self.drops]
        self._vadr = [model.jnt_dofadr[model.body_jntadr[b]] for b in self.drops]
        self._park = [model.body_pos[b].copy() for b in self.drops]
        self.bottles = {name: (model.body(name).id, model.site(f"{name}_spout").id, model.equality(f"{name}_cap").id)
                        for name in bottles}
        self.glass = model.body("glass").id
        self.lid = model.equality("glass_lid").id
        self.surface = model.geom("glass_liquid").id
        self.reset()

    def reset(self, fill: int | dict[str, int] = FILL) -> None:
        """Every drop retired; each bottle holds `fill` drops (one count, or one per bottle; at most FILL)."""
        self.initial = {name: int(fill[name] if isinstance(fill, dict) else fill) for name in self.bottles}
        self.remaining = dict(self.initial)
        self._credit = dict.fromkeys(self.bottles, 0.0)
        self.in_glass = 0
        self.spilled = 0
        self.active: dict[int, float] = {}  # pool index -> emission time
        for i in range(len(self.drops)):
            self._retire(i)
        self._shown: int | None = None
        self._show_level()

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
            self.spilled += self.in_glass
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
                self.spilled += 1
                self._retire(i)

    def _retire(self, i: int) -> None:
        qa, va = self._qadr[i], self._vadr[i]
        self.d.qpos[qa:qa + 3] = self._park[i]
        self.d.qpos[qa + 3:qa + 7] = (1, 0, 0, 0)
        self.d.qvel[va:va + 6] = 0
        self.m.body_gravcomp[self.drops[i]] = 1
        self.active.pop(i, None)


def _pool_size(model: mujoco.MjModel) -> int:
    n = 0
    while mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"drop{n}") >= 0:
        n += 1
    return n
