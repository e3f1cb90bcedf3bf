"""The fault matrix: faults injected into a remote run (`bt-runtime run --robot remote` against `bt-runtime serve
driver --robot sim`, both real processes on loopback), each with the time until the arm is at rest and what the
tree reports. Writes the table of docs/faults.md, so the figures there come from this script only.

    python bench/faults.py [--out docs/faults.md] [--only NAME ...]

The arm's motion is seen as the driver publishes it (`moving` in its state messages, subscribed here);
times are wall seconds from the fault to the first state message with the arm at rest. Each run moves
the arm back and forth at 0.1 m/s, so a stop is a deceleration from that speed.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from bt_runtime.bus.session import Bus, BusConfig  # noqa: E402
from bt_runtime.util.fileio import write_block  # noqa: E402

MOVES = """Repeat:
  times: 50
  child:
    Sequence:
      children:
        - MoveTo: {pose: {position: [0.45, 0.15, 0.30], orientation: [1.0, 0.0, 0.0, 0.0]}, speed: 0.1}
        - MoveTo: {pose: {position: [0.35, -0.15, 0.30], orientation: [1.0, 0.0, 0.0, 0.0]}, speed: 0.1}"""


def moves(column: int) -> str:
    """MOVES for a place in a tree file that starts at `column`."""
    return MOVES.replace("\n", "\n" + " " * column)


TREES = {
    "moves": f"version: 1\nname: moves\nroot:\n  {moves(2)}\n",
    "person": f"""version: 1
name: ask_while_moving
root:
  Parallel:
    children:
      - {moves(8)}
      - AskHuman: {{prompt: "may I go on?", timeout: 1.5}}
""",
    "camera": f"""version: 1
name: move_while_seen
root:
  Sequence:
    children:
      - Wait: {{seconds: 1.0}}
      - ReactiveSequence:
          children:
            - ObjectVisible: {{object: red_cube, max_age: 0.3}}
            - {moves(14)}
