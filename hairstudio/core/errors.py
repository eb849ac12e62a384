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
