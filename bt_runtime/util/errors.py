"""Errors a person can cause; the CLI turns them into one message and an exit status."""

from __future__ import annotations

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_INVALID = 2
EXIT_CRASHED = 3  # a node raised an exception: a bug in it, not a failure of the task
EXIT_INTERRUPTED = 130


class UserError(Exception):
    """Bad input or an unreachable resource: printed without a traceback, exit status `exit_code`."""

    exit_code = EXIT_INVALID


class TreeError(UserError):
    """One or more problems in tree files, each already formatted as `FILE:LINE:COLUMN: message`."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class NodeCrashed(UserError):
    """A node raised an exception while the tree ran (the runner halted the tree first)."""

    exit_code = EXIT_CRASHED
