"""The xArm fault matrix: what a real controller does that the driver did not ask for (a pause, a resume,
an operator's stop, a configuration change, a second client commanding, a pulled cable), injected into
the emulated controller while a tree runs against it (`bt-runtime run TREE --robot xarm` in its own process,
through the unmodified vendor SDK). Each row: what the tree reported, where the arm came to rest and how
fast it went after the fault. Writes the xArm table of docs/faults.md, so its figures come from here only.

    python bench/xarm_faults.py [--out docs/faults.md] [--only NAME ...]

Times are wall seconds from the fault; speeds are those of the TCP the emulated controller commands and
of the simulated arm following it, averaged over five 10 ms control periods
(`peak_speed` in `tests/drivers/xarm_emulated.py`); distances in mm from the TCP at the fault.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench"), str(ROOT / "tests" / "drivers")]

import numpy as np  # noqa: E402
from faults import ENV, free_port, log_failure_after, matrix_main, outcome  # noqa: E402
from xarm_emulated import next_host, peak_speed  # noqa: E402

from bt_runtime.bus.session import Bus, BusConfig  # noqa: E402
from drivers.evaluation.predicates import Placed  # noqa: E402
from drivers.robot import Limits  # noqa: E402
from drivers.xarm.emulator import XArmEmulator  # noqa: E402

LIMIT = Limits().max_tcp_speed
DOWN = "[1.0, 0.0, 0.0, 0.0]"
TREES = {
    "moves": f"""version: 1
name: arm_moves
root:
  Repeat:
    times: 20
    child:
      Sequence:
        children:
          - MoveTo: {{pose: {{position: [0.50, 0.15, 0.30], orientation: {DOWN}}}}}
          - MoveTo: {{pose: {{position: [0.35, -0.15, 0.30], orientation: {DOWN}}}}}
""",
    "rest": f"""version: 1
name: move_rest_move
root:
  Sequence:
    children:
      - MoveTo: {{pose: {{position: [0.50, 0.15, 0.30], orientation: {DOWN}}}}}
      - Wait: {{seconds: 3.0}}
      - MoveTo: {{pose: {{position: [0.35, -0.15, 0.30], orientation: {DOWN}}}}}
""",
}
class XArmCell:
    """An emulated xArm in this process, its wrist camera's objects on a bus, a second vendor-SDK client
    of its controller, and one runner process driving it through the SDK."""

    def __init__(self, work: Path):
        self.work, self.host, self.port = work, next_host(), free_port()
        self.bus = Bus(BusConfig(listen=[f"tcp/127.0.0.1:{self.port}"], multicast=False))
        self.emulator = XArmEmulator(self.host, seed=0).start()
        self.emulator.publish_vision(self.bus)
        self.log = work / "run.jsonl"
        self.run: subprocess.Popen | None = None
        from xarm.wrapper import XArmAPI

        # a second vendor-SDK client, connected before the run as xArm Studio or another program would be:
        # a fault it sends lands at once (a fresh connection takes a tenth of a second)
        self.other = XArmAPI(self.host, is_radian=False, check_is_pause=False)

    def start(self, tree: str, *args: str) -> None:
        path = ROOT / "trees" / f"{tree}.yaml"
        if tree in TREES:
            path = self.work / "tree.yaml"
            path.write_text(TREES[tree])
        self.run = subprocess.Popen(
            [sys.executable, "-m", "bt_runtime", "run", str(path), "--robot", "xarm", "--ip", self.host, "--log",
             str(self.log), "--no-multicast", "--connect", f"tcp/127.0.0.1:{self.port}", "--time-limit", "150", *args],
            cwd=ROOT, env=ENV, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)

    def wait_moving(self, speed: float = 0.2, after: float = 0.0, timeout: float = 90.0) -> None:
        """Until the TCP goes faster than `speed` (m/s), `after` seconds into the run's motions."""
        end, since = time.monotonic() + timeout, None
        while time.monotonic() < end:
            if self.emulator.tcp_speed() > 0.05:
                since = since or time.monotonic()
            if since is not None and time.monotonic() - since >= after and self.emulator.tcp_speed() > speed:
                return
            if self.run.poll() is not None:
                break
            time.sleep(0.005)
        raise RuntimeError(f"the arm never moved: {outcome(self.run, self.log)}")

    def tcp(self) -> np.ndarray:
        return self.emulator.arm.measured()[1]

    def rest_after(self, t0: float, timeout: float = 5.0) -> float | None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rest = self.emulator.rest_time(t0)
            if rest is not None:
                return rest - t0
            time.sleep(0.01)
        return None

    def close(self) -> None:
        if self.run is not None and self.run.poll() is None:
            self.run.kill()
            self.run.communicate()
        self.other.disconnect()
        self.emulator.close()
        self.bus.close()


