"""`XArmEmulator`: an xArm6 controller on loopback that the unmodified xarm-python-sdk connects to.

It listens where the SDK connects (`XArmAPI(host)`: TCP 502 for commands, 30001/30002/30003 for the
normal, rich and real reports; the SDK's ports are fixed, so run several emulators on several loopback
addresses, 127.0.0.2, 127.0.0.3, ...). Commands go to the `Controller` (its docstring lists the emulated
behaviour and its sources); the `PhysicsLoop` moves the MuJoCo cell; reports are snapshots of both.

- Several clients may connect and command one controller at once, through the same state machine; at
  most MAX_CONNECTIONS per port, a further one is closed at once (SDK#70: a user reports about 5
  connections at once; not confirmed by the vendor).
- Faults on demand (`inject`, the names in `faults.FAULTS`): controller errors (C31, C60); a gripper
  fault or stuck fingers; sockets closed (reports, command) or a controller restart (no connection for
  RESTART_DOWN_S, then the power-on state); another client's `set_state(3)`, `set_state(0)`,
  `set_state(4)` (a safeguard input, its release, a stop input or Studio's stop: SDK#80), TCP offset
  write (a system reset follows, SDK#107) or servo target, each sent through the controller's own
  handlers; a pulled cable.
- A pulled cable (`pull-cable`) closes nothing (no FIN, no RST): requests are read but held, as the
  cable lost them, so nothing is answered; the report sockets send nothing; the controller runs on (mode
  1 holds its last target, mode 0 runs its cache). `plug-cable`: the held requests reach the controller
  at once, in order, and are answered (TCP retransmits what the cable lost; stale servo targets arrive
  in a burst), and the reports go on with the controller's state as it is then. Not emulated: the
  reports the controller's TCP would retransmit, and connections opened while unplugged (accepted, then
  silent, where a real one would not connect).
"""

from __future__ import annotations

import logging
import select
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass

import mujoco

from bt_runtime.core.clock import WallClock

from ...sim import SimCell
from ..sdk import State
from . import wire
from .arm import LATE_S, CellArm, PhysicsLoop
from .controller import C_COLLISION, C_SERVO_SPEED, DEFAULT_SERIAL, RESET_DELAY, Controller
from .faults import FAULTS

log = logging.getLogger("drivers.xarm.emulator")

GRIPPER_FAULT_CODE = 4          # the gripper's own error register (over-current); the SDK then returns 102
RESTART_DOWN_S = 1.0            # a restarting controller accepts no connection for this long
MAX_CONNECTIONS = 5             # per port (SDK#70, a user's report)
CABLE_POLL_S = 0.02             # s: how soon requests held by a pulled cable reach the controller once plugged
FOREIGN_STEP_MM = 5.0           # the foreign commander's servo target: this far above the commanded pose


@dataclass(frozen=True)
class Ports:
    command: int = 502
    normal: int = 30001
    rich: int = 30002
    real: int = 30003


@dataclass(frozen=True)
class ReportRates:
    """Hz of each report socket: the controller's (rich 5 Hz and real 100 Hz from the vendor; normal 10 Hz
    is this emulator's choice)."""

    normal: float = 10.0
    rich: float = 5.0
    real: float = 100.0