""",
    "skill": "version: 1\nname: skill\nroot:\n  Skill: {skill: broken}\n",
}
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
       "MKL_NUM_THREADS": "1", "MUJOCO_GL": "egl"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proxy:
    """A TCP relay from a local port to `target`; `cut()` closes every connection (a lost link)."""

    def __init__(self, target: int):
        self.port = free_port()
        self.target = target
        self._server = socket.create_server(("127.0.0.1", self.port))
        self._sockets: list[socket.socket] = [self._server]
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self._server.accept()
            except OSError:
                return
            upstream = socket.create_connection(("127.0.0.1", self.target))
            self._sockets += [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    @staticmethod
    def _pump(src: socket.socket, dst: socket.socket) -> None:
        try:
            while data := src.recv(65536):
                dst.sendall(data)
        except OSError:
            pass

    def cut(self) -> None:
        for s in self._sockets:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            s.close()


class Cell:
    """A simulated driver process, a bus session watching its state, and one runner process."""

    def __init__(self, work: Path):
        self.work = work
        self.port = free_port()
        self.driver = subprocess.Popen(
            [sys.executable, "-m", "bt_runtime", "serve", "driver", "--robot", "sim", "--no-multicast",
             "--listen", f"tcp/127.0.0.1:{self.port}"], cwd=ROOT, env=ENV, text=True,
            stdout=subprocess.PIPE, stderr=open(work / "driver.err", "w"))
        assert "serving on" in self.driver.stdout.readline(), (work / "driver.err").read_text()
        self.bus = Bus(BusConfig(connect=[f"tcp/127.0.0.1:{self.port}"], multicast=False))
        self.states: list[tuple[float, bool]] = []
        self.requests: list[dict] = []
        self.bus.subscribe(self.bus.keys.state, lambda m: self.states.append((time.time(), m["moving"])), kind="state")
        self.bus.subscribe(self.bus.keys.hri_request, self.requests.append, kind="hri.request")
        self.log = work / "run.jsonl"
        self.run: subprocess.Popen | None = None

    def start(self, tree: str, *args: str, port: int | None = None, env: dict | None = None) -> None:
        path = self.work / "tree.yaml"
        path.write_text(TREES[tree])
        self.run = subprocess.Popen(
            [sys.executable, "-m", "bt_runtime", "run", str(path), "--robot", "remote", "--log", str(self.log),
             "--no-multicast", "--connect", f"tcp/127.0.0.1:{port or self.port}", *args],
            cwd=ROOT, env={**ENV, **(env or {})}, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE)

    def wait_moving(self, seconds: float = 1.5, timeout: float = 30.0) -> None:
        """Until the arm has been moving for `seconds` (the run is well under way)."""
        end = time.monotonic() + timeout
        since = None
        while time.monotonic() < end:
            moving = bool(self.states) and self.states[-1][1]
            since = (since or time.time()) if moving else None
            if since is not None and time.time() - since >= seconds:
                return
            time.sleep(0.01)
        raise RuntimeError(f"the arm never moved: {self.finish()} {self.run.args}")

    def at_rest_after(self, t0: float, timeout: float = 5.0, hold: float = 0.3) -> float | None:
        """Seconds from wall time `t0` to the first state message after it with the arm at rest and staying
        so for `hold` s (the arm pauses for an instant where the back-and-forth motion turns)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            states = list(self.states)
            for i, (t, moving) in enumerate(states):
                if t >= t0 and not moving and states[-1][0] >= t + hold and not any(
                        m for t2, m in states[i:] if t2 <= t + hold):
                    return t - t0
            time.sleep(0.05)
        return None

    def max_state_gap(self, t0: float, t1: float) -> float:
        times = [t for t, _ in self.states if t0 <= t <= t1]
        return float(np.diff(times).max()) if len(times) > 1 else float("nan")

    def finish(self, timeout: float = 30.0) -> dict:
        """Wait for the runner; its exit code, summary line, failure cause and whether the log has its end."""
        result = outcome(self.run, self.log, timeout)
        self.err = result.pop("stderr")
        return result

    def driver_said(self, word: str) -> str:
        """The driver's last log line holding `word`, without its logger prefix."""
        lines = [line for line in (self.work / "driver.err").read_text().splitlines() if word in line]
        return re.sub(r"^[A-Z]+:[\w.]+:", "", lines[-1]) if lines else f"(no '{word}' line)"

    def close(self) -> None:
        if self.run is not None and self.run.poll() is None:
            self.run.kill()
            self.run.communicate()
        self.bus.close()
        self.driver.kill()
        self.driver.communicate()


def outcome(run: subprocess.Popen, log: Path, timeout: float = 30.0) -> dict:
    """Wait for a runner process; its exit code, summary line, the failure cause its flight log `log`
    shows, whether the log has its end record, and its standard error."""
    try:
        _, err = run.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        run.kill()
        _, err = run.communicate()
    lines = log.read_text().splitlines() if log.exists() else []
    records = []
    for line in lines:
        try:
            records.append(json.loads(line))
        except ValueError:
            pass  # a line cut off by the fault
    types = {n["id"]: n["type"] for r in records if r.get("ev") == "start" for n in r["nodes"]}
    failed = [r["node"] for r in records if r.get("ev") == "status" and r.get("to") == "FAILURE"]
    first = [r["node"] for r in records if r.get("ev") == "status" and r.get("to") == "FAILURE"
             and r["tick"] == min(r2["tick"] for r2 in records if r2.get("to") == "FAILURE")] if failed else []
    cause = next((r["message"] for r in reversed(records) if r.get("ev") == "feedback" and r["node"] in failed),
                 f"{types.get(max(first), '?')} failed" if first else None)
    summary = [line for line in err.splitlines() if line.strip() and not line.startswith(("flight log", "recording"))]
    return {"code": run.returncode, "summary": summary[-1] if summary else "", "cause": cause,
            "end": bool(records) and records[-1].get("ev") == "end", "stderr": err}


