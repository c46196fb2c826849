"""The one exception tree of spinup.

    SpinupError                 everything spinup raises on purpose (CLI: "error: ...", exit 1)
    ├── UsageError              bad command line: unknown target, bad flag value (exit 2)
    ├── JobError                a job file that does not parse or validate (names file and key)
    ├── WorkflowError           a workflow builds a graph its tasks do not fit (unknown task, input name)
    ├── InputError              bad user data: unreadable image, wrong mask size, bad joints, bad BVH
    │   ├── StaleInputError     a source file's bytes differ from the digest its key was made with
    │   └── UploadError         a file or request `spinup serve` refuses (carries its HTTP status)
    ├── StoreError              the artifact store cannot be used as asked
    │   └── CorruptObjectError  an object whose bytes no longer match its digest
    └── TaskError               a task failed while running (names its log file)

Library code raises these; only the CLI prints and exits. Every message that echoes user data (a
value, a path, a token) passes it through `shown`, which bounds it and escapes control characters. The root and the store's two live in
`store.errors` (the bottom layer) and are re-exported here.
"""

from __future__ import annotations

from store.errors import CorruptObjectError, SpinupError, StoreError, shown

__all__ = ["shown", "SpinupError", "UsageError", "JobError", "WorkflowError", "InputError", "StaleInputError", "UploadError", "StoreError", "CorruptObjectError", "TaskError"]


class UsageError(SpinupError):
    """The command line asks for something that does not exist."""

    exit_code = 2


class JobError(SpinupError):
    """A job file is malformed or names an unknown key or a wrong value."""


class WorkflowError(SpinupError):
    """A workflow's graph names a task that does not exist, or inputs the task does not declare."""


class InputError(SpinupError):
    """User-supplied data (image, mask, joints, motion) is unreadable or inconsistent."""


class StaleInputError(InputError):
    """A source file no longer hashes to the digest its task key was computed from (a stale stat-cache
    row, or an edit during the build): the scheduler re-hashes it and plans the task again."""


class UploadError(InputError):
    """A file or request the web app refuses; `status` is the HTTP status that says why (413, 415, 404, ...)."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


class TaskError(SpinupError):
    """A task raised while running; the message names its log file."""

    def __init__(self, message: str, log_path: str | None = None, cause: str | None = None):
        super().__init__(message)
        self.log_path = log_path
        self.cause = cause
