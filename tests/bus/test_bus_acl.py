"""The cell profile of docs/security.md with real zenoh sessions (docs/zenoh/*.json5) and throwaway
certificates: every link is TLS with mutual authentication, the router (the driver's process) accepts only
clients whose certificate the cell's CA signed, and each certificate's common name may publish only its own
keys. A client without such a certificate cannot join; the runner can command; nobody else can command,
spoof the state or answer a person's request (the red-team sweep's D17, D18, E12)."""

from __future__ import annotations

import shutil
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from bus_fakes import ROUTED_S, Served, free_port, put_until_heard, query_until_answered, wait_until

from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus, BusConfig, BusTimeout
from bt_runtime.util.errors import UserError
from drivers.remote import RemoteRobot
from drivers.robot import RobotError

PROFILE = Path(__file__).resolve().parents[2] / "docs" / "zenoh"
PLACEHOLDER = "/etc/bt-runtime/tls/"
CELL = ("driver", "runner", "vision", "operator", "monitor", "stranger")  # signed by the cell's CA

pytestmark = [pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command"),
              pytest.mark.slow]   # TLS handshakes of a dozen sessions; the fast set has the plain bus tests


def openssl(*args: str) -> None:
    subprocess.run(["openssl", *args], check=True, capture_output=True)


def make_ca(folder: Path, name: str) -> None:
    openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-days", "1",
            "-keyout", str(folder / f"{name}.key"), "-out", str(folder / f"{name}.pem"), "-subj", f"/CN={name}",
            "-addext", "basicConstraints=critical,CA:TRUE", "-addext", "keyUsage=critical,keyCertSign")


def make_leaf(folder: Path, name: str, ca: str) -> None:
    """A certificate of common name `name` signed by `ca`, valid for localhost and 127.0.0.1."""
    ext = folder / f"{name}.ext"
    ext.write_text("basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\n"
                   "extendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=DNS:localhost,IP:127.0.0.1\n")
    openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-subj", f"/CN={name}",
            "-keyout", str(folder / f"{name}.key"), "-out", str(folder / f"{name}.csr"))
    openssl("x509", "-req", "-days", "1", "-in", str(folder / f"{name}.csr"), "-CA", str(folder / f"{ca}.pem"),
            "-CAkey", str(folder / f"{ca}.key"), "-CAcreateserial", "-out", str(folder / f"{name}.pem"),
            "-extfile", str(ext))


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    """The cell's CA and its certificates, and an intruder's certificate from another CA."""
    folder = tmp_path_factory.mktemp("tls")
    make_ca(folder, "cell-ca")
    make_ca(folder, "other-ca")
    for name in CELL:
        make_leaf(folder, name, "cell-ca")
    make_leaf(folder, "intruder", "other-ca")
    return folder


def profile(pki: Path, tmp_path: Path, name: str, identity: str = "runner") -> Path:
    """docs/zenoh/`name` with the test's certificate folder, as `identity` (JSON5 is read by zenoh)."""
    text = (PROFILE / name).read_text().replace(PLACEHOLDER, f"{pki}/")
    path = tmp_path / f"{identity}-{name}"
    path.write_text(text.replace("/runner.", f"/{identity}."))
    return path


def open_router(pki: Path, tmp_path: Path, port: int) -> Bus:
    return Bus(BusConfig(config_file=str(profile(pki, tmp_path, "cell-router.json5")), mode="router",
                         listen=[f"tls/127.0.0.1:{port}"]))


def open_client(pki: Path, tmp_path: Path, port: int, identity: str) -> Bus:
    return Bus(BusConfig(config_file=str(profile(pki, tmp_path, "cell-client.json5", identity)),
                         connect=[f"tls/localhost:{port}"]))