def log_failure_after(log: Path, run: subprocess.Popen, t0: float, timeout: float = 10.0,
                      clock: Callable[[], float] = time.time) -> float | None:
    """Seconds from `t0` (on `clock`) until the flight log `log` of the runner `run` shows a node failing
    (the tree's reaction); None when the runner ended first or it did not within `timeout`."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if log.exists() and '"to":"FAILURE"' in log.read_text():
            return clock() - t0
        if run.poll() is not None:
            return None
        time.sleep(0.002)
    return None


def _signal_runner(sig: int) -> Callable[[Cell], dict]:
    def fault(cell: Cell) -> dict:
        cell.start("moves")
        cell.wait_moving()
        t0 = time.time()
        cell.run.send_signal(sig)
        rest = cell.at_rest_after(t0)
        if sig == signal.SIGSTOP:
            cell.run.kill()
        return {"rest": rest, "driver": cell.driver_said("stopping the arm"), **cell.finish()}
    return fault


def link_cut(cell: Cell) -> dict:
    proxy = Proxy(cell.port)
    cell.start("moves", "--mode", "client", port=proxy.port)  # a client: no other path to the driver
    cell.wait_moving()
    t0 = time.time()
    proxy.cut()
    react = log_failure_after(cell.log, cell.run, t0)  # first: it times what it sees when it looks (at_rest_after waits 0.3 s more)
    return {"rest": cell.at_rest_after(t0), "react": react, **cell.finish()}


def _signal_driver(sig: int) -> Callable[[Cell], dict]:
    def fault(cell: Cell) -> dict:
        cell.start("moves")
        cell.wait_moving()
        t0 = time.time()
        cell.driver.send_signal(sig)
        react = log_failure_after(cell.log, cell.run, t0)
        return {"rest": None, "react": react, **cell.finish()}
    return fault


HOSTILE = """
import json, sys, time
from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus, BusConfig
n = 60_000
bus = Bus(BusConfig(connect=[f"tcp/127.0.0.1:{sys.argv[1]}"], multicast=False))
holder, refused, windows = None, [], []
for op, args in (("move_to", {"position": [0.4, 0.0, 0.3], "orientation": [1, 0, 0, 0], "speed": 1e-7}),
                 ("execute", {"t": [60 * i / (n - 1) for i in range(n)], "position": [[0.4, 0.0, 0.3]] * n,
                              "orientation": [[1.0, 0.0, 0.0, 0.0]] * n}),
                 ("release", {}), ("limits", {"junk": "x" * (30 * 2**20)})):
    msg = messages.message("command", client=holder or "intruder", op=op, args=args)
    t0 = time.time()
    reply = bus.query(bus.keys.command, msg, timeout=5.0, kind="reply")[0]
    windows.append((t0, time.time()))
    refused.append(f"{op}: {reply.get('error')}")
    holder = holder or (reply.get("error") or "").rsplit("leased by ", 1)[-1]
