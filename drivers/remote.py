"""The robot over the zenoh bus: `serve_robot` beside the arm, `RemoteRobot` wherever the tree runs.

Commands are zenoh queries on `<prefix>/driver/command` (`command` messages, answered by a `reply`);
the driver publishes `state` at `rate_hz` on `<prefix>/state`, including the progress of recent motions,
which is how a `RemoteRobot`'s `Motion` handles advance. Only the holder of the arm's lease commands it:
`acquire` returns a token that its commands and its heartbeats (on `<prefix>/driver/heartbeat`) carry;
when the driver hears nothing bearing it for `watchdog_s` the lease expires and the arm stops. The driver
holds a liveliness token on `<prefix>/driver/alive`, so its clients see at once when its session ends.
"""

from __future__ import annotations

import hmac
import itertools
import logging
import os
import secrets
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus, BusConfig, BusError, BusTimeout
from bt_runtime.core.backend import Backend, settings
from bt_runtime.core.clock import WallClock
from bt_runtime.util.errors import UserError

from . import scene_check
from .execution import Fit, TcpTrajectory
from .robot import Limits, Motion, Robot, RobotError, RobotState, TrajectoryRefused

log = logging.getLogger("drivers.remote")

FINISHED_MOTIONS_KEPT_S = 2.0  # a finished motion stays in the state messages this long
QUERY_TIMEOUT_S = 2.0          # a RemoteRobot's wait for the driver's reply to a command
# The lease expires (and the arm stops) after this long without a heartbeat: with heartbeats every tick (20 ms
# at 50 Hz) the longest gap seen was 91 ms, 176 ms with three busy processes beside the runner on 2 cores;
# the emergency stop from 0.1 m/s takes under 0.1 s more, so a frozen runner's arm rests within 0.5 s.
WATCHDOG_S = 0.3
HEARTBEAT_S = 0.01             # a RemoteRobot sends a heartbeat at most this often: every tick up to 100 Hz
STALL_GRACE_S = 0.1            # after the serving loop itself stalled, heartbeats get this long to arrive
# commands anyone may send, lease or none: reading the limits, and stopping the arm (a stop is never
# unsafe, and a monitor or a second operator must be able to stop an arm someone else's tree moves)
ANYONE_OPS = frozenset({"limits", "stop"})
ENDED_LEASES_KEPT = 16         # how many ended leases the driver remembers, to say why a late command is refused
OPEN_COMMAND_BYTES = 64 * 1024  # the largest command payload the driver decodes for a client without the lease
STALE_S = 0.4                  # a driver whose state is older than this is taken for dead
_ERRORS = {"TrajectoryRefused": TrajectoryRefused, "RobotError": RobotError}


def _tuples(value: Any) -> Any:
    """A JSON value with its lists as tuples (what the frozen `Limits` holds: ranges of ranges too)."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _trajectory_args(trajectory: Any) -> dict[str, Any]:
    args = {name: np.asarray(getattr(trajectory, name), float).tolist() for name in ("t", "position", "orientation")}
    gripper = getattr(trajectory, "gripper", None)
    if gripper is not None:
        args["gripper"] = np.asarray(gripper, float).tolist()
    scene = getattr(trajectory, "scene", None)
    if scene is not None:   # the cell as the runner knows it: the served driver checks the motion against it
        args["scene"] = scene_check.to_message(scene)
    fit = getattr(trajectory, "fit", None)
    if fit is not None:   # nominal timing: the served driver fits it to the limits
        args["fit"] = asdict(fit)
    return args


def _motion_report(motion: Motion) -> dict[str, Any]:
    return {"status": motion.status, "progress": float(motion.progress), "error": motion.error,
            "duration": float(motion.duration)}


@dataclass
class Lease:
    """Who may command the arm: the token `acquire` gave `holder` (secret), renewed (`heard`) by its
    heartbeats, and the lease's public `id`, under which the holder declares its liveliness token."""

    token: str
    holder: str
    heard: float
    id: str


