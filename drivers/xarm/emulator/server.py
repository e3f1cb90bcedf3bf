"""`XArmEmulator`: an xArm6 controller on loopback that the unmodified xarm-python-sdk connects to.

It listens where the SDK connects (`XArmAPI(host)`: TCP 502 for commands, 30001/30002/30003 for the
normal, rich and real reports; the SDK's ports are fixed, so run several emulators on several loopback
addresses, 127.0.0.2, 127.0.0.3, ...). Commands go to the `Controller`; the `PhysicsLoop` moves the
MuJoCo cell; reports are snapshots of both. Faults on demand (`inject`): a collision (C31), a servo speed
error (C60), a gripper fault, the report sockets dropped, the command socket closed, a controller restart.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from dataclasses import dataclass

import mujoco

from bt_runtime.clock import WallClock

from ...sim import SimCell
from . import wire
from .arm import CellArm, PhysicsLoop
from .controller import C_COLLISION, C_SERVO_SPEED, Controller

log = logging.getLogger("drivers.xarm.emulator")

FAULTS = ("collision", "servo-speed", "gripper", "drop-reports", "close-command", "restart")
GRIPPER_FAULT_CODE = 4          # the gripper's own error register (over-current); the SDK then returns 102
RESTART_DOWN_S = 1.0            # a restarting controller accepts no connection for this long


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
    camera); `after_step` hooks run in the physics thread after each step."""

    def __init__(self, host: str = "127.0.0.1", ports: Ports = Ports(), rates: ReportRates = ReportRates(),
                 cell: SimCell | None = None, seed: int | None = None, modbus_latency: float = 0.004):
        self.host, self.ports, self.rates = host, ports, rates
        self.cell = cell or SimCell(seed=seed)
        self.arm = CellArm(self.cell)
        self.controller = Controller(self.arm, modbus_latency=modbus_latency)
        self.physics = PhysicsLoop(self.arm, self.controller)
        self._listeners: list[socket.socket] = []
        self._clients: set[socket.socket] = set()
        self._clients_lock = threading.Lock()
        self._closed = threading.Event()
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
        self._drop_clients(None)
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
            if time.monotonic() < self._down_until:
                client.close()
                continue
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._clients_lock:
                self._clients.add(client)
                self.connections += 1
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
        buffer = b""
        while not self._closed.is_set():
            chunk = client.recv(4096)
            if not chunk:
                return
            requests, buffer = wire.split_frames(buffer + chunk)
            for request in requests:
                if request.protocol == wire.HEARTBEAT_PROTOCOL:
                    continue
                client.sendall(self.controller.handle(request, time.monotonic()))

    def _reports(self, kind: str):
        build = {"normal": wire.report_normal, "rich": wire.report_rich, "real": wire.report_real}[kind]
        period = 1.0 / getattr(self.rates, kind)

        def serve(client: socket.socket) -> None:
            client.settimeout(2.0)
            pacing = WallClock()
            while not self._closed.is_set():
                client.sendall(build(self.controller.snapshot()))
                pacing.wait(period)
        return serve

    def _drop_clients(self, port: int | None) -> None:
        """Close the accepted sockets whose local port is `port` (None: all)."""
        with self._clients_lock:
            clients = [c for c in self._clients if port is None or _local_port(c) == port]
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
        if fault == "collision":
            self.controller.raise_error(C_COLLISION)
        elif fault == "servo-speed":
            self.controller.raise_error(C_SERVO_SPEED)
        elif fault == "gripper":
            self.controller.set_gripper_fault(GRIPPER_FAULT_CODE)
        elif fault == "drop-reports":
            for port in (self.ports.normal, self.ports.rich, self.ports.real):
                self._drop_clients(port)
        elif fault == "close-command":
            self._drop_clients(self.ports.command)
        elif fault == "restart":
            self._down_until = time.monotonic() + RESTART_DOWN_S
            self._drop_clients(None)
            self.controller.reset()
        else:
            raise ValueError(f"unknown fault '{fault}': one of {', '.join(FAULTS)}")
        log.info("fault injected: %s", fault)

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
