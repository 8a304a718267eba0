"""The library's error for bad input: the command line reports it in one line, exit status 2.

Raise :class:`BipedError` (or a subclass) for a value a user chose that the library cannot use:
a parameter out of its physical range, a file that is not what it claims to be, a grid name
that does not exist. Everything else (a bug, a numpy or torch failure deep inside) is left as
it is, so that it keeps its traceback.
"""

from __future__ import annotations


class BipedError(ValueError):
    """Bad input to biped-mj: a message that names the bad value, for one line of output."""


class UsageError(BipedError):
    """A bad command-line value (argument combination, file name ending, ...)."""
