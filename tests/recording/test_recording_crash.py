"""A run killed with SIGKILL keeps its recording up to about a second before the kill (red-team M1: the
writer kept everything, even the MCAP magic, in memory, and left a 0-byte file), and `replay` reads such a
file to where it ends; a file it cannot read gets the reason (it was an empty one). The flight log beside
it, flushed every tick, is the reference for what the run had done when it was killed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader

from bt_runtime.cli.main import main
from bt_runtime.observe.mcap_recorder import CHUNK_PERIOD

ROOT = Path(__file__).resolve().parents[2]
BUSY = ("version: 1\nname: busy\nroot:\n  Repeat:\n    times: 100000\n    child:\n      Sequence:\n"
        "        children:\n          - Log: {message: tick}\n          - Wait: {seconds: 0.05}\n")


def last_time(log: Path) -> float:
    """The run time of the flight log's last complete record."""
    for line in reversed(log.read_text().splitlines()):
        try:
            return json.loads(line)["t"]
        except json.JSONDecodeError:
            continue
    raise AssertionError(f"{log}: no complete record")


def kill_at(argv: list[str], log: Path, run_time: float, cwd: Path) -> None:
    """Start `bt-runtime argv`, SIGKILL it once its flight log has reached `run_time` seconds."""
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", *argv], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        deadline = time.monotonic() + 120
        while not (log.exists() and log.stat().st_size and last_time(log) >= run_time):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "the run did not get going"
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate()


def replayed(path: Path, capsys) -> tuple[int, str, str]:
    code = main(["replay", str(path)])
    printed = capsys.readouterr()
    return code, printed.out, printed.err


def lost(mcap: Path, log: Path, capsys) -> float:
    """Seconds of run time the recording misses of what the flight log holds, after `replay` read it."""
    code, out, err = replayed(mcap, capsys)
    assert code == 0, err
    assert "the recording ends in the middle, without its footer (the run was cut off)" in err
    assert "no end record: the run did not finish cleanly" in err
    return last_time(log) - float(out.splitlines()[-1].split("s")[0])


def test_a_run_killed_keeps_its_recording_to_the_last_second(tmp_path, capsys):
    (tmp_path / "busy.yaml").write_text(BUSY)
    mcap, log = tmp_path / "busy.mcap", tmp_path / "busy.jsonl"
    kill_at(["run", "busy.yaml", "--robot", "none", "--realtime", "--record", mcap.name, "--log", log.name],
            log, 3.0, tmp_path)
    assert mcap.stat().st_size > 0
    assert 0 <= lost(mcap, log, capsys) <= CHUNK_PERIOD + 0.5   # a chunk, the writer's turn, the kill's latency


@pytest.mark.slow
def test_a_simulated_task_killed_keeps_the_robot_state_to_the_last_second(tmp_path, capsys):
    """pick_and_place in MuJoCo at wall-clock speed, killed 8 s in: the events and the robot's topics."""
    mcap, log = tmp_path / "sim.mcap", tmp_path / "sim.jsonl"
    kill_at(["run", str(ROOT / "trees/pick_and_place.yaml"), "--seed", "1", "--realtime", "--record", mcap.name,
             "--log", log.name], log, 8.0, tmp_path)
    assert 0 <= lost(mcap, log, capsys) <= CHUNK_PERIOD + 0.5
    times = {}
    with open(mcap, "rb") as stream:
        try:
            for _, channel, message in NonSeekingReader(stream).iter_messages(log_time_order=False):
                times.setdefault(channel.topic, []).append(message.log_time)
        except Exception:  # noqa: BLE001 - the file ends in the middle: read to there
            pass
    events, joints = times["/bt/events"], times["/robot/joints"]
    assert len(joints) > 8 * 20                    # 25 Hz for 8 s, less the last second
    # the state sampled as far as the tree's events go, to within its sample period (25 Hz: 40 ms)
    assert max(joints) >= max(events) - 40_000_000


def test_replay_gives_the_reason_it_cannot_read_a_recording(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 100)   # the magic, then a record of opcode 255 claiming 2^64 bytes
    code, _, err = replayed(bad, capsys)
    assert code == 2
    assert err.strip() == (f"error: {bad}: not a readable MCAP recording: unknown (opcode 255) record has length "
                           f"{2**64 - 1} that exceeds limit 108 (at byte 17 of 108)")
