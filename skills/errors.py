"""Errors a person can cause in the skills package; all are `UserError`s (one message, no traceback)."""

from __future__ import annotations

from bt_runtime.util.errors import UserError


class SkillError(UserError):
    """Bad input to a learner: unusable demos, a malformed start or goal, bad hyperparameters."""


def check(method: str, name: str, value, ok: bool, rule: str) -> None:
    """A hyperparameter's range check: SkillError "method: name must be rule, got value" unless `ok`."""
    if not ok:
        raise SkillError(f"{method}: {name} must be {rule}, got {value!r}")


class DemoError(SkillError):
    """A demonstration file or array that cannot be used; the message names the file and line."""


class ModelError(SkillError):
    """A model file that cannot be read: missing, corrupt, another format version or another method."""
