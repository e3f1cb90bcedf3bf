"""The robot over the zenoh bus: `serve_robot` beside the arm, `RemoteRobot` wherever the tree runs.

Commands are zenoh queries on `<prefix>/driver/command` (`command` messages, answered by a `reply`);
the driver publishes `state` at `rate_hz` on `<prefix>/state`, including the progress of recent motions,
which is how a `RemoteRobot`'s `Motion` handles advance. The client that commands the arm sends
heartbeats on `<prefix>/driver/heartbeat`; when the driver hears nothing from it (no heartbeat, no
command) for `watchdog_s` it stops the arm.
"""

from __future__ import annotations

import itertools
import logging
import os
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from bt_runtime import messages
from bt_runtime.backend import Backend, settings
from bt_runtime.bus import Bus, BusConfig, BusError, BusTimeout
from bt_runtime.clock import WallClock
from bt_runtime.errors import UserError

from .execution import TcpTrajectory
from .robot import Limits, Motion, Robot, RobotError, RobotState, TrajectoryRefused

log = logging.getLogger("drivers.remote")

FINISHED_MOTIONS_KEPT_S = 2.0  # a finished motion stays in the state messages this long
STALE_S = 0.5                  # a RemoteRobot fails its commands and motions when the state is older than this
QUERY_TIMEOUT_S = 2.0          # a RemoteRobot's wait for the driver's reply to a command
STALL_GRACE_S = 0.1            # after the serving loop itself stalled, heartbeats get this long to arrive
READ_ONLY_OPS = frozenset({"limits"})
_ERRORS = {"TrajectoryRefused": TrajectoryRefused, "RobotError": RobotError}


def _trajectory_args(trajectory: Any) -> dict[str, Any]:
    args = {name: np.asarray(getattr(trajectory, name), float).tolist() for name in ("t", "position", "orientation")}
    gripper = getattr(trajectory, "gripper", None)
    if gripper is not None:
        args["gripper"] = np.asarray(gripper, float).tolist()
    return args


def _motion_report(motion: Motion) -> dict[str, Any]:
    return {"status": motion.status, "progress": float(motion.progress), "error": motion.error,
            "duration": float(motion.duration)}


class RobotServer:
    """Executes `command` queries on a robot, publishes its state, and runs the watchdog.

    Every call into the robot holds one lock, so that the commands (in zenoh threads) and the
    simulation steps (the serving loop) never overlap."""

    def __init__(self, robot: Robot, bus: Any, watchdog_s: float = 0.5):
        self.robot = robot
        self.bus = bus
        self.watchdog_s = watchdog_s
        self.lock = threading.Lock()
        self.owner: str | None = None
        self.last_heard = 0.0
        self.watchdog_stops = 0
        self._last_poll = time.monotonic()
        self._grace_until = 0.0
        self._ids = itertools.count(1)
        self._motions: dict[str, Motion] = {}
        self._finished: dict[str, float] = {}
        bus.queryable(bus.keys.command, self._on_command, kind="command")
        bus.subscribe(bus.keys.heartbeat, self._on_heartbeat, kind="heartbeat")

    def _on_heartbeat(self, msg: dict) -> None:
        if msg["client"] == self.owner:
            self.last_heard = time.monotonic()

    def _on_command(self, msg: dict | None) -> dict:
        if msg is None:
            return messages.message("reply", ok=False, error="a command query needs a command message")
        op, args = msg["op"], msg["args"]
        if op == "release":  # the commanding client is done (a clean exit): disarm the watchdog
            if self.owner == msg["client"]:
                self.owner = None
            return messages.message("reply", ok=True)
        handler = getattr(self, f"_op_{op}", None)
        if handler is None:
            return messages.message("reply", ok=False, error=f"unknown driver command '{op}'", error_type="RobotError")
        try:
            with self.lock:
                if op not in READ_ONLY_OPS:  # a query of the limits commands nothing: it takes no ownership
                    self.owner, self.last_heard = msg["client"], time.monotonic()
                result = handler(**args)
        except RobotError as exc:
            kind = "TrajectoryRefused" if isinstance(exc, TrajectoryRefused) else "RobotError"
            return messages.message("reply", ok=False, error=str(exc), error_type=kind, code=exc.code)
        except (TypeError, ValueError, KeyError) as exc:
            log.warning("bad arguments for driver command %s: %s", op, exc)
            return messages.message("reply", ok=False, error=f"bad arguments for '{op}': {exc}", error_type="RobotError")
        return {"v": messages.VERSION, "kind": "reply", "ok": True, "result": result}

    def _track(self, motion: Motion) -> dict[str, Any]:
        motion_id = str(next(self._ids))
        self._motions[motion_id] = motion
        return {"motion": motion_id, **_motion_report(motion)}

    def _op_execute(self, t, position, orientation, gripper=None) -> dict:
        return self._track(self.robot.execute(TcpTrajectory(
            np.asarray(t, float), np.asarray(position, float), np.asarray(orientation, float),
            None if gripper is None else np.asarray(gripper, float))))

    def _op_move_to(self, position, orientation, speed=None, acc=None) -> dict:
        return self._track(self.robot.move_to(np.asarray(position, float), np.asarray(orientation, float),
                                              speed=speed, acc=acc))

    def _op_gripper(self, position) -> dict:
        return self._track(self.robot.gripper(float(position)))

    def _op_stop(self) -> None:
        self.robot.stop()

    def _op_limits(self) -> dict:
        return asdict(self.robot.limits)

    def poll(self) -> None:
        """Run the watchdog and publish the state; call at the state rate.

        When this loop itself was held up (a long simulation step or render holding the GIL), heartbeats
        that arrived meanwhile may still wait to be delivered: the watchdog then judges STALL_GRACE_S later."""
        now = time.monotonic()
        if now - self._last_poll > self.watchdog_s / 2:
            log.info("the serving loop stalled for %.2f s: watchdog grace %.2f s", now - self._last_poll, STALL_GRACE_S)
            self._grace_until = now + STALL_GRACE_S
        self._last_poll = now
        with self.lock:
            if self.owner is not None and now - self.last_heard > self.watchdog_s and now >= self._grace_until:
                log.warning("watchdog: no word from %s for %.2f s, stopping the arm", self.owner, now - self.last_heard)
                self.robot.stop()
                self.owner = None
                self.watchdog_stops += 1
            state = self.robot.state()
            motions = {}
            for motion_id, motion in list(self._motions.items()):
                if not motion.running:
                    ended = self._finished.setdefault(motion_id, now)
                    if now - ended > FINISHED_MOTIONS_KEPT_S:
                        del self._motions[motion_id], self._finished[motion_id]
                        continue
                motions[motion_id] = _motion_report(motion)
        self.bus.put(self.bus.keys.state, messages.state_message(state, motions))


