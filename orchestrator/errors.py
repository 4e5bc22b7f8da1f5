"""The one exception type for user errors: the CLI prints its message as one line, exit 2.

Also the one wording of an operating-system error (a read-only or full output folder) in such
a line: ``describe_os_error``.
"""

from __future__ import annotations

import errno


class VbiError(Exception):
    """A user error (bad file, bad value, failing FMU). The message names what and where."""


def describe_os_error(exc: OSError) -> str:
    """``<file>: cannot write: <reason>`` (or read, for a missing file), on one line; the reason
    alone for an error that names no file."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
        reason += " (the disk or the file size limit is full)"
    if exc.filename is None:  # not a file's (a connection, or a library that did not say)
        return " ".join(reason.split())
    verb = "cannot read" if exc.errno == errno.ENOENT else "cannot write"
    name = str(exc.filename)
    if exc.filename2 is not None:
        name = f"{name} -> {exc.filename2}"
    return " ".join(f"{name}: {verb}: {reason}".split())