@pytest.fixture
def cell(pki, tmp_path):
    port = free_port()
    router = open_router(pki, tmp_path, port)
    router.queryable(router.keys.command, lambda msg: messages.message("reply", ok=True, result=msg["client"]),
                     kind="command")
    heard: list[dict] = []
    router.subscribe(router.keys.heartbeat, heard.append, kind="heartbeat")
    clients: list[Bus] = []

    def join(identity: str, config: Path | None = None, endpoint: str = "tls/localhost") -> Bus:
        bus = (Bus(BusConfig(config_file=str(config), connect=[f"{endpoint}:{port}"])) if config
               else open_client(pki, tmp_path, port, identity))
        clients.append(bus)
        return bus

    time.sleep(0.3)
    yield router, join, heard
    for bus in clients:
        bus.close()
    router.close()


def command(bus: Bus, client_name: str, within: float = 0.0):
    """A stop command in `client_name`'s name; with `within`, tried again while unanswered for that long."""
    return query_until_answered(bus, bus.keys.command, messages.message("command", client=client_name, op="stop",
                                                                        args={}), within=within, timeout=1.0,
                                kind="reply")


def test_a_client_without_a_certificate_of_the_cells_ca_cannot_join(cell, pki, tmp_path):
    _, join, _ = cell
    client = profile(pki, tmp_path, "cell-client.json5").read_text()
    no_certificate = tmp_path / "no-certificate.json5"  # trusts the router, but shows no certificate of its own
    no_certificate.write_text("\n".join(line for line in client.splitlines() if "connect_" not in line))
    no_mtls = tmp_path / "no-mtls.json5"  # does not even offer mutual authentication
    no_mtls.write_text(no_certificate.read_text().replace("enable_mtls: true", "enable_mtls: false"))
    plain = tmp_path / "plain.json5"  # no TLS at all
    plain.write_text('{mode: "client", scouting: {multicast: {enabled: false}}}')
    for config, endpoint in ((no_certificate, "tls/localhost"), (no_mtls, "tls/localhost"), (plain, "tcp/127.0.0.1")):
        with pytest.raises(UserError, match="cannot join the zenoh bus"):
            join("runner", config, endpoint)
    with pytest.raises(UserError, match="cannot join the zenoh bus"):
        join("intruder")  # a certificate from another CA, although it trusts the cell's
    assert command(join("runner"), "runner", ROUTED_S)[0]["result"] == "runner"  # the router still serves the cell


def test_the_runner_drives_the_real_driver_and_a_spoofed_state_never_reaches_it(pki, tmp_path):
    """A RobotServer on the router and a RemoteRobot on the runner's certificate: the lease, the motion and
    the state all pass; vision's robot client cannot even read the limits, and its fake state is dropped."""
    port = free_port()
    served = Served(watchdog_s=0.5, bus=open_router(pki, tmp_path, port))
    runner, vision = open_client(pki, tmp_path, port, "runner"), open_client(pki, tmp_path, port, "vision")
    try:
        time.sleep(0.3)
        robot = RemoteRobot(runner, heartbeat_s=0.05)
        motion = robot.move_to([0.35, 0.0, 0.3], [1, 0, 0, 0])
        assert served.server.lease.holder == robot.client
        assert wait_until(lambda: robot.heartbeat() or not motion.running, 3.0) and motion.status == "done"
        with pytest.raises(RobotError, match="no driver answered"):
            RemoteRobot(vision, timeout=0.5)
        for _ in range(20):
            vision.put(vision.keys.state, messages.state_message(replace(
                served.robot.state(), position=np.array([0.123, 0.456, 0.789])), {}))
            assert robot.state().position.tolist() == pytest.approx([0.35, 0.0, 0.3])
            time.sleep(0.01)
        robot.close()
        assert served.server.lease is None and served.server.watchdog_stops == 0
    finally:
        served.close()
        for bus in (runner, vision, served.bus):
            bus.close()


