"""Every file the project reads is read only when it is a regular file, within a bound (red-team X6, C7,
D3): a link to /dev/zero grew `validate` of an XML tree to 2 GB in 6 s, a scenario file to 2.5 GB and a
demonstration to 3 GB, and a FIFO hung each of them. Each is now one message naming the file and what it
is, at once. The /dev/zero cases run in a child process under a memory limit, so that a reader that
regresses fails there instead of exhausting the machine."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from bt_runtime.util.fileio import read_bytes
from tests.security.timebox import within

ROOT = Path(__file__).resolve().parents[2]

# kind -> (file name, the call that reads it: Python source with PATH and FOLDER set)
READERS = {
    "YAML tree": ("tree.yaml", "from bt_runtime.tree.treefile import read_tree; read_tree(PATH)"),
    "XML tree": ("tree.xml", "from bt_runtime.tree.treefile import read_tree; read_tree(PATH)"),
    "scenario": ("scenario.yaml", "from drivers.sim import randomize; randomize.spec(str(PATH))"),
    "--set @FILE": ("preset.yaml", "from bt_runtime.cli.argtypes import parse_sets; parse_sets(['@' + str(PATH)])"),
    "demonstration": ("pick_000.csv", "import skills; skills.load_demos(PATH)"),
    "model": ("pick_dmp.npz", "import skills; skills.load_model(PATH)"),
    "glossary": ("glossary.yaml", "from perception import load_glossary; load_glossary(PATH)"),
    "hand-eye": ("hand_eye.yaml", "from perception.hand_eye import load_hand_eye; load_hand_eye(PATH)"),
    "hyperparameters": ("hyperparameters.yaml", "from skills import METHODS; from skills.params import "
                        "skill_hyperparameters; skill_hyperparameters(FOLDER, METHODS)"),
    "flight log": ("run.jsonl", "from bt_runtime.observe.replay import read_log; read_log(PATH)"),
    "recording": ("run.mcap", "from bt_runtime.observe.replay import read_log; read_log(PATH)"),
}
PROBE = """
import json, sys
from pathlib import Path
out = {}
for kind, (folder, name, code) in json.loads(sys.argv[1]).items():
    PATH, FOLDER = Path(folder) / name, Path(folder)
    try:
        exec(code)
        out[kind] = "read without complaint"
    except Exception as exc:
        out[kind] = f"{type(exc).__name__}: {exc}"
print(json.dumps(out))
"""


def read(kind: str, path: Path) -> str:
    """What reading `path` as a `kind` file raised (a FIFO that blocks fails the test after 30 s: a bound for a
    hang, not for how fast a loaded machine reads)."""
    try:
        with within(30.0, f"reading a {kind} file"):
            exec(READERS[kind][1], {"PATH": path, "FOLDER": path.parent})
    except TimeoutError:
        raise
    except Exception as exc:  # noqa: BLE001 - each reader raises its own kind of UserError (a scenario: ValueError)
        return str(exc)
    return "read without complaint"


@pytest.mark.parametrize("kind", READERS)
def test_a_fifo_is_refused_without_opening_it(tmp_path, kind):
    path = tmp_path / READERS[kind][0]
    os.mkfifo(path)
    message = read(kind, path)
    assert str(path) in message and "not a regular file (a FIFO)" in message


@pytest.fixture(scope="module")
def zero_links(tmp_path_factory) -> dict[str, str]:
    """What each reader said of a link to /dev/zero, read in a child limited to 1 GB of address space."""
    cases = {}
    for kind, (name, code) in READERS.items():
        folder = tmp_path_factory.mktemp("zero")
        (folder / name).symlink_to("/dev/zero")
        cases[kind] = (str(folder), name, code)

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))

    done = subprocess.run([sys.executable, "-c", PROBE, json.dumps(cases)], capture_output=True, text=True,
                          timeout=120, cwd=ROOT, preexec_fn=limit, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr
    return {kind: (message, Path(cases[kind][0]) / cases[kind][1]) for kind, message in json.loads(done.stdout).items()}


@pytest.mark.parametrize("kind", READERS)
def test_a_link_to_dev_zero_is_refused(zero_links, kind):
    message, path = zero_links[kind]
    assert str(path) in message and "not a regular file (a character device)" in message, message


def test_a_file_over_its_bound_is_refused_from_its_size(tmp_path):
    path = tmp_path / "big.csv"
    with open(path, "wb") as f:
        f.truncate(64 << 20)   # sparse: 64 MB that take no disk
    with pytest.raises(OSError, match="larger than 32 MB") as info:
        read_bytes(path, 32 << 20)
    assert info.value.filename == str(path)
    assert read_bytes(path, 64 << 20)[:4] == bytes(4)