def _observe(cell: XArmCell, t_fault: float, p_fault: np.ndarray, hold: float) -> dict:
    """What follows a fault: when the tree was told, when the arm rested and where, over `hold` seconds."""
    react = log_failure_after(cell.log, cell.run, t_fault, hold, clock=time.monotonic)
    rest = cell.rest_after(t_fault)
    time.sleep(max(0.0, hold - (time.monotonic() - t_fault)))
    return {"react": react, "rest": rest, "moved": 1000 * float(np.linalg.norm(cell.tcp() - p_fault))}


def _with_resume(inject: Callable[[XArmCell], None], resume: Callable[[XArmCell], None], held: float = 3.0,
                 tree: str = "moves", after: float = 0.0) -> Callable[[XArmCell], dict]:
    """A fault injected mid-motion, left `held` seconds, then undone by someone else (a resume)."""
    def fault(cell: XArmCell) -> dict:
        cell.start(tree)
        cell.wait_moving(after=after)
        t_fault, p_fault = time.monotonic(), cell.tcp()
        inject(cell)
        got = _observe(cell, t_fault, p_fault, held)
        p_resume, t_resume = cell.tcp(), time.monotonic()
        resume(cell)
        time.sleep(1.5)
        got.update(peak=peak_speed(cell.emulator, t_fault), arm_peak=peak_speed(cell.emulator, t_fault, commanded=False),
                   after_resume=1000 * float(np.linalg.norm(cell.tcp() - p_resume)),
                   resumed_peak=peak_speed(cell.emulator, t_resume))
        return {**got, **_end(cell)}
    return fault


def _once(inject: Callable[[XArmCell], None], tree: str = "moves", at_rest: bool = False) -> Callable[[XArmCell], dict]:
    """A fault injected mid-motion (or, `at_rest`, while the tree waits between motions)."""
    def fault(cell: XArmCell) -> dict:
        cell.start(tree)
        cell.wait_moving()
        if at_rest:
            while cell.emulator.tcp_speed() > 0.002:
                time.sleep(0.01)
            time.sleep(0.5)
        t_fault, p_fault = time.monotonic(), cell.tcp()
        inject(cell)
        got = _observe(cell, t_fault, p_fault, 2.0)
        return {**got, "peak": peak_speed(cell.emulator, t_fault),
                "arm_peak": peak_speed(cell.emulator, t_fault, commanded=False), **_end(cell)}
    return fault


def _end(cell: XArmCell) -> dict:
    result = outcome(cell.run, cell.log, timeout=150.0)
    result.pop("stderr")
    return result


def _foreign(cell: XArmCell) -> None:
    """A second client streams servo targets 5 mm from the arm's pose for 0.2 s."""
    other = cell.other
    for _ in range(30):
        _, pose = other.get_position(is_radian=False)
        other.set_servo_cartesian([pose[0], pose[1] + 5.0, *pose[2:]], is_radian=False)
        time.sleep(0.007)


def _ask_and_confirm(cell: XArmCell) -> dict:
    """pick_and_place with --on-interrupt ask: paused by a second client, resumed, the operator confirms."""
    cell.start("pick_and_place", "--on-interrupt", "ask")
    cell.wait_moving(after=4.0)
    other = cell.other
    t_fault, p_fault = time.monotonic(), cell.tcp()
    other.set_state(3)
    rest = cell.rest_after(t_fault)
    time.sleep(3.0)
    moved = 1000 * float(np.linalg.norm(cell.tcp() - p_fault))
    other.set_state(0)
    listed = _hri(cell, "list").stdout.splitlines()
    request = next((line.split()[0] for line in listed if "re-arm" in line), None)
    answered = _hri(cell, "confirm", request) if request else None
    got = _end(cell)
    with cell.emulator.physics.lock:
        placed, why = Placed(cell.emulator.cell, object="red_cube", target="tray").result()
    return {"react": None, "rest": rest, "moved": moved, "peak": peak_speed(cell.emulator, t_fault),
            "arm_peak": peak_speed(cell.emulator, t_fault, commanded=False), **got,
            "confirmed": answered is not None and answered.returncode == 0, "placed": placed, "why": why}