class XArmEmulator:
    """The emulated controller with its MuJoCo arm. Use as a context manager, or `start()` and `close()`.

    `cell` is shared with whoever else looks at the simulation (ground truth for tests, the simulated
    camera); `after_step` hooks run in the physics thread after each step. `tcp_offset` ([x, y, z mm,
    roll, pitch, yaw rad]), `tcp_load` ([kg, x, y, z mm]) and `serial` are the controller's saved
    configuration (default: zeros, as after `clean_conf`); `reset_delay` is the time from a configuration
    write to its system reset."""

    def __init__(self, host: str = "127.0.0.1", ports: Ports = Ports(), rates: ReportRates = ReportRates(),
                 cell: SimCell | None = None, seed: int | None = None, modbus_latency: float = 0.004, *,
                 reset_delay: float = RESET_DELAY, tcp_offset=None, tcp_load=None, serial: str = DEFAULT_SERIAL):
        self.host, self.ports, self.rates = host, ports, rates
        self.cell = cell or SimCell(seed=seed)
        self.arm = CellArm(self.cell)
        self.controller = Controller(self.arm, modbus_latency=modbus_latency, reset_delay=reset_delay,
                                     tcp_offset=tcp_offset, tcp_load=tcp_load, serial=serial)
        self.physics = PhysicsLoop(self.arm, self.controller)
        self._unplugged = threading.Event()
        self._listeners: list[socket.socket] = []
        self._clients: set[socket.socket] = set()
        self._clients_lock = threading.Lock()
        self._closed = threading.Event()
        self._late_reports: deque[tuple[float, float]] = deque(maxlen=1000)   # (monotonic time, s between two)
        self._down_until = 0.0
        self._closers: list = []
        self.connections = 0

    # -- life cycle ---------------------------------------------------------------------------------------
    def start(self) -> XArmEmulator:
        self.physics.start()
        self._listen()
        return self

    def __enter__(self) -> XArmEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._closed.set()
        self._close_listeners()
        self._drop_clients()
        self.physics.close()
        for close in reversed(self._closers):
            close()

    def _listen(self) -> None:
        for port, serve in ((self.ports.command, self._serve_commands), (self.ports.normal, self._reports("normal")),
                            (self.ports.rich, self._reports("rich")), (self.ports.real, self._reports("real"))):
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.settimeout(None)   # the SDK sets a process-wide default timeout of 1 s (socket.setdefaulttimeout)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind((self.host, port))
            except OSError as exc:
                sock.close()
                self._close_listeners()
                raise type(exc)(exc.errno, f"xArm emulator: cannot listen on {self.host}:{port}: "
                                           f"{exc.strerror or exc}") from None
            sock.listen(4)
            self._listeners.append(sock)
            threading.Thread(target=self._accept, args=(sock, serve), name=f"xarm-emulator-{port}",
                             daemon=True).start()

    def _close_listeners(self) -> None:
        for sock in self._listeners:
            try:
                sock.close()
            except OSError:
                pass
        self._listeners.clear()

    def _accept(self, listener: socket.socket, serve) -> None:
        while not self._closed.is_set():
            try:
                client, _ = listener.accept()
            except OSError:
                return
            port = _local_port(client)
            with self._clients_lock:
                full = sum(_local_port(c) == port for c in self._clients) >= MAX_CONNECTIONS
                admitted = not full and time.monotonic() >= self._down_until
                if admitted:
                    self._clients.add(client)
                    self.connections += 1
            if not admitted:
                if full:
                    log.warning("a connection to port %s refused: %d already open", port, MAX_CONNECTIONS)
                client.close()
                continue
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            threading.Thread(target=self._run_client, args=(client, serve), daemon=True,
                             name="xarm-emulator-client").start()

    def _run_client(self, client: socket.socket, serve) -> None:
        try:
            serve(client)
        except OSError:
            pass  # the client went away (or a fault closed it)
        finally:
            with self._clients_lock:
                self._clients.discard(client)
            try:
                client.close()
            except OSError:
                pass

    # -- sockets ------------------------------------------------------------------------------------------
    def _serve_commands(self, client: socket.socket) -> None:
        client.settimeout(None)
        readable = select.poll()
        readable.register(client, select.POLLIN)
        buffer, held = b"", []
        while not self._closed.is_set():
            if readable.poll(1000 * CABLE_POLL_S):
                chunk = client.recv(4096)
                if not chunk:
                    return
                requests, buffer = wire.split_frames(buffer + chunk)
                held += [r for r in requests if r.protocol != wire.HEARTBEAT_PROTOCOL]
            if self._unplugged.is_set():
                continue
            for request in held:
                client.sendall(self.controller.handle(request, time.monotonic()))
            held.clear()

    def _reports(self, kind: str):
        build = {"normal": wire.report_normal, "rich": wire.report_rich, "real": wire.report_real}[kind]
        period = 1.0 / getattr(self.rates, kind)

        def serve(client: socket.socket) -> None:
            client.settimeout(2.0)
            pacing = WallClock()
            sent = time.monotonic()
            while not self._closed.is_set():
                if not self._unplugged.is_set():
                    client.sendall(build(self.controller.snapshot()))
                    now = time.monotonic()
                    if now - sent > period + LATE_S:
                        if not self._late_reports or self._late_reports[-1][0] < now - 1.0:
                            log.warning("a report went out %.0f ms after the one before (a starved host)",
                                        1000 * (now - sent))
                        self._late_reports.append((now, now - sent))
                    sent = now
                pacing.wait(period)
        return serve

    def starved(self, since: float = 0.0) -> list[str]:
        """What the host's load did to the emulated controller since `since` (monotonic): its control loop
        behind real time, or a report sent late, by more than LATE_S. Where any is listed, the emulation
        was not a real-time controller's, and a driver's reaction to it says nothing about the driver."""
        return ([f"control loop {1000 * lag:.0f} ms behind real time" for t, lag in self.physics.late if t >= since]
                + [f"{1000 * gap:.0f} ms between two reports" for t, gap in list(self._late_reports) if t >= since])

    def _drop_clients(self, *ports: int) -> None:
        """Close the accepted sockets whose local port is one of `ports` (none given: all)."""
        with self._clients_lock:
            clients = [c for c in self._clients if not ports or _local_port(c) in ports]
        for client in clients:
            try:
                client.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def publish_vision(self, bus, period: float = 0.1):
        """Publish what the simulated wrist camera sees on `bus` every `period` seconds (as `serve driver
        --sim --vision` does); returns the SimVision, closed with the emulator."""
        from perception.serve import SimVision  # perception only when asked for

        vision = SimVision(self.cell, self.arm, bus, period=period)
        self.physics.after_step.append(vision.after_step)
        self._closers.append(vision.close)
        return vision

    def place_arm(self, q) -> None:
        """Put the arm at joints `q` (rad, at rest) and re-initialise the controller (power-on state)."""
        with self.physics.lock:
            self.cell.data.qpos[:6] = q
            self.cell.data.qvel[:6] = 0.0
            self.cell.data.ctrl[:6] = q
            mujoco.mj_forward(self.cell.model, self.cell.data)
            self.arm.reset()
            self.controller.reset()

    # -- faults -------------------------------------------------------------------------------------------
    def inject(self, fault: str) -> None:
        """Cause `fault` (one of FAULTS) now."""
        c = self.controller
        actions = {
            "collision": lambda: c.raise_error(C_COLLISION),
            "servo-speed": lambda: c.raise_error(C_SERVO_SPEED),
            "gripper": lambda: c.set_gripper_fault(GRIPPER_FAULT_CODE),
            "gripper-stuck": self._stick_gripper,
            "drop-reports": lambda: self._drop_clients(self.ports.normal, self.ports.rich, self.ports.real),
            "close-command": lambda: self._drop_clients(self.ports.command),
            "restart": self._restart,
            "pause": lambda: self._as_client(12, bytes([State.PAUSED])),
            "resume": lambda: self._as_client(12, bytes([State.START])),
            "operator-stop": lambda: self._as_client(12, bytes([State.STOPPED])),
            "reconfigure": lambda: self._as_client(35, wire.pack_floats(c.settings.tcp_offset)),
            "foreign-servo": self._foreign_servo,
            "pull-cable": self._unplugged.set,
            "plug-cable": self._unplugged.clear,
        }
        if fault not in actions:
            raise ValueError(f"unknown fault '{fault}': one of {', '.join(FAULTS)}")
        actions[fault]()
        log.info("fault injected: %s", fault)

    def _as_client(self, register: int, payload: bytes) -> None:
        """A request from another client, handled as any."""
        self.controller.handle(wire.Request(0, wire.PROTOCOL, register, payload), time.monotonic())

    def _stick_gripper(self) -> None:
        with self.controller.lock:
            self.controller.gripper.stuck = True

    def _restart(self) -> None:
        self._down_until = time.monotonic() + RESTART_DOWN_S
        self._drop_clients()
        self.controller.reset()

    def _foreign_servo(self) -> None:
        with self.controller.lock:
            pose = self.controller.pose
            target = [*(1000.0 * pose.position + [0.0, 0.0, FOREIGN_STEP_MM]), *pose.rotation.as_euler("xyz")]
        self._as_client(30, wire.pack_floats([*target, 0.0, 0.0, 0.0]))   # speed, acc, time: reserved

    def tcp_speed(self) -> float:
        """The emulated TCP's speed now (m/s)."""
        return self.physics.speed()

    def rest_time(self, since: float) -> float | None:
        """When the emulated arm came to rest after `since` (time.monotonic()), or None if still moving."""
        return self.physics.rest_time(since)


def _local_port(sock: socket.socket) -> int | None:
    try:
        return sock.getsockname()[1]
    except OSError:
        return None
