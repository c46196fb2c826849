"""The one exception tree of spinup.

    SpinupError                 everything spinup raises on purpose (CLI: "error: ...", exit 1)
    ├── UsageError              bad command line: unknown target, bad flag value (exit 2)
    ├── JobError                a job file that does not parse or validate (names file and key)
    ├── InputError              bad user data: unreadable image, wrong mask size, bad joints, bad BVH
    ├── StoreError              the artifact store cannot be used as asked
    │   └── CorruptObjectError  an object whose bytes no longer match its digest
    └── TaskError               a task failed while running (names its log file)

Library code raises these; only the CLI prints and exits.
"""

from __future__ import annotations


class SpinupError(Exception):
    """Base of every error spinup raises on purpose."""

    exit_code = 1


class UsageError(SpinupError):
    """The command line asks for something that does not exist."""

    exit_code = 2


class JobError(SpinupError):
    """A job file is malformed or names an unknown key or a wrong value."""


class InputError(SpinupError):
    """User-supplied data (image, mask, joints, motion) is unreadable or inconsistent."""


class StoreError(SpinupError):
    """The artifact store is unusable for the requested operation."""


class CorruptObjectError(StoreError):
    """A stored object's bytes no longer hash to its name."""


class TaskError(SpinupError):
    """A task raised while running; the message names its log file."""

    def __init__(self, message: str, log_path: str | None = None, cause: str | None = None):
        super().__init__(message)
        self.log_path = log_path
        self.cause = cause
