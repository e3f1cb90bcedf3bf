"""QA sweep of every `bt-runtime` sub-command with bad input, as a user would type it.

Each case must give one message on stderr naming the offending thing (file and line where it applies),
a non-zero exit (2 for invalid input) and no traceback. Most cases run in-process through
`bt_runtime.cli.main.main`; subprocesses only where the real process matters (entry point, Ctrl-C, imports).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bt_runtime.cli import main as cli
from bt_runtime.util.errors import UserError
from bt_runtime.util.fileio import atomic_open

ROOT = Path(__file__).resolve().parents[2]
TREE = ROOT / "trees" / "examples" / "core_demo.yaml"
DEMOS = ROOT / "data" / "demos" / "pick"
BT_RUNTIME = Path(sys.executable).with_name("bt-runtime")
HEADER = "t,x,y,z,qx,qy,qz,qw,gripper\n"


@pytest.fixture(scope="module")
def bad(tmp_path_factory) -> Path:
    """A folder of broken inputs; the cases refer to them by relative name."""
    d = tmp_path_factory.mktemp("bad")
    (d / "adir").mkdir()
    (d / "empty_demos").mkdir()
    (d / "bad_demos").mkdir()
    (d / "bad_demos" / "d.csv").write_text(HEADER + "0,a,2,3,0,0,0,1,0\n")
    (d / "short.csv").write_text(HEADER + "0,1,2\n")
    (d / "afile").write_text("x")
    (d / "tree.yaml").write_text("version: 1\nroot:\n  NoSuchNode: {}\n")
    (d / "syntax.yaml").write_text("version: 1\nroot: [unclosed\n")
    (d / "glossary.yaml").write_text("objects: [unclosed\n")
    (d / "log.jsonl").write_text('{"not json\n')
    (d / "notimage.png").write_text("hello")
    import cv2
    import numpy as np

    cv2.imwrite(str(d / "blank.png"), np.full((60, 80, 3), 255, np.uint8))
    return d


def run_main(argv: list[str], capsys) -> tuple[int, str]:
    """Exit status and stderr of `bt-runtime ARGV` run in-process (argparse errors included)."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse rejects a value: usage and message on stderr, exit 2
        code = exc.code
    return code, capsys.readouterr().err


