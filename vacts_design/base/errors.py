"""Exception hierarchy of vacts_design: every error the package raises derives from VactsError."""

from __future__ import annotations

__all__ = [
    "ComputationError",
    "ConfigError",
    "InfeasibleError",
    "Prose",
    "RunError",
    "StudyError",
    "UsageError",
    "VactsError",
    "one_line",
]


class VactsError(Exception):
    """Root of every error raised by vacts_design."""


class ConfigError(VactsError, ValueError):
    """A system config, study file or ``--set`` value is invalid.

    The message is one line: ``FILE: KEY.PATH: expected WHAT, got VALUE``.

    Parameters
    ----------
    source : str
        File name (or ``<--set>``, ``<dict>``, or the function whose argument is wrong:
        ``evaluate_batch()``) the bad input came from.
    path : str
        Key path inside the document, e.g. ``quadrotors[1].winches[0].drum_radius``;
        empty for the document root.
    expected : str
        What was expected there, in words.
    got : object, optional
        The offending value (shown abbreviated).
    """

    def __init__(self, source: str, path: str, expected: str, got: object = None, *, show_got=True):
        self.source = source
        self.path = path
        self.expected = expected
        self.got = got
        # a command-line option (``--jobs``) has no key path: no ``<root>`` after it
        where = source if not path and source.startswith("--") else f"{source}: {path or '<root>'}"
        msg = f"{where}: expected {expected}"
        if show_got:
            msg += f", got {_short(got)}"
        self.show_got = show_got
        super().__init__(msg)

    def __reduce__(self):
        # keep the structured fields across processes (joblib/dask workers)
        return (_rebuild, (type(self), self.source, self.path, self.expected, self.got,
                           self.show_got))  # fmt: skip


def _rebuild(cls, source, path, expected, got, show_got):
    return cls(source, path, expected, got, show_got=show_got)


class StudyError(ConfigError):
    """A study file is invalid (same one-line format as :class:`ConfigError`)."""


class InfeasibleError(VactsError):
    """A design is infeasible and the caller asked for an exception rather than a status."""


class ComputationError(VactsError, ArithmeticError):
    """A number could not be computed (as opposed to a design that is infeasible)."""


class RunError(VactsError, RuntimeError):
    """A study run cannot proceed (locked run directory, corrupt results, unsafe output path)."""


class UsageError(VactsError):
    """A command-line argument names nothing the command can work on (a missing path, a
    directory that is no run directory): like a bad input file, exit code 2."""


#: Longest ``got`` part: a value is abbreviated to 60 characters, prose (a sentence the
#: package wrote, which may name a file) to 240.
_GOT_LIMIT, _PROSE_LIMIT = 60, 240


def _short(value: object, limit: int | None = None) -> str:
    if limit is None:
        limit = _PROSE_LIMIT if isinstance(value, Prose) else _GOT_LIMIT
    text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class Prose(str):
    """A string shown without quotes in a ConfigError's ``got`` part (it is prose, not a value)."""

    __slots__ = ()

    def __repr__(self) -> str:
        return str(self)


def one_line(text: object) -> str:
    """``text`` as one printable line: control characters are escaped."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in s)