def serve_robot(robot: Robot, bus: Any, rate_hz: float = 100.0, watchdog_s: float = 0.5,
                step: Callable[[float], None] | None = None, should_stop: Callable[[], bool] = lambda: False,
                ) -> RobotServer:
    """Serve `robot` on the bus until `should_stop()` (or KeyboardInterrupt): state at `rate_hz`.

    `step(period)` advances a simulation by one period each cycle (a SteppedClock's `wait`), paced to wall
    time. On the way out the arm is stopped."""
    server = RobotServer(robot, bus, watchdog_s)
    period = 1.0 / rate_hz
    pace = WallClock()
    try:
        while not should_stop():
            if step is not None:
                with server.lock:
                    step(period)
            server.poll()
            pace.wait(period)
    except KeyboardInterrupt:
        pass
    finally:
        with server.lock:
            robot.stop()
    return server


class RemoteRobot(Robot):
    """The Robot interface as a client of a driver served on the bus."""

    def __init__(self, bus: Any, client: str | None = None, timeout: float = QUERY_TIMEOUT_S, heartbeat_s: float = 0.1,
                 stale_s: float = STALE_S):
        self.bus = bus
        self.client = client or f"{socket.gethostname()}-{os.getpid()}-{id(self):x}"
        self.timeout = timeout
        self.stale_s = stale_s
        self._state: dict | None = None
        self._received = 0.0
        self._motions: dict[str, Motion] = {}
        self._lock = threading.Lock()
        self._subscription = bus.subscribe(bus.keys.state, self._on_state, kind="state")
        self.limits = Limits(**{k: tuple(v) if isinstance(v, list) else v
                                for k, v in self._command("limits").items()})
        self._closed = threading.Event()
        self._heartbeat = threading.Thread(target=self._beat, args=(heartbeat_s,), daemon=True,
                                           name="remote-robot-heartbeat")
        self._heartbeat.start()

    def _beat(self, period: float) -> None:
        while not self._closed.wait(period):
            self._fail_motions_if_driver_silent()
            try:
                self.bus.put(self.bus.keys.heartbeat, {"v": messages.VERSION, "kind": "heartbeat",
                                                       "client": self.client, "time": time.time()})
            except BusError:  # the bus closed under us: nothing to keep alive
                return

    def _fail_motions_if_driver_silent(self) -> None:
        """Running motions end in "error" once the state is older than `stale_s`: their progress comes only
        from state messages, so a dead driver would otherwise leave them running for ever."""
        with self._lock:
            age = time.monotonic() - self._received
            if not self._motions or age <= self.stale_s:
                return
            for motion in self._motions.values():
                motion.status, motion.error = "error", f"driver silent: no state on {self.bus.keys.state} for {age:.2f} s"
            self._motions.clear()

    def _on_state(self, msg: dict) -> None:
        with self._lock:
            self._state, self._received = msg, time.monotonic()
            for motion_id, report in (msg.get("motions") or {}).items():
                motion = self._motions.get(motion_id)
                if motion is not None and isinstance(report, dict):
                    self._update(motion, report)
                    if not motion.running:
                        del self._motions[motion_id]

    @staticmethod
    def _update(motion: Motion, report: dict) -> None:
        motion.status = report.get("status", motion.status)
        motion.progress = report.get("progress", motion.progress)
        motion.error = report.get("error")
        motion.duration = report.get("duration", motion.duration)

    def _command(self, op: str, **args: Any) -> Any:
        with self._lock:
            age = time.monotonic() - self._received
        if self._state is not None and age > self.stale_s:   # a dead driver: fail now, not after `timeout`
            raise RobotError(f"driver silent: no state on {self.bus.keys.state} for {age:.2f} s")
        request = {"v": messages.VERSION, "kind": "command", "client": self.client, "op": op, "args": args}
        try:
            reply = self.bus.query(self.bus.keys.command, request, timeout=self.timeout, kind="reply")[0]
        except BusTimeout:
            raise RobotError(f"no driver answered on {self.bus.keys.command} within {self.timeout:g} s") from None
        except BusError as exc:
            raise RobotError(str(exc)) from None
        if not reply["ok"]:
            raise _ERRORS.get(reply.get("error_type"), RobotError)(reply.get("error") or "driver error",
                                                                   reply.get("code"))
        return reply.get("result")

    def _motion(self, result: dict) -> Motion:
        motion = Motion()
        self._update(motion, result)
        if motion.running:
            with self._lock:
                self._motions[result["motion"]] = motion
        return motion

    def state(self) -> RobotState:
        deadline = time.monotonic() + self.timeout
        while self._state is None and time.monotonic() < deadline:
            time.sleep(0.01)
        with self._lock:
            msg, age = self._state, time.monotonic() - self._received
        if msg is None:
            raise RobotError(f"no robot state on {self.bus.keys.state} within {self.timeout:g} s")
        if age > self.stale_s:
            raise RobotError(f"robot state on {self.bus.keys.state} is {age:.2f} s old: driver silent")
        return RobotState(time=msg["time"], joints=np.array(msg["joints"]), position=np.array(msg["position"]),
                          orientation=np.array(msg["orientation"]), gripper=msg["gripper"], moving=msg["moving"],
                          error=msg.get("error"), error_code=msg.get("error_code", 0))

    def execute(self, trajectory: Any) -> Motion:
        return self._motion(self._command("execute", **_trajectory_args(trajectory)))

    def move_to(self, position, orientation, speed: float | None = None, acc: float | None = None) -> Motion:
        return self._motion(self._command("move_to", position=np.asarray(position, float).tolist(),
                                          orientation=np.asarray(orientation, float).tolist(), speed=speed, acc=acc))

    def stop(self) -> None:
        self._command("stop")
        with self._lock:
            for motion in self._motions.values():
                motion.status = "stopped"
            self._motions.clear()

    def gripper(self, position: float) -> Motion:
        return self._motion(self._command("gripper", position=float(position)))

    def close(self) -> None:
        """Stop the arm, tell the driver this client is done (disarming its watchdog), stop heartbeats."""
        if self._closed.is_set():
            return
        try:
            self.stop()
            self._command("release")
        except RobotError as exc:
            log.warning("closing the remote robot: %s", exc)
        self._closed.set()
        self._heartbeat.join(timeout=1.0)
        self._subscription.undeclare()


def make_remote(options: dict[str, Any]) -> Backend:
    """Backend `remote`: wall clock, the robot served on the bus, and the bus itself (service "bus", for
    the status publisher). Bus options as `add_bus_arguments` names them, in `options` or its "args";
    `driver_timeout` (s, default STALE_S): how long the driver may be silent before commands and motions fail."""
    options = settings(options)
    silence = options.get("driver_timeout") or STALE_S
    bus = Bus(BusConfig.from_options(options))
    try:
        robot = RemoteRobot(bus, timeout=max(QUERY_TIMEOUT_S, silence), stale_s=silence)
    except RobotError as exc:
        bus.close()
        raise UserError(f"remote robot: {exc}") from None
    return Backend(clock=WallClock(), services={"bus": bus, "robot": robot})  # closed last added first
