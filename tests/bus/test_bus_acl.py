"""The cell profile of docs/security.md with real zenoh sessions (docs/zenoh/*.json5): the router (the
driver's process) authenticates every client by user name and password, and each user may publish only
its own keys. A client without the credentials cannot join; the runner can command; nobody else can
command, spoof the state or answer a person's request (the red-team sweep's D17, D18, E12)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from bus_fakes import free_port, wait_until

from bt_runtime import messages
from bt_runtime.bus import Bus, BusConfig, BusTimeout
from bt_runtime.errors import UserError

PROFILE = Path(__file__).resolve().parents[2] / "docs" / "zenoh"
USERS = {"runner": "r-secret", "vision": "v-secret", "operator": "o-secret", "monitor": "m-secret"}


def router_file(tmp_path, port: int) -> Path:
    """cell-router.json5 with a test dictionary file (JSON5 is read by zenoh; JSON is JSON5)."""
    users = tmp_path / "users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in USERS.items()))
    text = (PROFILE / "cell-router.json5").read_text().replace("/etc/bt-runtime/zenoh-users.txt", str(users))
    path = tmp_path / "router.json5"
    path.write_text(text)
    return path


def client(tmp_path, port: int, user: str, password: str) -> Bus:
    text = (PROFILE / "cell-client.json5").read_text().replace('"runner"', json.dumps(user)).replace(
        '"CHANGE-ME"', json.dumps(password))
    path = tmp_path / f"{user}-{password}.json5"
    path.write_text(text)
    return Bus(BusConfig(config_file=str(path), connect=[f"tcp/127.0.0.1:{port}"]))


@pytest.fixture
def cell(tmp_path):
    port = free_port()
    router = Bus(BusConfig(config_file=str(router_file(tmp_path, port)), mode="router",
                           listen=[f"tcp/127.0.0.1:{port}"]))
    router.queryable(router.keys.command, lambda msg: messages.message("reply", ok=True, result=msg["client"]),
                     kind="command")
    heard: list[dict] = []
    router.subscribe(router.keys.heartbeat, heard.append, kind="heartbeat")
    clients: list[Bus] = []

    def join(user: str, password: str | None = None) -> Bus:
        bus = client(tmp_path, port, user, USERS.get(user, "x") if password is None else password)
        clients.append(bus)
        return bus

    time.sleep(0.3)
    yield router, join, heard
    for bus in clients:
        bus.close()
    router.close()


def command(bus: Bus, client_name: str):
    return bus.query(bus.keys.command, messages.message("command", client=client_name, op="stop", args={}),
                     timeout=1.0, kind="reply")


def test_a_client_without_the_credentials_cannot_join(cell):
    _, join, _ = cell
    with pytest.raises(UserError, match="cannot join the zenoh bus"):
        join("runner", "wrong")
    with pytest.raises(UserError, match="cannot join the zenoh bus"):
        join("intruder", "guess")


def test_the_runner_commands_and_others_cannot(cell):
    router, join, heard = cell
    runner = join("runner")
    time.sleep(0.3)
    assert command(runner, "runner")[0]["result"] == "runner"
    runner.put(runner.keys.heartbeat, messages.message("heartbeat", client="runner", time=1.0))
    assert wait_until(lambda: heard)
    for user in ("monitor", "vision", "operator"):
        other = join(user)
        time.sleep(0.2)
        with pytest.raises(BusTimeout):
            command(other, "runner")  # its query never reaches the driver
        other.put(other.keys.heartbeat, messages.message("heartbeat", client="runner", time=2.0))
    time.sleep(0.3)
    assert [m["time"] for m in heard] == [1.0]  # nobody else kept the watchdog quiet in the runner's name


def test_only_the_driver_publishes_state_and_only_the_operator_answers(cell):
    router, join, _ = cell
    runner, operator, vision = join("runner"), join("operator"), join("vision")
    states: list[dict] = []
    answers: list[dict] = []
    runner.subscribe(runner.keys.state, states.append, kind="state")
    runner.subscribe(runner.keys.hri_response, answers.append, kind="hri.response")
    time.sleep(0.5)
    fake = {"v": 1, "kind": "state", "time": 0.0, "joints": [0.0] * 6, "position": [0.123, 0.456, 0.789],
            "orientation": [0.0, 0.0, 0.0, 1.0], "gripper": 850.0, "moving": False}
    vision.put(vision.keys.state, fake)
    operator.put(operator.keys.state, fake)
    vision.put(vision.keys.hri_response, messages.hri_response("q1", "confirm"))
    router.put(router.keys.state, {**fake, "position": [0.3, 0.0, 0.3]})
    operator.put(operator.keys.hri_response, messages.hri_response("q2", "refuse"))
    assert wait_until(lambda: states and answers, 3.0)
    time.sleep(0.3)
    assert [s["position"] for s in states] == [[0.3, 0.0, 0.3]]
    assert [a["id"] for a in answers] == ["q2"]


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
