"""Blended `set_position` waypoints from a trajectory: the thesis' post-processing for the xArm.

A learned trajectory is sampled densely (100 Hz or more); the controller plans its own motion between
`set_position` targets and blends consecutive ones within `radius`. So the samples are thinned: a pose
is kept once it is `dist_min_mm` away from the last kept one or has turned `dist_min_deg` from it (the
last pose is always kept); `Thinning` holds the three parameters, the thesis' DIST_MIN_MM, DIST_MIN_RAD
and RADIUS (its Table 4.6, whose ranges `Thinning.checked` holds them to). Each kept pose becomes x, y, z in mm and roll, pitch, yaw in degrees (the
SDK's fixed-axis x-y-z convention, scipy's lower-case "xyz"; each angle unwrapped to within 180 degrees
of the previous waypoint's), a blending radius no larger than half
of either neighbouring segment, the segment's mean speed (clipped to the TCP speed limit) and the
configured acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from bt_runtime.util.errors import UserError

from ..robot import EXECUTION_RANGES, Limits, TrajectoryLike
from .units import rpy_degrees

# the defaults: the low end of the thesis' ranges (Table 4.6), which keeps the path closest
DIST_MIN_MM = 10.0         # keep a pose once it is this far from the last kept one
DIST_MIN_RAD = np.radians(2.0)   # ... or has turned this much
BLEND_RADIUS_MM = 10.0     # largest blending radius between segments
OPTIONS = {"dist_min_mm": "--dist-min-mm", "dist_min_deg": "--dist-min-deg", "blend_radius_mm": "--blend-radius"}
MIN_SPEED_MM_S = 1.0       # the controller needs a positive speed even for rotation-only segments


@dataclass(frozen=True)
class Thinning:
    """The waypoint post-processing's parameters: keep a pose `dist_min_mm` from the last kept one or turned
    `dist_min_deg` from it; blend within `blend_radius_mm`."""

    dist_min_mm: float = DIST_MIN_MM
    dist_min_deg: float = float(np.degrees(DIST_MIN_RAD))
    blend_radius_mm: float = BLEND_RADIUS_MM

    @classmethod
    def checked(cls, **given: float | None) -> Thinning:
        """The defaults with the `given` values (None: the default), each in its Table 4.6 range (UserError
        naming the option)."""
        values = {}
        for name, value in given.items():
            if value is None:
                continue
            low, high = EXECUTION_RANGES[name]
            if not low <= float(value) <= high:
                raise UserError(f"{OPTIONS[name]} {float(value):g}: must be {low:g} to {high:g} (the thesis' range, "
                                "its Table 4.6)")
            values[name] = float(value)
        return cls(**values)


@dataclass(frozen=True)
class Waypoint:
    """One `set_position` command in the SDK's units."""

    pose: tuple[float, float, float, float, float, float]  # x, y, z (mm), roll, pitch, yaw (deg)
    radius: float        # mm; 0 on the last waypoint so the arm stops exactly there
    speed: float         # mm/s
    mvacc: float         # mm/s^2
    t: float             # time of the source sample, s (for progress)

    def set_position_kwargs(self) -> dict:
        x, y, z, roll, pitch, yaw = self.pose
        return dict(x=x, y=y, z=z, roll=roll, pitch=pitch, yaw=yaw, radius=self.radius, speed=self.speed,
                    mvacc=self.mvacc, is_radian=False, wait=False)


def downsample(position: np.ndarray, orientation: np.ndarray, dist_min_mm: float = DIST_MIN_MM,
               dist_min_rad: float = DIST_MIN_RAD) -> list[int]:
    """Indices of the samples kept after the first: far enough (or turned enough) from the last kept one."""
    position = np.asarray(position, dtype=float)
    rotations = Rotation.from_quat(orientation)
    kept: list[int] = []
    last = 0
    for i in range(1, len(position)):
        moved_mm = 1000.0 * np.linalg.norm(position[i] - position[last])
        turned = (rotations[last].inv() * rotations[i]).magnitude()
        if moved_mm >= dist_min_mm or turned >= dist_min_rad:
            kept.append(i)
            last = i
    if len(position) > 1 and (not kept or kept[-1] != len(position) - 1):
        kept.append(len(position) - 1)
    return kept


def to_waypoints(traj: TrajectoryLike, limits: Limits, thinning: Thinning = Thinning()) -> list[Waypoint]:
    """The blended `set_position` commands that follow `traj` from its first sample (where the arm is)."""
    t = np.asarray(traj.t, dtype=float)
    position = np.asarray(traj.position, dtype=float)
    orientation = np.asarray(traj.orientation, dtype=float)
    kept = downsample(position, orientation, thinning.dist_min_mm, np.radians(thinning.dist_min_deg))
    if not kept:
        return []
    stops = [0, *kept]
    lengths = 1000.0 * np.linalg.norm(np.diff(position[stops], axis=0), axis=1)   # mm, one per waypoint
    durations = np.maximum(np.diff(t[stops]), 1e-6)
    speeds = np.clip(lengths / durations, MIN_SPEED_MM_S, 1000.0 * limits.max_tcp_speed)
    # each angle within 180 degrees of the previous waypoint's (the same rotation): roll near +-180
    # must not flip sign between neighbours, which could turn the wrist round in mode 0
    rpy = np.unwrap(rpy_degrees(orientation[stops]), period=360.0, axis=0)[1:]
    mvacc = 1000.0 * limits.max_tcp_acc
    waypoints = []
    for n, i in enumerate(kept):
        last = n == len(kept) - 1
        radius = 0.0 if last else min(thinning.blend_radius_mm, 0.5 * lengths[n], 0.5 * lengths[n + 1])
        pose = (*(1000.0 * position[i]), *rpy[n])
        waypoints.append(Waypoint(pose=tuple(float(v) for v in pose), radius=float(radius),
                                  speed=float(speeds[n]), mvacc=mvacc, t=float(t[i])))
    return waypoints
