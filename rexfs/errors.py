"""Exceptions raised for bad *input*.

Hard instances never raise: an infeasible grasp or a solver failure is a result with a status
(see :mod:`rexfs.search.result`). Bad input -- a malformed config, a missing file, NaN in the data -- raises
:class:`InputError`, whose message names the file and the field, one line per problem (a config's
problems are all reported at once, :mod:`rexfs.config.common`), so that the CLI can print them and
exit with status 2.
"""

from __future__ import annotations

from typing import Iterable


class InputError(ValueError):
    """Invalid user input. ``source`` is the file (or object) and ``field`` the offending field;
    ``more``: further problems of the same input (InputErrors of one problem each), one line each
    after this one's."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None,
                 more: Iterable[InputError] = ()):
        self.source = source
        self.field = field
        self.detail = message
        self.more = tuple(more)
        where = ": ".join(_printable(x) for x in (source, field) if x)
        message = _printable(message)  # quoted user data (a CSV header, a key) may hold line breaks too
        first = f"{where}: {message}" if where else message
        super().__init__("\n".join([first, *(str(e) for e in self.more)]))

    @property
    def problems(self) -> tuple[InputError, ...]:
        """Every problem reported, each as an InputError of its own (this error's first)."""
        return (InputError(self.detail, source=self.source, field=self.field), *self.more)

    @classmethod
    def every(cls, errors: Iterable[InputError]) -> InputError:
        """One error reporting every problem of ``errors`` (at least one), in order."""
        first, *rest = [p for e in errors for p in e.problems]
        return cls(first.detail, source=first.source, field=first.field, more=rest)

    def located(self, source: str | None = None, note: str = "") -> InputError:
        """This error with ``source`` for the problems that name no file and ``note`` after each message."""
        return InputError.every(InputError(p.detail + note, source=p.source or source, field=p.field)
                                for p in self.problems)


def _printable(text) -> str:
    """``text`` with its unprintable characters escaped (``\\x1e``): a file or field name never breaks
    a line of the error (``str.splitlines`` also splits at ``\\x1c``-``\\x1e``, ``\\x85``, ``\\u2028``)."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)
