"""The controller's TCP: the flange pose (forward kinematics of the joints) composed with the TCP offset.

The SDK sends the offset as [x, y, z] mm in the flange frame and roll, pitch, yaw in radians
(`xarm/x3/xarm.py: set_tcp_offset` converts only indices 3-5 with `to_radian`); the angles are taken in
the same convention as the controller's poses (extrinsic x, y, z: scipy's "xyz"), an assumption: no
vendor source spells the offset's convention out. The project's IK (`drivers.kinematics.ik`) solves for
a TCP `kinematics.TCP_OFFSET` m along the flange z axis; `Tool.ik_target` converts a TCP target under
any offset into that one, so the kinematics stay as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ... import kinematics
from .motion import Pose

_FLANGE_TO_IK_TCP = np.array([0.0, 0.0, kinematics.TCP_OFFSET])


@dataclass(frozen=True)
class Tool:
    """The TCP in the flange frame: `translation` (3,) m and `rotation`."""

    translation: np.ndarray
    rotation: Rotation

    @classmethod
    def from_offset(cls, offset) -> Tool:
        """From the controller's TCP offset [x, y, z mm, roll, pitch, yaw rad]."""
        offset = np.asarray(offset, float)
        return cls(offset[:3] / 1000.0, Rotation.from_euler("xyz", offset[3:6]))

    def tcp(self, q) -> tuple[np.ndarray, Rotation]:
        """The TCP position (m) and orientation at joints `q` (rad)."""
        flange = kinematics.joint_frames(q)[5]
        R = Rotation.from_matrix(flange[:3, :3])
        return flange[:3, 3] + R.apply(self.translation), R * self.rotation

    def ik_target(self, position, rotation: Rotation) -> tuple[np.ndarray, np.ndarray]:
        """The pose (position m, quaternion xyzw) `kinematics.ik` must solve for to put this TCP at
        `position`, `rotation`."""
        flange = rotation * self.rotation.inv()
        origin = np.asarray(position, float) - flange.apply(self.translation)
        return origin + flange.apply(_FLANGE_TO_IK_TCP), flange.as_quat()

    def reexpress(self, pose: Pose, old: Tool) -> Pose:
        """`pose` of the TCP under `old`, as the pose (and velocity) of this tool's TCP on the same flange."""
        flange = pose.rotation * old.rotation.inv()
        origin = pose.position - flange.apply(old.translation)
        position = origin + flange.apply(self.translation)
        velocity = pose.velocity + np.cross(pose.angular_velocity, position - pose.position)
        return Pose(position, flange * self.rotation, velocity, pose.angular_velocity.copy())
