"""Stages: frozen parameters, named inputs, a generator that yields progress.

A stage is a pure function of its inputs and parameters. Its ``run`` is a generator that
yields :class:`Progress` often and ``return``s the result; the pipeline turns a cancel
request into :class:`~hairstudio.core.errors.Cancelled` at the next yield.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
from dataclasses import dataclass
from typing import Any, ClassVar, Generator, Mapping

import numpy as np


@dataclass(frozen=True)
class Progress:
    """One progress report of a running stage.

    Parameters
    ----------
    fraction : float
        Share of the stage done, 0 to 1.
    message : str
        What it is doing, for a progress bar or a status line.
    preview : object, optional
        An intermediate result worth showing (e.g. the current texture, (H, W, 3) uint8).
    """

    fraction: float
    message: str = ""
    preview: Any = None


StageRun = Generator[Progress, None, Any]


class Stage:
    """Base class of the pipeline's nodes.

    Subclasses set :attr:`name`, :attr:`version`, :attr:`inputs` and :attr:`Params` (a frozen
    dataclass whose fields' docstrings describe each parameter) and implement :meth:`run`.
    """

    name: ClassVar[str]
    version: ClassVar[int]
    inputs: ClassVar[tuple[str, ...]] = ()
    Params: ClassVar[type]
    #: True: the pipeline may run it on a worker thread, beside the nodes after it in the
    #: order, until a node that needs its result (or the run's end) waits for it. For
    #: stages whose inputs are ready early (the photos, the masks) and that mostly run
    #: outside the GIL (OpenCV, numba): their work then fills the core that the serial
    #: parts of the other stages leave idle.
    background: ClassVar[bool] = False

    def run(self, inputs: Mapping[str, Any], params) -> StageRun:
        """Compute the result from ``inputs`` (by input name) and ``params``.

        Yields :class:`Progress`; returns the result.
        """
        raise NotImplementedError(f"stage {type(self).__name__} has no run()")

    def __repr__(self) -> str:
        return f"<stage {self.name} v{self.version}>"


def _canonical(value):
    """A JSON-able, order-stable form of a parameter value for hashing."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return _canonical(value.value)
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return {"ndarray": hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest(),
                "shape": list(value.shape), "dtype": str(value.dtype)}
    if isinstance(value, (np.floating, float)):
        return repr(float(value))
    if isinstance(value, (np.integer,)):
        return int(value)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    raise TypeError(f"cannot hash parameter value of type {type(value).__name__}")


def cache_key(stage_name: str, version: int, params, upstream_keys: Mapping[str, str]) -> str:
    """The key of a stage's result (Meshroom-style node UID).

    Parameters
    ----------
    stage_name : str
    version : int
        The stage's algorithm version; bumping it invalidates old results.
    params : frozen dataclass
    upstream_keys : mapping of str to str
        Input name to the key of the result (or source) bound to it.

    Returns
    -------
    str
        A 64-character hex digest.
    """
    payload = {"stage": stage_name, "version": int(version), "params": _canonical(params),
               "inputs": {k: upstream_keys[k] for k in sorted(upstream_keys)}}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def params_to_dict(params) -> dict:
    """A plain dict of a params dataclass (for reports and project files)."""
    return {f.name: _plain(getattr(params, f.name)) for f in dataclasses.fields(params)}


def _plain(value):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return params_to_dict(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value