# (argv, exit status, texts the message must contain); {d} is the folder of broken inputs
CASES = [
    (["validate", "{d}/missing.yaml"], 2, ["missing.yaml", "No such file"]),
    (["validate", "{d}/adir"], 2, ["adir", "Is a directory"]),
    (["validate", "{d}/tree.yaml", str(TREE)], 2, ["tree.yaml:3:", "NoSuchNode", "1 of 2 file(s) invalid"]),
    (["show", "{d}/tree.yaml"], 2, ["tree.yaml:3:", "NoSuchNode"]),
    (["show", "{d}/syntax.yaml"], 2, ["syntax.yaml:", "YAML"]),
    (["show", "{d}/missing.yaml"], 2, ["missing.yaml"]),
    (["run", "{d}/missing.yaml", "--robot", "none"], 2, ["missing.yaml"]),
    (["run", "{d}/adir", "--robot", "none"], 2, ["adir", "Is a directory"]),
    (["run", str(TREE), "--robot", "bogus"], 2, ["unknown robot backend 'bogus'"]),
    (["run", str(TREE), "--robot", "none", "--rate", "0"], 2, ["--rate", "'0'"]),
    (["run", str(TREE), "--robot", "none", "--rate", "nan"], 2, ["--rate", "'nan'"]),
    (["run", str(TREE), "--robot", "none", "--rate", "fast"], 2, ["--rate", "'fast'"]),
    (["run", str(TREE), "--robot", "none", "--time-limit", "-1"], 2, ["--time-limit", "'-1'"]),
    (["run", str(TREE), "--robot", "none", "--set", "=3"], 2, ["--set '=3'"]),
    (["run", str(TREE), "--robot", "none", "--set", "orders=[1"], 2, ["--set 'orders=[1'", "YAML"]),
    (["run", str(TREE), "--robot", "none", "--log", "{d}/adir"], 2, ["--log", "adir"]),
    (["run", str(TREE), "--robot", "none", "--log", "{d}/afile/run.jsonl"], 2, ["--log", "afile/run.jsonl"]),
    (["nodes", "NoSuchNode"], 2, ["unknown node type 'NoSuchNode'"]),
    (["schema", "--out", "{d}/adir"], 2, ["cannot write", "adir", "Is a directory"]),
    (["schema", "--out", "{d}/afile/schema.json"], 2, ["cannot write", "afile/schema.json"]),
    (["replay", "{d}/missing.jsonl"], 2, ["missing.jsonl"]),
    (["replay", "{d}/adir"], 2, ["adir", "Is a directory"]),
    (["replay", "{d}/log.jsonl"], 2, ["log.jsonl:1:"]),
    (["replay", "{d}/short.csv", "--tick", "3"], 2, ["short.csv:1:"]),
    (["detect", "{d}/missing.png", "--fovy", "60"], 2, ["missing.png"]),
    (["detect", "{d}/notimage.png", "--fovy", "60"], 2, ["notimage.png", "not an image"]),
    (["detect", "{d}/adir", "--fovy", "60"], 2, ["adir"]),
    (["detect", "{d}/blank.png", "--fovy", "200"], 2, ["--fovy", "200"]),
    (["detect", "{d}/blank.png", "--camera-matrix", "a,b,c,d"], 2, ["--camera-matrix", "'a,b,c,d'"]),
    (["detect", "{d}/blank.png", "--fovy", "60", "--dist", "1,2"], 2, ["--dist", "'1,2'"]),
    (["detect", "{d}/blank.png", "--fovy", "60", "--glossary", "{d}/glossary.yaml"], 2, ["glossary.yaml:"]),
    (["detect", "{d}/blank.png", "--fovy", "60", "--glossary", "{d}/missing.yaml"], 2, ["missing.yaml"]),
    (["detect", "{d}/blank.png", "--fovy", "60", "--debug", "{d}/adir"], 2, ["cannot write", "adir"]),
    (["detect", "{d}/blank.png", "--fovy", "60", "--debug", "{d}/out.nosuchformat"], 2, ["'.nosuchformat'"]),
    (["train", "pick", "--method", "dmp", "--demos", "{d}/missing", "--out", "{d}/m.npz"], 2, ["missing"]),
    (["train", "pick", "--method", "dmp", "--demos", "{d}/empty_demos", "--out", "{d}/m.npz"], 2,
     ["empty_demos", "no *.csv"]),
    (["train", "pick", "--method", "dmp", "--demos", "{d}/bad_demos", "--out", "{d}/m.npz"], 2,
     ["d.csv:2:", "column x"]),
    (["train", "pick", "--method", "dmp", "--demos", "{d}/short.csv", "--out", "{d}/m.npz"], 2, ["short.csv:2:"]),
    (["train", "pick", "--method", "dmp", "--demos", "{d}/notimage.png", "--out", "{d}/m.npz"], 2,
     ["notimage.png:1:", "missing column"]),
    (["train", "pick", "--method", "dmp", "--n-basis", "0", "--demos", str(DEMOS), "--out", "{d}/m.npz"], 2,
     ["n_basis", "0"]),
    (["train", "pick", "--method", "gmm", "--n-basis", "5", "--demos", str(DEMOS), "--out", "{d}/m.npz"], 2,
     ["--n-basis", "--method gmm"]),
    (["train", "pick", "--method", "replay", "--demo-index", "99", "--demos", str(DEMOS), "--out", "{d}/m.npz"],
     2, ["demo_index 99"]),
    (["train", "pick", "--method", "replay", "--demos", str(DEMOS), "--out", "{d}/adir"], 2,
     ["cannot write", "adir", "Is a directory"]),
    (["train", "pick", "--method", "replay", "--demos", str(DEMOS), "--out", "{d}/afile/m.npz"], 2,
     ["cannot write", "afile/m.npz"]),
    (["evaluate-skill", "pick", "--demos", "{d}/short.csv"], 2, ["short.csv:2:"]),
    (["evaluate-skill", "pick", "--demos", "{d}/missing"], 2, ["missing"]),
    (["record", "juggle", "--out", "{d}/rec"], 2, ["'juggle'", "pick"]),
    (["record", "pick", "--out", "{d}/rec", "--count", "0"], 2, ["--count"]),
    (["record", "pick", "--out", "{d}/rec", "--rate", "nan"], 2, ["--rate"]),
    (["record", "pick", "--out", "{d}/afile", "--count", "1"], 2, ["--out", "afile"]),
    (["record", "pick", "--robot", "xarm", "--out", "{d}/rec"], 2, ["--ip"]),
    (["serve", "driver", "--robot", "xarm"], 2, ["--ip"]),
    (["serve", "driver", "--robot", "sim", "--rate", "0"], 2, ["--rate"]),
    (["monitor", "--zenoh-config", "{d}/missing.json5", "--time-limit", "0.1"], 2, ["missing.json5"]),
    (["monitor", "--connect", "garbage", "--time-limit", "0.1"], 2, ["connect", "garbage"]),
    (["eval", str(TREE), "--trials", "1", "--rate", "0"], 2, ["--rate", "'0'"]),
    (["eval", str(TREE), "--trials", "1", "--time-limit", "-1"], 2, ["--time-limit"]),
    (["eval", str(TREE), "--trials", "0"], 2, ["--trials", "'0'"]),
    (["view", "--port", "-1"], 2, ["--port", "-1"]),
    (["replay", "{log}", "--view", "--port", "70000"], 2, ["--port", "70000"]),
]


