"""Exceptions raised for bad *input*.

Hard instances never raise: an infeasible grasp or a solver failure is a result with a status
(see :mod:`rexfs.search.result`). Bad input -- a malformed config, a missing file, NaN in the data -- raises
:class:`InputError`, whose message names the file and the field so that the CLI can print one line
and exit with status 2.
"""

from __future__ import annotations


class InputError(ValueError):
    """Invalid user input. ``source`` is the file (or object) and ``field`` the offending field."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.source = source
        self.field = field
        self.detail = message
        where = ": ".join(_printable(x) for x in (source, field) if x)
        message = _printable(message)  # quoted user data (a CSV header, a key) may hold line breaks too
        super().__init__(f"{where}: {message}" if where else message)


def _printable(text) -> str:
    """``text`` with its unprintable characters escaped (``\\x1e``): a file or field name never breaks
    the one-line error (``str.splitlines`` also splits at ``\\x1c``-``\\x1e``, ``\\x85``, ``\\u2028``)."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)
