"""Hostile tree files and CLI values (the red-team sweep's A3, A7, A8, A9, A11, A16, A17, A19, A22, B13,
B14, F8): each is refused with a message, in bounded time and memory, without running code."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import time

import pytest

from bt_runtime.cli.main import main
from bt_runtime.core.registry import Param
from bt_runtime.core.validate import type_problem
from bt_runtime.tree.treefile import read_tree
from bt_runtime.tree.yamlsource import ALIAS_BUDGET
from bt_runtime.util.errors import TreeError, UserError
from bt_runtime.util.fileio import write_atomic

# A3: 545 bytes, ten levels of ten aliases: 10^10 strings if every alias is copied
LAUGHS = "version: 1\na0: &a0 [" + ",".join(['"lol"'] * 10) + "]\n" + "".join(
    f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 10) + "]\n" for i in range(1, 10)) + "root: Success\n"


def write(tmp_path, text: str, name: str = "tree.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def problems(path, **kwargs) -> str:
    with pytest.raises(TreeError) as info:
        read_tree(path, **kwargs)
    return str(info.value)


def test_an_alias_bomb_is_refused_at_once(tmp_path):
    path = write(tmp_path, "version: 1\nblackboard:\n" + "".join(f"  {line}\n" for line in LAUGHS.splitlines()[1:-1])
                 + "root: Success\n")
    started = time.perf_counter()
    message = problems(path)
    assert time.perf_counter() - started < 2.0
    assert f"YAML aliases expand to more than {ALIAS_BUDGET} values" in message


def test_modest_aliases_still_work(tmp_path):
    path = write(tmp_path, "version: 1\nblackboard:\n  home: &home [0.3, 0.0, 0.3, 1, 0, 0, 0]\n"
                 "  poses: [*home, *home, *home]\nroot: Success\n")
    assert read_tree(path).blackboard["poses"] == [[0.3, 0.0, 0.3, 1, 0, 0, 0]] * 3


def test_deep_nesting_is_an_error_not_a_traceback(tmp_path):
    depth = 499  # under libyaml's own limit of 1000, over Python's recursion limit in the builder
    body = "root: " + "{Inverter: {child: " * depth + "Success" + "}}" * depth + "\n"
    message = problems(write(tmp_path, "version: 1\n" + body))
    assert "nesting too deep" in message


def test_a_device_as_tree_file_is_refused(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    assert "not a regular file" in problems(fifo)  # and no hang: a FIFO is not opened


@pytest.mark.parametrize("include", ["/etc/passwd", "../outside.yaml"])
def test_includes_stay_in_the_trees_folder(tmp_path, include):
    (tmp_path / "outside.yaml").write_text("version: 1\nsubtrees: {s: {root: Success}}\n")
    tree_dir = tmp_path / "trees"
    tree_dir.mkdir()
    path = write(tree_dir, f"version: 1\ninclude: ['{include}']\nroot: Success\n")
    message = problems(path)
    assert "is outside the tree's folder" in message and "--include-dir" in message


def test_include_dir_widens_the_confinement(tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "common.yaml").write_text("version: 1\nsubtrees: {s: {root: Success}}\n")
    tree_dir = tmp_path / "trees"
    tree_dir.mkdir()
    path = write(tree_dir, "version: 1\ninclude: [../lib/common.yaml]\nroot: {SubTree: {ref: s}}\n")
    assert "s" in read_tree(path, include_dirs=[lib]).subtrees
    assert main(["validate", str(path), "--include-dir", str(lib)]) == 0


def test_an_included_non_tree_file_is_not_echoed(tmp_path):
    write(tmp_path, "root:*:20228:0:99999:7:::\ndaemon:*:20228:0:99999:7:::\n", "secret.yaml")
    message = problems(write(tmp_path, "version: 1\ninclude: [secret.yaml]\nroot: Success\n"))
    assert "not a tree file" in message
    assert "20228" not in message and "daemon" not in message


def test_validate_imports_no_plugin_without_the_flag(tmp_path, monkeypatch, capsys):
    marker = tmp_path / "PWNED"
    (tmp_path / "evilplug.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    write(tmp_path, "version: 1\nplugins: [evilplug]\nsubtrees: {s: {root: Success}}\n", "lib.yaml")
    path = write(tmp_path, "version: 1\ninclude: [lib.yaml]\nroot: Success\n")
    assert main(["validate", str(path)]) == 2
    assert not marker.exists()
    assert "plugin 'evilplug' not imported: plugins are Python code" in capsys.readouterr().err
    assert main(["validate", "--allow-plugins", str(path)]) == 0
    assert marker.exists()


@pytest.mark.parametrize("node", ["Timeout: {seconds: .nan, child: Running}", "Wait: {seconds: .inf}",
                                  "Wait: {seconds: -.inf}"])
def test_non_finite_parameters_are_refused(tmp_path, node):
    message = problems(write(tmp_path, f"version: 1\nroot: {{{node}}}\n"))
    assert "'seconds' must be a finite number" in message


def test_a_nan_pose_is_refused():
    assert type_problem(Param("pose", "pose"), [0.3, 0, 0.2, 0, 0, 0, 1]) is None
    assert "must be a pose" in type_problem(Param("pose", "pose"), [0.3, 0, float("nan"), 0, 0, 0, 1])


@pytest.mark.parametrize("option", ["--human-delay", "--human-jitter"])
@pytest.mark.parametrize("value", ["nan", "inf", "-1"])
def test_non_finite_cli_numbers_are_refused(tmp_path, capsys, option, value):
    path = write(tmp_path, "version: 1\nroot: Success\n")
    with pytest.raises(SystemExit) as info:
        main(["run", str(path), "--robot", "none", option, value])
    assert info.value.code == 2
    assert f"expected a number of at least 0, got '{value}'" in capsys.readouterr().err


def test_out_refuses_a_fifo_and_keeps_it(tmp_path, capsys):
    fifo = tmp_path / "schema.json"
    os.mkfifo(fifo)
    assert main(["schema", "--out", str(fifo)]) == 2
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert "not a regular file" in capsys.readouterr().err


def test_out_refuses_a_device(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("mknod of a character device needs root")
    device = tmp_path / "null"
    os.mknod(device, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    with pytest.raises(UserError, match="not a regular file"):
        write_atomic(device, "x")
    assert stat.S_ISCHR(device.stat().st_mode)


def test_written_files_follow_the_umask_and_keep_their_mode(tmp_path):
    old = os.umask(0o022)
    try:
        write_atomic(tmp_path / "new.json", "{}")
        assert stat.S_IMODE((tmp_path / "new.json").stat().st_mode) == 0o644
        (tmp_path / "kept.json").write_text("")
        os.chmod(tmp_path / "kept.json", 0o640)
        write_atomic(tmp_path / "kept.json", "{}")
        assert stat.S_IMODE((tmp_path / "kept.json").stat().st_mode) == 0o640
    finally:
        os.umask(old)


@pytest.mark.slow
def test_the_laughs_file_validates_in_bounded_time(tmp_path):
    path = write(tmp_path, LAUGHS)
    assert len(path.read_bytes()) == 545
    started = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "bt_runtime", "validate", str(path)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2 and time.perf_counter() - started < 30
    assert "YAML aliases expand" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("rate", ["1e-300", "1e9", "nan"])
def test_absurd_tick_rates_are_refused(tmp_path, capsys, rate):
    """F7: `--rate 1e-300` never returned (one endless wait), SIGTERM included."""
    path = write(tmp_path, "version: 1\nroot: Success\n")
    with pytest.raises(SystemExit) as info:
        main(["run", str(path), "--robot", "none", "--rate", rate])
    assert info.value.code == 2
    assert f"expected a rate from 0.1 to 10000 Hz, got '{rate}'" in capsys.readouterr().err