def test_the_runner_commands_and_others_cannot(cell):
    router, join, heard = cell
    runner = join("runner")
    # not at once: a query sent right after joining was followed by 5 s of this client's heartbeats never
    # reaching the router (2 of 9 runs; 0 of 5 with this wait), not understood yet
    time.sleep(0.3)
    assert command(runner, "runner", ROUTED_S)[0]["result"] == "runner"
    # heartbeats are a stream, each one best effort (one put just after joining was lost once in a CI run):
    # the runner's get through, a stream of the others' in the runner's name does not
    assert _beat_until(runner, 1.0, lambda: heard)
    for identity in ("monitor", "vision", "operator", "stranger"):  # stranger: the cell's CA, a name nobody gave rights
        other = join(identity)
        time.sleep(0.2)
        with pytest.raises(BusTimeout):
            command(other, "runner")  # its query never reaches the driver
        _beat_until(other, 2.0, lambda: False, timeout=0.5)
    time.sleep(0.3)
    assert {m["time"] for m in heard} == {1.0}  # nobody else kept the watchdog quiet in the runner's name


def _beat_until(bus: Bus, t: float, done, timeout: float = 5.0, period: float = 0.05):
    """Put a heartbeat in the runner's name (time `t`) every `period` s until `done()` or `timeout`."""
    end = time.monotonic() + timeout
    while not (value := done()) and time.monotonic() < end:
        bus.put(bus.keys.heartbeat, messages.message("heartbeat", client="runner", time=t))
        time.sleep(period)
    return value


def test_only_the_driver_publishes_state_and_only_the_operator_answers(cell):
    router, join, _ = cell
    runner, operator, vision, stranger = join("runner"), join("operator"), join("vision"), join("stranger")
    states: list[dict] = []
    answers: list[dict] = []
    runner.subscribe(runner.keys.state, states.append, kind="state")
    runner.subscribe(runner.keys.hri_response, answers.append, kind="hri.response")
    fake = {"v": 1, "kind": "state", "time": 0.0, "joints": [0.0] * 6, "position": [0.123, 0.456, 0.789],
            "orientation": [0.0, 0.0, 0.0, 1.0], "gripper": 850.0, "moving": False}
    # the routes from the driver and the operator first (each one's subscription takes its time to arrive)
    assert put_until_heard(router, router.keys.state, {**fake, "position": [0.3, 0.0, 0.3]}, lambda: states)
    assert put_until_heard(operator, operator.keys.hri_response, messages.hri_response("q2", "refuse"), lambda: answers)
    for spoofer in (vision, operator, stranger):
        spoofer.put(spoofer.keys.state, fake)
    vision.put(vision.keys.hri_response, messages.hri_response("q1", "confirm"))
    stranger.put(stranger.keys.hri_response, messages.hri_response("q0", "confirm"))
    time.sleep(0.5)   # a spoofed message that passed would be here by now (the routes are up)
    assert {tuple(s["position"]) for s in states} == {(0.3, 0.0, 0.3)}
    assert {a["id"] for a in answers} == {"q2"}


def test_the_runner_sees_the_drivers_presence_come_and_go(cell):
    """The driver's liveliness token reaches the runner through the profile, so a dead driver is seen at once."""
    router, join, _ = cell
    runner = join("runner")
    seen: list[bool] = []
    runner.watch_presence(runner.keys.driver_alive, lambda key, alive: seen.append(alive))
    token = router.declare_token(router.keys.driver_alive)
    assert wait_until(lambda: seen == [True], 3.0), seen
    token.undeclare()
    assert wait_until(lambda: seen == [True, False], 3.0), seen


def test_only_the_runner_announces_itself_as_the_lease_holder(cell):
    router, join, _ = cell
    holders: list[tuple[str, bool]] = []
    router.watch_presence(f"{router.keys.lease_holder}/*", lambda key, alive: holders.append((key, alive)))
    join("monitor").declare_token(f"{router.keys.lease_holder}/monitor")
    join("runner").declare_token(f"{router.keys.lease_holder}/runner")
    assert wait_until(lambda: holders, 3.0)
    time.sleep(0.3)
    assert holders == [(f"{router.keys.lease_holder}/runner", True)]
