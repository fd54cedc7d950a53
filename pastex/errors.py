"""Error hierarchy of pastex.

The CLI maps :class:`InputError` to exit code 2 and :class:`RunFailed` to
exit code 3; library users can catch either (or :class:`PastexError`).
"""


class PastexError(Exception):
    """Base class of every error pastex raises on purpose."""

    exit_code = 1


class InputError(PastexError, ValueError):
    """Bad input: a case key, a data column, a mesh or an argument.

    The message names the offending key (or column) and what would fix it.
    """

    exit_code = 2


class RunFailed(PastexError, RuntimeError):
    """A run that started could not finish (solver failure, instability...).

    The message says why and what to try.
    """

    exit_code = 3