@pytest.fixture(scope="module")
def good_log(tmp_path_factory) -> Path:
    """A real flight log of the robot-free demo tree."""
    log = tmp_path_factory.mktemp("log") / "run.jsonl"
    assert cli.main(["run", str(TREE), "--robot", "none", "--log", str(log), "--set", "orders=[a]"]) == 0
    return log


@pytest.mark.parametrize(("argv", "code", "texts"), CASES, ids=lambda v: " ".join(v)[:70] if isinstance(v, list)
                         else None)
def test_bad_input_gives_one_clear_message(argv, code, texts, bad, good_log, capsys):
    argv = [a.format(d=bad, log=good_log) for a in argv]
    status, err = run_main(argv, capsys)
    assert status == code, err
    assert "Traceback" not in err
    for text in texts:
        assert text in err, f"{text!r} not in stderr:\n{err}"
    assert not list(bad.glob("**/*.tmp")), "a failed write left its temporary file"


def test_unwritable_log_fails_before_the_robot_backend_starts(bad, monkeypatch, capsys):
    def no_backend(*_args, **_kwargs):
        raise AssertionError("the backend started although the log cannot be written")

    monkeypatch.setattr(cli, "make_backend", no_backend)
    status, err = run_main(["run", str(TREE), "--robot", "sim", "--log", "/proc/no/such/run.jsonl"], capsys)
    assert status == 2 and "--log /proc/no/such/run.jsonl" in err and "Traceback" not in err


def test_record_help_names_every_skill_the_teacher_knows(capsys):
    from drivers.sim.teacher import SKILLS

    with pytest.raises(SystemExit):
        cli.main(["record", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert all(skill in help_text for skill in SKILLS)


def test_atomic_write_keeps_the_old_file_when_the_writer_fails(tmp_path):
    target = tmp_path / "model.npz"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_open(target, "wb") as f:
        f.write(b"half")
        raise RuntimeError("the writer failed")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.npz"]


def test_atomic_write_names_the_path_it_cannot_write(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(UserError, match="afile/out.json"):
        with atomic_open(tmp_path / "afile" / "out.json") as f:
            f.write("{}")


@pytest.mark.slow
def test_real_process_prints_no_traceback(tmp_path):
    """The installed entry point: exit 2 and one message, and starting it imports no heavy plugin deps."""
    proc = subprocess.run([str(BT_RUNTIME), "schema", "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == f"error: cannot write {tmp_path}: Is a directory"
    probe = ("import sys; from bt_runtime.cli.main import build_parser; build_parser(); "
             "print(sorted(m for m in ('sklearn', 'cv2', 'mujoco', 'scipy.signal', 'matplotlib') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.stdout.strip() == "[]", proc.stdout + proc.stderr


@pytest.mark.slow
def test_ctrl_c_during_a_simulated_run_exits_130_and_ends_the_log(tmp_path):
    tree = ROOT / "trees" / "pick_and_place.yaml"
    tree = tree if tree.exists() and cli.main(["validate", str(tree)]) == 0 else TREE
    log = tmp_path / "run.jsonl"
    env = dict(os.environ, MUJOCO_GL="egl")
    longer = ["--set", "orders=[a, b, c, d, e, f, g, h, i, j, k, l]"] if tree == TREE else []
    proc = subprocess.Popen([str(BT_RUNTIME), "run", str(tree), "--robot", "sim", "--log", str(log), *longer],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if log.exists() and len(log.read_text().splitlines()) > 3:  # ticking
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()[1]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "(interrupted)" in err
    assert json.loads(log.read_text().splitlines()[-1])["ev"] == "end"
