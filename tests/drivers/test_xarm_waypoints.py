"""The thesis' post-processing of a trajectory into blended `set_position` waypoints."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drivers.execution import TcpTrajectory, plan_move
from drivers.robot import Limits
from drivers.xarm.units import quat_from_rpy_degrees, rpy_degrees
from drivers.xarm.waypoints import DIST_MIN_MM, DIST_MIN_RAD, downsample, to_waypoints

DOWN = Rotation.from_euler("x", np.pi).as_quat()


def line(length=0.2, duration=2.0, n=201, turn=0.0):
    t = np.linspace(0.0, duration, n)
    s = t / duration
    position = np.array([0.3, 0.0, 0.2]) + s[:, None] * np.array([length, 0.0, 0.0])
    orientation = (Rotation.from_rotvec(s[:, None] * np.array([0.0, 0.0, turn])) * Rotation.from_quat(DOWN)).as_quat()
    return TcpTrajectory(t, position, orientation)


def test_downsampling_keeps_poses_at_least_dist_min_apart_and_the_last():
    path = line(length=0.2, n=401)                       # a sample every 0.5 mm
    kept = downsample(path.position, path.orientation)
    gaps = np.linalg.norm(np.diff(path.position[[0, *kept]], axis=0), axis=1) * 1000
    assert kept[-1] == len(path.t) - 1
    assert np.all(gaps[:-1] >= DIST_MIN_MM - 1e-9)
    assert np.all(gaps[:-1] < DIST_MIN_MM + 0.5 + 1e-9)  # no larger than needed: the next sample is taken
    assert len(kept) == pytest.approx(200 / DIST_MIN_MM, abs=1)


def test_pure_rotation_is_downsampled_by_angle():
    path = line(length=0.0, turn=1.0, n=201)            # 1 rad about z, evenly
    kept = downsample(path.position, path.orientation)
    turned = Rotation.from_quat(path.orientation[[0, *kept]])
    angles = (turned[1:] * turned[:-1].inv()).magnitude()
    assert np.all(angles[:-1] >= DIST_MIN_RAD - 1e-9)
    assert len(kept) == pytest.approx(1.0 / DIST_MIN_RAD, abs=1)


def test_rpy_degrees_round_trip_matches_the_sdk_convention():
    # The SDK reports the TCP pointing down at zero joints as roll 180, pitch 0, yaw 0.
    assert np.allclose(np.abs(rpy_degrees(DOWN)), [180.0, 0.0, 0.0])
    rng = np.random.default_rng(3)
    q = Rotation.random(20, random_state=rng).as_quat()
    back = quat_from_rpy_degrees(rpy_degrees(q))
    assert np.allclose(np.abs(np.sum(back * q, axis=1)), 1.0)
    # fixed axes x, y, z: roll about base x applied first
    r = Rotation.from_euler("x", 30, degrees=True) * Rotation.from_euler("z", 0, degrees=True)
    assert np.allclose(rpy_degrees(r.as_quat()), [30.0, 0.0, 0.0])
    yaw_then = Rotation.from_euler("z", 40, degrees=True) * Rotation.from_euler("x", 30, degrees=True)
    assert np.allclose(rpy_degrees(yaw_then.as_quat()), [30.0, 0.0, 40.0])


def test_waypoints_carry_mm_speed_radius_and_acceleration():
    limits = Limits()
    path = line(length=0.2, duration=2.0)                # 100 mm/s
    wps = to_waypoints(path, limits)
    assert wps[-1].pose[:3] == pytest.approx((500.0, 0.0, 200.0))
    assert np.allclose(np.abs(wps[-1].pose[3:]), [180.0, 0.0, 0.0], atol=1e-6)
    assert wps[-1].radius == 0.0
    for a, b in zip(wps, wps[1:], strict=False):
        seg = np.linalg.norm(np.subtract(b.pose[:3], a.pose[:3]))
        assert 0 < a.radius <= 0.5 * seg + 1e-9
    assert all(w.speed == pytest.approx(100.0, rel=0.02) for w in wps)
    assert all(w.mvacc == 1000.0 * limits.max_tcp_acc for w in wps)
    kw = wps[0].set_position_kwargs()
    assert kw["is_radian"] is False and kw["wait"] is False and kw["radius"] == wps[0].radius


def test_speeds_follow_a_jerk_limited_profile_and_respect_the_limit():
    limits = Limits()
    start = (np.array([0.3, 0.0, 0.2]), DOWN)
    goal = (np.array([0.6, 0.1, 0.25]), DOWN)
    wps = to_waypoints(plan_move(start, goal, limits), limits)
    speeds = np.array([w.speed for w in wps])
    assert speeds.max() <= 1000.0 * limits.max_tcp_speed + 1e-9
    assert speeds.max() > 0.8 * 1000.0 * limits.max_tcp_speed         # cruises near the limit
    assert speeds[0] < 0.5 * speeds.max() and speeds[-1] < 0.5 * speeds.max()   # starts and ends slow
    fast = line(length=0.2, duration=0.2)                               # 1 m/s asked for
    assert max(w.speed for w in to_waypoints(fast, limits)) == 1000.0 * limits.max_tcp_speed


def test_roll_never_flips_between_plus_and_minus_180_from_one_waypoint_to_the_next():
    """Audit finding 24: pointing down, roll sits at +-180 degrees; a tilt back and forth about x makes
    scipy's angles jump by 360 between neighbours, which mode 0 might execute as a turn of the wrist."""
    t = np.linspace(0.0, 2.0, 201)
    tilt = 0.1 * np.sin(2 * np.pi * t / 2.0)                    # rad about x, through the pointing-down pose
    orientation = (Rotation.from_rotvec(tilt[:, None] * [1.0, 0.0, 0.0]) * Rotation.from_quat(DOWN)).as_quat()
    position = np.array([0.3, 0.0, 0.2]) + (t / 2.0)[:, None] * [0.1, 0.0, 0.0]
    assert np.abs(np.diff(rpy_degrees(orientation)[:, 0])).max() > 300     # the raw angles do flip
    waypoints = to_waypoints(TcpTrajectory(t, position, orientation), Limits())
    rolls = np.array([w.pose[3] for w in waypoints])
    assert np.abs(np.diff(rolls)).max() < 10.0
    for w, i in zip(waypoints, [np.argmin(np.abs(t - w.t)) for w in waypoints], strict=True):  # same rotations
        back = Rotation.from_quat(quat_from_rpy_degrees(w.pose[3:]))
        assert (back.inv() * Rotation.from_quat(orientation[i])).magnitude() < 1e-6