class RobotServer:
    """Executes `command` queries on a robot, publishes its state, and runs the lease's watchdog.

    The arm is commanded only by the holder of its lease: `acquire` (refused while another client holds
    it) returns a token that every later command and heartbeat carries; the lease expires, stopping the
    arm, after `watchdog_s` without a heartbeat or command bearing it; `release` by the holder ends it
    (and stops the arm). Every call into the robot holds one lock, so that the commands (in zenoh
    threads) and the simulation steps (the serving loop) never overlap."""

    def __init__(self, robot: Robot, bus: Any, watchdog_s: float = WATCHDOG_S):
        self.robot = robot
        self.bus = bus
        self.watchdog_s = watchdog_s
        self.lock = threading.Lock()
        self.lease: Lease | None = None
        self.watchdog_stops = 0
        self._ended: dict[str, str] = {}  # token -> how that lease ended, for the refusal's message
        self._last_poll = time.monotonic()
        self._grace_until = 0.0
        self._ids = itertools.count(1)
        self._motions: dict[str, Motion] = {}
        self._finished: dict[str, float] = {}
        bus.queryable(bus.keys.command, self._on_command, kind="command", admit=self._admit)
        bus.subscribe(bus.keys.heartbeat, self._on_heartbeat, kind="heartbeat")
        self._token = bus.declare_token(bus.keys.driver_alive)
        self._holders = bus.watch_presence(f"{bus.keys.lease_holder}/*", self._on_holder)

    def _on_holder(self, key: str, alive: bool) -> None:
        """The holder's session ended (killed, exited, its link lost): the lease ends now, not at its expiry."""
        if alive:
            return
        with self.lock:
            lease = self.lease
            if lease is not None and key.rsplit("/", 1)[-1] == lease.id:
                log.warning("the bus session of %s ended: its lease ends, stopping the arm", lease.holder)
                self._stop_at_once()
                self._end_lease("ended with its bus session and the arm was stopped")
                self.watchdog_stops += 1

    def _stop_at_once(self) -> None:
        """The arm's emergency stop (the simulated arm brakes at its acceleration limits without the jerk
        ramp; other drivers stop): for a lease that ended unasked."""
        self.robot.emergency_stop()

    def _holds(self, token: Any) -> bool:
        return self.lease is not None and isinstance(token, str) and hmac.compare_digest(token, self.lease.token)

    def _admit(self, size: int, attachment: bytes | None) -> str | None:
        """A large command is decoded only for the lease holder (its token rides as the query's attachment):
        decoding megabytes of JSON holds up the state loop, so nobody else may make the driver do it."""
        if size <= OPEN_COMMAND_BYTES or (attachment is not None and self._holds(attachment.decode("latin-1"))):
            return None
        return (f"a command of {size} bytes is read only from the lease holder (others may send "
                f"{OPEN_COMMAND_BYTES // 1024} KB)")

    def _on_heartbeat(self, msg: dict) -> None:
        lease = self.lease  # no lock: zenoh's receiving thread must not wait for a simulation step
        if lease is not None and isinstance(msg.get("lease"), str) and hmac.compare_digest(msg["lease"], lease.token):
            lease.heard = time.monotonic()

    def _end_lease(self, how: str) -> None:
        if len(self._ended) >= ENDED_LEASES_KEPT:
            self._ended.pop(next(iter(self._ended)))
        self._ended[self.lease.token] = f"the lease of {self.lease.holder} {how}"
        self.lease = None

    def _refusal(self, op: str, client: str, token: Any) -> str | None:
        """Why `client` may not run `op` with `token` now (None: it may)."""
        if op in ANYONE_OPS or self._holds(token):
            if op == "stop" and self.lease is not None and not self._holds(token):
                log.warning("the arm leased by %s is stopped by %s", self.lease.holder, client)
            return None
        if self.lease is not None:
            return (f"'{op}' refused: the arm is leased by {self.lease.holder}"
                    + (" (a lease token that is not the current one)" if token is not None else ""))
        if op == "acquire":
            return None
        ended = self._ended.get(token) if isinstance(token, str) else None
        return f"'{op}' refused: {ended}" if ended else f"'{op}' refused: the arm is not leased (send 'acquire' first)"

    def _on_command(self, msg: dict | None) -> dict:
        if msg is None:
            return messages.message("reply", ok=False, error="a command query needs a command message")
        op, args, client, token = msg["op"], msg["args"], msg["client"], msg.get("lease")
        handler = self._acquire if op == "acquire" else getattr(self, f"_op_{op}", None)
        if handler is None:
            return messages.message("reply", ok=False, error=f"unknown driver command '{op}'", error_type="RobotError")
        if op == "acquire":
            args = {"client": client}
        try:
            with self.lock:
                refusal = self._refusal(op, client, token)
                if refusal is not None:
                    log.warning("%s from %s", refusal, client)
                    return messages.message("reply", ok=False, error=refusal, error_type="RobotError")
                result = handler(**args)
                if self.lease is not None and op != "release":
                    self.lease.heard = time.monotonic()  # a long command counts as word from the holder
        except RobotError as exc:
            kind = "TrajectoryRefused" if isinstance(exc, TrajectoryRefused) else "RobotError"
            return messages.message("reply", ok=False, error=str(exc), error_type=kind, code=exc.code)
        except (TypeError, ValueError, KeyError, ArithmeticError) as exc:
            log.warning("bad arguments for driver command %s: %s", op, exc)
            return messages.message("reply", ok=False, error=f"bad arguments for '{op}': {exc}", error_type="RobotError")
        return {"v": messages.VERSION, "kind": "reply", "ok": True, "result": result}

    def _track(self, motion: Motion) -> dict[str, Any]:
        motion_id = str(next(self._ids))
        self._motions[motion_id] = motion
        return {"motion": motion_id, **_motion_report(motion)}

    def _op_execute(self, t, position, orientation, gripper=None, scene=None, fit=None) -> dict:
        return self._track(self.robot.execute(TcpTrajectory(
            np.asarray(t, float), np.asarray(position, float), np.asarray(orientation, float),
            None if gripper is None else np.asarray(gripper, float),
            None if scene is None else scene_check.from_message(scene),
            None if fit is None else Fit(**fit))))

    def _op_move_to(self, position, orientation, speed=None, acc=None) -> dict:
        return self._track(self.robot.move_to(np.asarray(position, float), np.asarray(orientation, float),
                                              speed=speed, acc=acc))

    def _op_gripper(self, position) -> dict:
        return self._track(self.robot.gripper(float(position)))

    def _op_stop(self) -> None:
        self.robot.stop()

    def _op_limits(self) -> dict:
        return asdict(self.robot.limits)

    def _acquire(self, client: str) -> dict:
        self.lease = Lease(secrets.token_hex(16), client, time.monotonic(), secrets.token_hex(4))
        log.info("lease acquired by %s", client)
        return {"lease": self.lease.token, "id": self.lease.id, "holder": client, "watchdog": self.watchdog_s}

    def _op_release(self) -> None:
        """The holder is done (a clean exit): the arm stops and the lease ends."""
        if self.robot.state().moving:
            self.robot.stop()
        if self.lease is not None:
            self._end_lease("was released")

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
            lease = self.lease
            if lease is not None and now - lease.heard > self.watchdog_s and now >= self._grace_until:
                silent = now - lease.heard
                log.warning("watchdog: no word from %s for %.2f s, its lease expired: stopping the arm", lease.holder, silent)
                self._stop_at_once()
                self._end_lease(f"expired (no heartbeat for {silent:.2f} s) and the arm was stopped")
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