print(json.dumps({"refused": refused, "windows": windows}))
bus.close()
"""


def hostile(cell: Cell) -> dict:
    """Another client process: commands without the lease (a move at 1e-7 m/s, a 60 s execute of 60 000
    samples, a release in the runner's name) and a 30 MB query; then the run is interrupted to end it.
    The state gap is the longest while a query was on its way (building the messages is the sender's
    work, on the same two cores)."""
    cell.start("moves")
    cell.wait_moving()
    out = subprocess.run([sys.executable, "-c", HOSTILE, str(cell.port)], cwd=ROOT, env=ENV, capture_output=True,
                         text=True, timeout=60)
    sent = json.loads(out.stdout) if out.stdout else {"refused": [out.stderr[-300:]], "windows": []}
    time.sleep(1.0)
    still_moving = cell.states[-1][1]
    cell.run.send_signal(signal.SIGINT)
    gap = max((cell.max_state_gap(t0, t1 + 0.05) for t0, t1 in sent["windows"]), default=float("nan"))
    return {"rest": None, "gap": gap, "moving": still_moving,
            "refused": sent["refused"], **cell.finish()}


def _full_disk(last_line: bytes) -> Callable[[Cell], dict]:
    """Once the flight log's last line matches `last_line` (a move's feedback), the runner's file-size limit
    (RLIMIT_FSIZE, its soft limit set from here by prlimit) is set one byte past what the log holds, so its
    next write fails. The fault is that write: the kernel writes up to the limit, then refuses the rest."""
    pattern = re.compile(rb'"message":"move: ' + last_line + rb'"}\n$')

    def fault(cell: Cell) -> dict:
        cell.start("moves")
        cell.wait_moving(0.1)   # under way: the line awaited below is mid-move
        end, limit = time.monotonic() + 10.0, None
        while limit is None and cell.run.poll() is None and time.monotonic() < end:
            held = cell.log.read_bytes()
            if pattern.search(held):
                resource.prlimit(cell.run.pid, resource.RLIMIT_FSIZE, (len(held) + 1, resource.RLIM_INFINITY))
                # a line written before the limit took effect: set it again past that line
                limit = len(held) + 1 if cell.log.stat().st_size <= len(held) + 1 else None
            time.sleep(0.002)
        while limit and cell.log.stat().st_size < limit and cell.run.poll() is None and time.monotonic() < end:
            time.sleep(0.002)
        full, size = time.time(), cell.log.stat().st_size
        rest = cell.at_rest_after(full) if size == limit else None
        return {"rest": rest, "size": size, "limit": limit, **cell.finish()}
    return fault


def person_silent(cell: Cell) -> dict:
    cell.start("person")
    end = time.monotonic() + 30
    while not cell.requests and time.monotonic() < end:
        time.sleep(0.01)
    deadline = cell.requests[0]["deadline"]
    return {"rest": cell.at_rest_after(deadline), **cell.finish()}


def camera_gone(cell: Cell) -> dict:
    """This process stands in for `serve vision`: it publishes the red cube at 10 Hz, then stops."""
    stop = threading.Event()

    def publish():
        while not stop.wait(0.1):
            now = time.time()
            record = {"name": "red_cube", "tag_id": 1, "position": [0.5, 0.0, 0.02], "quaternion": [0, 0, 0, 1.0],
                      "yaw": 0.0, "grasp_position": [0.5, 0.0, 0.02], "timestamp": now, "confidence": 1.0,
                      "observations": 10, "ambiguous": False, "candidates": [], "camera": "wrist_cam"}
            cell.bus.put(cell.bus.keys.vision_objects, {"v": 1, "kind": "objects", "time": now, "frame": "base",
                                                        "objects": [record]})
    threading.Thread(target=publish, daemon=True).start()
    cell.start("camera")
    cell.wait_moving()
    t0 = time.time()
    stop.set()
    return {"rest": cell.at_rest_after(t0), **cell.finish()}


def corrupt_model(cell: Cell) -> dict:
    models, demos = cell.work / "models", cell.work / "demos"
    models.mkdir()
    demos.mkdir()
    (models / "broken_dmp.npz").write_bytes(b"PK\x03\x04" + os.urandom(2000))
    t0 = time.time()
    cell.start("skill", env={"BT_RUNTIME_MODELS": str(models), "BT_RUNTIME_DEMOS": str(demos)})
    result = cell.finish()
    moved = any(m for t, m in cell.states if t >= t0)
    return {"rest": None, "moved": moved, **result}


FAULTS: dict[str, tuple[str, Callable[[Cell], dict]]] = {
    "runner killed": ("SIGKILL to the runner mid-motion", _signal_runner(signal.SIGKILL)),
    "runner frozen": ("SIGSTOP to the runner mid-motion (its session stays open)", _signal_runner(signal.SIGSTOP)),
    "bus link lost": ("the runner's only TCP link to the driver cut (a relay closed)", link_cut),
    "driver killed": ("SIGKILL to the driver mid-motion", _signal_driver(signal.SIGKILL)),
    "driver frozen": ("SIGSTOP to the driver mid-motion", _signal_driver(signal.SIGSTOP)),
    "hostile messages": ("another client: a move at 1e-7 m/s, a 60 s execute of 60 000 samples, a release in "
                         "the runner's name, a 30 MB query", hostile),
    "full disk": ("mid-move the runner may write one byte more (RLIMIT_FSIZE): its flight log's next line fails",
                  _full_disk(rb"[4-6]0%")),
    "full disk at a turn": ("as full disk, but the line that fails is a move's end and the next one's start",
                            _full_disk(rb"90%")),
    "corrupt model": ("the Skill's model file is 2 KB of random bytes", corrupt_model),
    "camera gone": ("the objects messages stop (the tree needs the cube seen within 0.3 s)", camera_gone),
    "person silent": ("nobody answers an AskHuman (timeout 1.5 s) beside the motion", person_silent),
}


def measure(name: str) -> dict:
    """Inject fault `name` into a fresh cell; what was measured (rest, react: seconds or None; code, cause,
    summary, end: the runner's outcome; and what the fault adds). The run's temporary folder reads WORK in
    the texts (the table stays the same from run to run)."""
    with tempfile.TemporaryDirectory() as work:
        cell = Cell(Path(work))
        try:
            got = FAULTS[name][1](cell)
        finally:
            cell.close()
    return {key: value.replace(work, "WORK") if isinstance(value, str) else value for key, value in got.items()}


def seconds(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f} s"


def row(name: str, how: str, got: dict) -> str:
    arm = seconds(got["rest"])
    if name.startswith("driver"):
        arm = "n/a: the simulated arm is in the driver's process"
    elif name == "hostile messages":
        arm = (f"not stopped: the run's motion went on ({'moving' if got['moving'] else 'NOT moving'} 1 s after); "
               f"longest state gap while a query was out {got['gap'] * 1000:.0f} ms")
    elif name == "corrupt model":
        arm = "never moved" if not got["moved"] else "MOVED"
    reports = got["cause"] or got["summary"]
    if name.startswith("runner"):
        reports = f"nothing (the runner is {'gone' if 'killed' in name else 'frozen'}); the driver: {got['driver']}"
    if name == "hostile messages":
        reports = "; ".join(got["refused"])
    if got.get("react") is not None:
        reports += f" (in the log {got['react']:.2f} s after the fault)"
    end = "yes" if got["end"] else "no"
    return f"| {name} | {how} | {arm} | {reports.replace('|', '/')} | {got['code']} | {end} |"


def matrix_main(doc: str, faults: dict, measure: Callable[[str], dict], row: Callable[[str, str, dict], str],
                header: str, markers: tuple[str, str]) -> int:
    """A fault matrix's command line: each fault measured (or those of --only), its row printed, and with
    --out the table (`header`, then the rows) written between `markers` of a markdown file."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--out", help="write the table into this markdown file (between its markers)")
    parser.add_argument("--only", nargs="*", choices=sorted(faults), help="these faults only")
    args = parser.parse_args()
    rows = []
    for name in args.only or faults:
        rows.append(row(name, faults[name][0], measure(name)))
        print(rows[-1], flush=True)
    columns = header.count("|") - 1
    table = "\n".join([header, "|" + " --- |" * columns, *rows])
    if args.out:
        write_block(Path(args.out), *markers, table, "python " + " ".join(sys.argv))
    return 0


def main() -> int:
    return matrix_main(__doc__, FAULTS, measure, row,
                       "| fault | injected | arm at rest after | the tree reports | exit | `end` record |",
                       ("<!-- faults table: bench/faults.py -->", "<!-- end of the faults table -->"))


if __name__ == "__main__":
    sys.exit(main())
