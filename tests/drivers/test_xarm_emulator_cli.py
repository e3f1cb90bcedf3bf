"""`bt-runtime xarm-emulator`'s start-up hint, through the command's own parser."""

from __future__ import annotations

import argparse

from drivers.xarm.emulator.cli import register, run_hint


def hint(*options: str) -> str:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    return run_hint(parser.parse_args(["xarm-emulator", "--host", "127.0.0.2", *options]))


def test_the_start_up_hint_is_the_run_command_that_works_with_the_emulators_options():
    assert "`bt-runtime run FILE --robot xarm --ip 127.0.0.2 --connect tcp/127.0.0.1:7447 --no-multicast`" in \
        hint("--vision", "--listen", "tcp/127.0.0.1:7447", "--no-multicast")
    assert "`bt-runtime run FILE --robot xarm --ip 127.0.0.2 --connect tcp/127.0.0.1:7448 " \
           "--connect tcp/10.0.0.5:7447 --robot-name cell2`" in \
        hint("--vision", "--listen", "tcp/0.0.0.0:7448", "--connect", "tcp/10.0.0.5:7447", "--robot-name", "cell2")
    assert "`bt-runtime run FILE --robot xarm --ip 127.0.0.2`" in hint("--vision")   # both on this machine's hub
    plain = hint("--listen", "tcp/127.0.0.1:7447")
    assert "`bt-runtime run FILE --robot xarm --ip 127.0.0.2`" in plain and "--vision" in plain and \
        "serve vision" in plain