def _hri(cell: XArmCell, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bt_runtime", "hri", *args, "--no-multicast", "--connect",
                           f"tcp/127.0.0.1:{cell.port}"], cwd=ROOT, env=ENV, text=True, capture_output=True,
                          timeout=60)


FAULTS: dict[str, tuple[str, Callable[[XArmCell], dict]]] = {
    "pause, resumed": ("a safeguard input pauses the arm mid-motion (state 3); released 3 s later (state 0)",
                       _with_resume(lambda c: c.emulator.inject("pause"), lambda c: c.emulator.inject("resume"))),
    "pause at rest": ("paused while the tree waits between two motions", _once(lambda c: c.emulator.inject("pause"),
                                                                               "rest", at_rest=True)),
    "operator stop, re-armed by another client": (
        "another SDK client's stop mid-motion (set_state(4), as a stop input or Studio); 3 s later its set_state(0)",
        _with_resume(lambda c: c.other.set_state(4), lambda c: c.other.set_state(0))),
    "configuration change": ("another client writes the TCP offset mid-motion (the controller resets: state 5)",
                             _once(lambda c: c.emulator.inject("reconfigure"))),
    "second client commanding": ("another client streams servo targets 5 mm off the arm for 0.2 s", _once(_foreign)),
    "pulled cable": ("replies and reports stop mid-motion, no socket closes; plugged back 3 s later",
                     _with_resume(lambda c: c.emulator.inject("pull-cable"), lambda c: c.emulator.inject("plug-cable"))),
    "pick_and_place paused, resumed": (
        "a second SDK client pauses pick_and_place mid-motion, resumes it 3 s later",
        _with_resume(lambda c: c.other.set_state(3), lambda c: c.other.set_state(0),
                     tree="pick_and_place", after=4.0)),
    "pick_and_place paused, operator confirms": (
        "as above, run with --on-interrupt ask; after the resume `bt-runtime hri confirm ID`", _ask_and_confirm),
}


def measure(name: str) -> dict:
    """Inject fault `name` into a fresh emulated arm while its tree runs; what was measured."""
    with tempfile.TemporaryDirectory() as work:
        cell = XArmCell(Path(work))
        try:
            got = FAULTS[name][1](cell)
        finally:
            cell.close()
    # the texts name the run's folder and the emulator's address: WORK and HOST (the table stays the same)
    return {key: value.replace(work, "WORK").replace(cell.host, "HOST") if isinstance(value, str) else value
            for key, value in got.items()}


def row(name: str, how: str, got: dict) -> str:
    told = got["summary"] if got["code"] == 0 or not got["cause"] else got["cause"]
    reports = told.split("; when the cell is safe")[0]   # the same advice in every row
    if got.get("react") is not None:
        reports += f" (in the log {got['react']:.2f} s after the fault)"
    if "placed" in got:
        reports += f"; operator confirmed: {got['confirmed']}; the cube on the tray (simulator): {got['placed']}"
    rest = "n/a" if got["rest"] is None else f"{got['rest']:.2f} s, {got['moved']:.0f} mm from the fault"
    speed = f"{got['peak']:.2f} m/s (the simulated arm {got['arm_peak']:.2f})"
    if "after_resume" in got:
        speed += f"; after the resume {got['resumed_peak']:.2f} m/s, moved {got['after_resume']:.1f} mm"
    return f"| {name} | {how} | {reports.replace('|', '/')} | {got['code']} | {rest} | {speed} |"


def main() -> int:
    return matrix_main(__doc__, FAULTS, measure, row,
                       "| fault | injected | the tree reports | exit | arm at rest after | fastest after the fault "
                       f"(limit {LIMIT:.2f} m/s) |",
                       ("<!-- xarm faults table: bench/xarm_faults.py -->", "<!-- end of the xarm faults table -->"))


if __name__ == "__main__":
    sys.exit(main())
