"""The command line's words (CONTRIBUTING.md): a robot is chosen by `--robot NAME` in every command that
drives one, each of those takes the limits a user needs on first contact, and the old spellings still work
without being shown."""

from __future__ import annotations

import argparse

import pytest

from bt_runtime.cli.main import build_parser

LIMITS = ("--max-tcp-speed", "--max-tcp-acc")


def commands() -> dict[str, argparse.ArgumentParser]:
    """Every (sub-)command's parser by its name ("serve driver" for nested ones)."""
    found = {}

    def walk(parser: argparse.ArgumentParser, prefix: str) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    found[f"{prefix}{name}"] = sub
                    walk(sub, f"{prefix}{name} ")
    walk(build_parser(), "")
    return found


def options(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {o: a for a in parser._actions for o in a.option_strings}


def test_every_command_that_drives_a_robot_takes_it_as_robot_with_the_first_contact_limits():
    driving = {name: p for name, p in commands().items() if "--ip" in options(p)}
    assert {"run", "record", "serve driver"} <= set(driving)
    for name, parser in driving.items():
        have = options(parser)
        assert "--robot" in have, name
        assert all(limit in have for limit in LIMITS), f"{name} lacks {[x for x in LIMITS if x not in have]}"


@pytest.mark.parametrize("argv, old, robot", [
    (["run", "t.yaml"], "--remote", "remote"),
    (["record", "pick", "--out", "d"], "--sim", "sim"),
    (["serve", "driver"], "--sim", "sim"),
])
def test_the_old_robot_flags_are_hidden_aliases(argv, old, robot, capsys):
    parser = build_parser()
    assert parser.parse_args([*argv, old]).robot == robot == parser.parse_args([*argv, "--robot", robot]).robot
    with pytest.raises(SystemExit):
        parser.parse_args([*argv, "--help"])
    assert old not in capsys.readouterr().out