def serve_robot(robot: Robot, bus: Any, rate_hz: float = 100.0, watchdog_s: float = WATCHDOG_S,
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
    """The Robot interface as a client of a driver served on the bus.

    The first motion command acquires the arm's lease; every command carries its token. `heartbeat()`
    renews it and must be called from the thread that ticks the tree (`make_remote` registers it as the
    backend's tick hook: the runner calls it after every tick), so a tick loop that stalls lets the lease expire and the driver stop the arm. A driver
    whose bus session ends (its liveliness token goes) or whose state is older than `stale_s` fails the
    running motions and every later command at once."""

    def __init__(self, bus: Any, client: str | None = None, timeout: float = QUERY_TIMEOUT_S, heartbeat_s: float = HEARTBEAT_S,
                 stale_s: float = STALE_S):
        self.bus = bus
        self.client = client or f"{socket.gethostname()}-{os.getpid()}-{id(self):x}"
        self.timeout = timeout
        self.heartbeat_s = heartbeat_s
        self.stale_s = stale_s
        self.lease: str | None = None
        self._beat_sent = 0.0
        self._state: dict | None = None
        self._received: float | None = None  # when the driver was last heard: a state message or a reply
        self._gone: str | None = None  # why the driver is known to be dead
        self._motions: dict[str, Motion] = {}
        self._lock = threading.Lock()
        self._subscription = bus.subscribe(bus.keys.state, self._on_state, kind="state")
        self._presence = bus.watch_presence(bus.keys.driver_alive, self._on_presence)
        self._closed = False
        self._holding: Any = None  # this client's liveliness token while it holds the lease
        self.limits = Limits(**{k: _tuples(v) for k, v in self._command("limits").items()})

    def acquire(self) -> str:
        """Take the arm's lease (the driver refuses while another client holds it); its token."""
        result = self._command("acquire")
        self.lease, self._beat_sent = result["lease"], time.monotonic()
        if self._holding is not None:
            self._holding.undeclare()
        self._holding = self.bus.declare_token(f"{self.bus.keys.lease_holder}/{result['id']}")
        return self.lease

    def heartbeat(self) -> None:
        """Renew the lease (at most every `heartbeat_s`) and fail the running motions of a silent driver.
        Call it from the thread that ticks the tree, never from a thread of its own."""
        self._fail_motions_if_driver_silent()
        now = time.monotonic()
        if self.lease is None or self._closed or now - self._beat_sent < self.heartbeat_s:
            return
        self._beat_sent = now
        try:
            self.bus.put(self.bus.keys.heartbeat, {"v": messages.VERSION, "kind": "heartbeat", "client": self.client,
                                                   "time": time.time(), "lease": self.lease})
        except BusError:  # the bus closed under us: nothing to keep alive
            pass

    def _silence(self) -> str | None:
        """Why the driver counts as dead now (None while it is heard)."""
        if self._gone is not None:
            return self._gone
        age = None if self._received is None else time.monotonic() - self._received
        if age is not None and age > self.stale_s:
            return f"driver silent: no state on {self.bus.keys.state} for {age:.2f} s"
        return None

    def _fail_motions(self, cause: str) -> None:
        for motion in self._motions.values():
            motion.status, motion.error = "error", cause
        self._motions.clear()

    def _fail_motions_if_driver_silent(self) -> None:
        """Running motions end in "error" once the driver counts as dead: their progress comes only from
        state messages, so a dead driver would otherwise leave them running for ever."""
        with self._lock:
            cause = self._silence() if self._motions else None
            if cause is not None:
                self._fail_motions(cause)

    def _on_presence(self, key: str, alive: bool) -> None:
        with self._lock:
            self._gone = None if alive else f"driver gone: its bus session ended ({key})"
            if not alive:
                self._fail_motions(self._gone)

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
            cause = self._silence()
        if cause is not None:  # a dead driver: fail now, not after `timeout`
            raise RobotError(cause)
        request = {"v": messages.VERSION, "kind": "command", "client": self.client, "op": op, "args": args}
        if self.lease is not None:
            request["lease"] = self.lease
        try:
            reply = self.bus.query(self.bus.keys.command, request, timeout=self.timeout, kind="reply",
                                   attachment=None if self.lease is None else self.lease.encode())[0]
        except BusTimeout:
            raise RobotError(f"no driver answered on {self.bus.keys.command} within {self.timeout:g} s") from None
        except BusError as exc:
            raise RobotError(str(exc)) from None
        with self._lock:
            self._received = time.monotonic()  # a reply is word from the driver too
        if not reply["ok"]:
            raise _ERRORS.get(reply.get("error_type"), RobotError)(reply.get("error") or "driver error",
                                                                   reply.get("code"))
        return reply.get("result")

    def _leased(self, op: str, **args: Any) -> Any:
        """A command that needs the lease: acquired first if this client has none yet."""
        if self.lease is None:
            self.acquire()
        return self._command(op, **args)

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
        if self._gone is not None:
            raise RobotError(self._gone)
        if age > self.stale_s:
            raise RobotError(f"robot state on {self.bus.keys.state} is {age:.2f} s old: driver silent")
        return RobotState(time=msg["time"], joints=np.array(msg["joints"]), position=np.array(msg["position"]),
                          orientation=np.array(msg["orientation"]), gripper=msg["gripper"], moving=msg["moving"],
                          error=msg.get("error"), error_code=msg.get("error_code", 0))

    def execute(self, trajectory: Any) -> Motion:
        motion = self._motion(self._leased("execute", **_trajectory_args(trajectory)))
        return self._tell(motion, trajectory.position, trajectory.orientation, trajectory.t)

    def move_to(self, position, orientation, speed: float | None = None, acc: float | None = None) -> Motion:
        motion = self._motion(self._leased("move_to", position=np.asarray(position, float).tolist(),
                                            orientation=np.asarray(orientation, float).tolist(), speed=speed, acc=acc))
        return self._tell(motion, position, orientation)   # the driver plans it: its start and target

    def _forget_motions(self, status: str) -> None:
        with self._lock:
            for motion in self._motions.values():
                motion.status = status
            self._motions.clear()

    def stop(self) -> None:
        self._command("stop")  # anyone may stop the arm, lease or none
        self._forget_motions("stopped")

    def gripper(self, position: float) -> Motion:
        return self._motion(self._leased("gripper", position=float(position)))

    def close(self) -> None:
        """Release the lease, if held (the driver stops the arm and its watchdog disarms), stop listening."""
        if self._closed:
            return
        if self.lease is not None:
            try:
                self._command("release")
            except RobotError as exc:
                log.warning("closing the remote robot: %s", exc)
            self.lease = None
            self._forget_motions("stopped")
        self._closed = True
        for entity in (self._subscription, self._presence, self._holding):
            if entity is not None:
                entity.undeclare()


def make_remote(options: dict[str, Any]) -> Backend:
    """Backend `remote`: wall clock, the robot served on the bus, and the bus itself (service "bus", for
    the status publisher). Bus options as `add_bus_arguments` names them, in `options` or its "args";
    `driver_timeout` (s, default STALE_S): how long the driver may be silent before commands and motions fail."""
    options = settings(options)
    if options.get("on_interrupt") == "ask":
        raise UserError("--on-interrupt ask: only with --robot xarm; a driver served on the bus (`serve driver "
                        "--robot xarm`) is re-armed by restarting it")
    silence = options.get("driver_timeout") or STALE_S
    bus = Bus(BusConfig.from_options(options))
    try:
        robot = RemoteRobot(bus, timeout=max(QUERY_TIMEOUT_S, silence), stale_s=silence)
    except RobotError as exc:
        bus.close()
        raise UserError(f"remote robot: {exc}") from None
    # closed last added first; the lease is renewed from the ticking thread
    return Backend(clock=WallClock(), services={"bus": bus, "robot": robot}, tick_hooks=[robot.heartbeat])
