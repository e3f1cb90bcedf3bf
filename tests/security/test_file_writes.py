"""Every file the project writes is created new or replaces a regular file (red-team M2, M3, M4, M5): a link
planted at `--record` or `--log` had its target overwritten, a FIFO blocked the run before it started, and
a full disk was reported as a node crash (`OSError ... in close`) or masked by a second error in the
clean-up (`list.remove(x): x not in list`)."""

from __future__ import annotations

import os
import resource
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from bt_runtime import load_tree
from bt_runtime.cli.main import main
from bt_runtime.observe.mcap_recorder import McapRecorder
from bt_runtime.observe.replay import read_log
from bt_runtime.run.runner import Runner
from bt_runtime.util.errors import EXIT_INVALID, UserError
from tests.security.timebox import within

ROOT = Path(__file__).resolve().parents[2]
SHORT = "version: 1\nname: short\nroot: {Wait: {seconds: 0.3}}\n"
CHATTY = ("version: 1\nname: chatty\nroot:\n  Repeat:\n    times: 200\n    child:\n      Sequence:\n        children:\n"
          "          - Log: {message: a message long enough to fill a small disk quickly}\n"
          "          - Wait: {seconds: 0.01}\n")
# the option, the file it names, the rest of the command
WRITERS = {
    "--record": (lambda f: ["run", "t.yaml", "--robot", "none", "--record", f], "run.mcap"),
    "--log": (lambda f: ["run", "t.yaml", "--robot", "none", "--log", f], "run.jsonl"),
    "schema --out": (lambda f: ["schema", "--out", f], "schema.json"),
    "train --out": (lambda f: ["train", "pick", "--method", "replay", "--demos", str(ROOT / "data/demos/pick"),
                               "--out", f], "pick.npz"),
}


def cli(folder: Path, argv: list[str], capsys) -> tuple[int, str]:
    (folder / "t.yaml").write_text(SHORT)
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        with within(30.0, " ".join(argv)):   # a bound for a hang, not for how fast a loaded machine writes
            code = main(argv)
    finally:
        os.chdir(cwd)
    return code, capsys.readouterr().err


@pytest.mark.parametrize("writer", WRITERS)
def test_a_link_at_the_path_is_refused_and_its_target_kept(tmp_path, capsys, writer):
    argv, name = WRITERS[writer]
    (tmp_path / "precious.txt").write_text("precious\n")
    (tmp_path / name).symlink_to("precious.txt")
    code, err = cli(tmp_path, argv(name), capsys)
    assert code == EXIT_INVALID and "not a regular file (a symbolic link)" in err and name in err
    assert (tmp_path / "precious.txt").read_text() == "precious\n" and (tmp_path / name).is_symlink()


@pytest.mark.parametrize("writer", WRITERS)
def test_a_fifo_at_the_path_is_refused_at_once(tmp_path, capsys, writer):
    argv, name = WRITERS[writer]
    os.mkfifo(tmp_path / name)
    code, err = cli(tmp_path, argv(name), capsys)   # opening the FIFO would block until a reader comes
    assert code == EXIT_INVALID and "not a regular file (a FIFO)" in err
    assert stat.S_ISFIFO((tmp_path / name).lstat().st_mode)


def test_a_recording_replaces_a_regular_file_by_a_new_one_keeping_its_mode(tmp_path, capsys):
    old = tmp_path / "run.mcap"
    old.write_text("an older recording")
    os.chmod(old, 0o640)
    twin = tmp_path / "twin.mcap"
    os.link(old, twin)      # a hard link: the old inode, which must not be written through
    assert cli(tmp_path, WRITERS["--record"][0]("run.mcap"), capsys)[0] == 0
    assert twin.read_text() == "an older recording"
    assert stat.S_IMODE(old.stat().st_mode) == 0o640 and old.read_bytes()[:5] == b"\x89MCAP"


def run_full(folder: Path, tree: str, fsize: int, *options: str) -> subprocess.CompletedProcess:
    """`run t.yaml --robot none OPTIONS` with files limited to `fsize` bytes: a disk that fills up."""
    (folder / "t.yaml").write_text(tree)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "bt_runtime", "run", "t.yaml", "--robot", "none", *options],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=60,
                          preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize)))


@pytest.mark.parametrize("tree, options", [(SHORT, ()), (CHATTY.replace("200", "60"), ("--realtime",))],
                         ids=["when it is finished", "while it runs"])
def test_a_recording_that_fills_the_disk_is_one_message_naming_it(tmp_path, tree, options):
    """M4: the short run's recording is all written by close(), the chatty one's first chunk by the writer
    thread a second into the run (which then stops)."""
    done = run_full(tmp_path, tree, 1000, "--record", "run.mcap", *options)
    assert done.returncode == EXIT_INVALID, done.stderr
    assert done.stderr.strip().splitlines()[-1] == "error: --record run.mcap: writing the recording failed: File too large"
    assert "raised" not in done.stderr and "Traceback" not in done.stderr


def test_a_flight_log_whose_first_write_fails_is_reported_as_such(tmp_path):
    """M5: the start record did not fit, so the recorder never subscribed, and its clean-up raised."""
    done = run_full(tmp_path, SHORT, 100, "--log", "run.jsonl")
    assert done.returncode == EXIT_INVALID, done.stderr
    assert done.stderr.strip() == ("error: cannot write the flight log run.jsonl: File too large; the tree was halted "
                                   "(the log ends at the last tick written)")


class StopFails:
    """An observer whose stop raises, as a flight log's does when its last write fails."""

    def start(self, tree, context):
        pass

    def tick(self, tree, tick_count, now):
        pass

    def stop(self, tree, status):
        raise UserError("cannot write the flight log: No space left on device")


def test_an_observer_that_fails_to_stop_leaves_the_recording_finished(tmp_path):
    (tmp_path / "t.yaml").write_text(SHORT)
    recording = tmp_path / "run.mcap"
    with pytest.raises(UserError, match="No space left on device"):
        Runner(load_tree(tmp_path / "t.yaml"), observers=[StopFails(), McapRecorder(recording)]).run()
    log = read_log(recording)
    assert log.end["status"] == "SUCCESS" and not log.warnings   # finished, with its footer
