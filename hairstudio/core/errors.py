"""Errors shared by every layer."""


class InputError(Exception):
    """A user's input is wrong: a missing or unreadable file, a bad value.

    The command line prints ``str(error)`` as one line and exits with status 2.

    Parameters
    ----------
    path : str or os.PathLike or None
        The file the problem is in, named first in the message.
    problem : str
        What is wrong, in words a user understands.
    """

    def __init__(self, path, problem: str):
        self.path = None if path is None else str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)


class Cancelled(Exception):
    """A long computation was stopped at a yield on the user's request."""


class InputWarning(UserWarning):
    """A user's input loads but looks wrong (a mask touching every border, strokes outside
    the image). Issued with :func:`warnings.warn`; the command line prints it as one line,
    the window puts it in its log.

    Parameters
    ----------
    path : str or os.PathLike or None
        The file, named first in the message.
    problem : str
    """

    def __init__(self, path, problem: str):
        self.path = None if path is None else str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)


def warn_input(path, problem: str) -> None:
    """Issue an :class:`InputWarning` about ``path``."""
    import warnings

    warnings.warn(InputWarning(path, problem), stacklevel=2)


def check_keys(document: dict, allowed, path, where: str = "") -> None:
    """Raise InputError naming ``path`` and the key when ``document`` has a key not in ``allowed``.

    Parameters
    ----------
    document : dict
        A parsed JSON object.
    allowed : iterable of str
    path : str or os.PathLike or None
    where : str
        The object's place in the file (``views[0]``), empty for the top level.
    """
    allowed = tuple(allowed)
    for key in document:
        if key not in allowed:
            place = f"{where}.{key}" if where else str(key)
            raise InputError(path, f"{place}: unknown key (expected {', '.join(allowed)})")
