"""The bus commands: `serve driver --robot sim` over zenoh, bad options, the replay view's snapshots."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

import numpy as np
import py_trees
import pytest
from bus_fakes import free_port, loopback

from bt_runtime.bus.session import Bus, BusConfig
from bt_runtime.cli.bus import add_bus_arguments, stop_on_sigterm
from bt_runtime.cli.main import build_parser
from bt_runtime.core.blackboard import Blackboard
from bt_runtime.core.context import Context
from bt_runtime.observe.recorder import FlightRecorder
from bt_runtime.observe.replay import read_log
from bt_runtime.observe.status import StatusRecorder
from bt_runtime.util.errors import UserError
from bt_runtime.web.replay import snapshots_from_log
from drivers.remote import RemoteRobot


def parse(*argv: str) -> argparse.Namespace:
    """`argv` parsed by the CLI with every part's commands (serve driver and vision come from the plugins)."""
    return build_parser().parse_args(argv)


def test_bus_arguments_become_a_bus_config():
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    args = parser.parse_args(["--connect", "tcp/10.0.0.2:7447", "--connect", "tcp/10.0.0.3:7447", "--listen",
                              "tcp/0.0.0.0:7447", "--robot-name", "lab", "--no-multicast", "--mode", "client"])
    config = BusConfig.from_options(vars(args))
    assert config.connect == ["tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447"] and config.listen == ["tcp/0.0.0.0:7447"]
    assert config.keys.state == "cobot/lab/state" and config.mode == "client" and not config.multicast
    assert BusConfig.from_options(vars(parser.parse_args(["--prefix", "site/a"]))).keys.state == "site/a/state"


@pytest.mark.parametrize("argv, message", [
    (["serve", "driver"], "give --robot sim, or --robot xarm --ip IP"),
    (["serve", "driver", "--robot", "xarm"], "--ip IP is required"),
    (["serve", "driver", "--robot", "sim", "--rate", "50"], "--rate must be at least 100 Hz, got 50"),
    (["serve", "driver", "--sim", "--rate", "50"], "--rate must be at least 100 Hz, got 50"),   # the old spelling
])
def test_serve_driver_refuses_bad_options(argv, message):
    args = parse(*argv)
    with pytest.raises(UserError, match=message.replace("(", r"\(")):
        args.func(args)


@pytest.mark.parametrize("option", ["--watchdog", "--rate"])
@pytest.mark.parametrize("value", ["0", "nan", "inf", "-1"])
def test_serve_driver_refuses_non_finite_or_non_positive_numbers(capsys, option, value):
    """Red-team D19: `--watchdog nan` or `inf` ran with no watchdog at all; `--rate nan` was a traceback."""
    with pytest.raises(SystemExit) as info:
        parse("serve", "driver", "--robot", "sim", option, value)
    assert info.value.code == 2
    assert f"argument {option}: expected a positive number, got '{value}'" in capsys.readouterr().err


@pytest.mark.slow
def test_serve_driver_sim_publishes_state_at_100_hz_and_moves_the_simulated_arm():
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "serve", "driver", "--robot", "sim", "--no-multicast",
                             "--listen", f"tcp/127.0.0.1:{port}", "--watchdog", "1.0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "serving on cobot/xarm6: state at 100 Hz" in proc.stdout.readline()
        with Bus(loopback(connect=[port])) as bus:
            got: list[dict] = []
            bus.subscribe(bus.keys.state, got.append, kind="state")
            end = time.monotonic() + 20
            while not got and time.monotonic() < end:
                time.sleep(0.02)
            start, t0 = len(got), time.monotonic()
            time.sleep(1.0)
            rate = (len(got) - start) / (time.monotonic() - t0)
            assert rate >= 95, rate
            robot = RemoteRobot(bus)
            before = robot.state()
            target = before.position + [0.0, 0.03, -0.02]
            motion = robot.move_to(target, before.orientation)
            end = time.monotonic() + 10
            while motion.running and time.monotonic() < end:
                robot.heartbeat()
                time.sleep(0.02)
            assert motion.status == "done"
            time.sleep(0.1)
            np.testing.assert_allclose(robot.state().position, target, atol=2e-3)
            robot.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err


def test_replay_snapshots_match_the_live_ones(tmp_path):
    def tree():
        root = py_trees.composites.Sequence("main", memory=True, children=[
            py_trees.decorators.Timeout("limit", py_trees.behaviours.TickCounter(
                "count", duration=3, completion_status=py_trees.common.Status.SUCCESS), 5.0),
            py_trees.behaviours.Failure("fail")])
        t = py_trees.trees.BehaviourTree(root)
        t.blackboard, t.context, t.name = Blackboard({"object": "red_cube"}), Context(), "main"
        return t

    live = StatusRecorder("main", keepalive=60)
    log = tmp_path / "run.jsonl"
    t = tree()
    recorder = FlightRecorder(log)
    observers = [live, recorder]
    for obs in observers:
        obs.start(t, t.context)
    for i in range(1, 10):
        t.tick()
        for obs in observers:
            obs.tick(t, i, 0.1 * i)
        if t.root.status != py_trees.common.Status.RUNNING:
            break
    for obs in observers:
        obs.stop(t, t.root.status)
    replayed = snapshots_from_log(read_log(log))
    assert [s["status"] for s in replayed] == [s["status"] for s in live.snapshots]
    assert replayed[-1]["done"] and replayed[-1]["root"] == "FAILURE"
    assert replayed[-1]["nodes"] == live.snapshots[-1]["nodes"]


def test_sigterm_sets_the_stop_flag_and_the_process_lives_on():
    previous = signal.getsignal(signal.SIGTERM)
    try:
        stopping = stop_on_sigterm()
        assert not stopping.is_set()
        os.kill(os.getpid(), signal.SIGTERM)   # handled in this (the main) thread before kill returns
        assert stopping.is_set()
    finally:
        signal.signal(signal.SIGTERM, previous)
