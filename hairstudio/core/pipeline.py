"""The pipeline: a graph of stages, its cache, and runs that can be cancelled.

Each node binds a stage's named inputs to sources (raw inputs, hashed once at load) or to
other nodes. A node's key hashes its stage, version, params and its inputs' keys, so an edit
changes the key of that node and of everything downstream, and nothing upstream; going back
to an old value finds the old result in the cache.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FuturesTimeout
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Mapping

from hairstudio.core.errors import Cancelled
from hairstudio.core.stage import Progress, Stage, cache_key


@dataclass(frozen=True)
class Source:
    """A raw input of the pipeline with its key computed once (e.g. a hash of image bytes).

    Parameters
    ----------
    key : str
        Content key of ``value``.
    value : object
    """

    key: str
    value: Any


@dataclass
class Node:
    """A stage placed in the graph.

    Parameters
    ----------
    stage : Stage
    params : frozen dataclass
        An instance of ``stage.Params``.
    bindings : dict of str to str
        Stage input name to the name of a source or of another node.
    """

    stage: Stage
    params: Any
    bindings: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class StageEvent:
    """What a run reports: a node's progress, or its completion.

    Parameters
    ----------
    node : str
        Node name.
    progress : Progress
    cached : bool
        True when the result came from the cache without running.
    seconds : float or None
        Wall time of the node once done (None while running).
    """

    node: str
    progress: Progress
    cached: bool = False
    seconds: float | None = None


class ResultCache:
    """Results by key, least recently used dropped first beyond ``capacity`` entries."""

    def __init__(self, capacity: int = 64):
        self.capacity = capacity
        self._items: OrderedDict[str, Any] = OrderedDict()

    def __contains__(self, key: str) -> bool:
        return key in self._items

    def __len__(self) -> int:
        return len(self._items)

    def get(self, key: str):
        value = self._items[key]
        self._items.move_to_end(key)
        return value

    def put(self, key: str, value) -> None:
        self._items[key] = value
        self._items.move_to_end(key)
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)

    def keys(self):
        return list(self._items)


class Pipeline:
    """A directed acyclic graph of stage nodes over named sources.

    Parameters
    ----------
    cache : ResultCache, optional
    """

    def __init__(self, cache: ResultCache | None = None):
        self.sources: dict[str, Source] = {}
        self.nodes: dict[str, Node] = {}
        self.cache = cache if cache is not None else ResultCache()

    # --- building --------------------------------------------------------------------
    def set_source(self, name: str, value, key: str) -> None:
        """Set a raw input and its content key."""
        self.sources[name] = Source(key, value)

    def add(self, name: str, stage: Stage, params=None, **bindings: str) -> None:
        """Add a node; every stage input must be bound (default: a source or node of that name)."""
        if name in self.nodes or name in self.sources:
            raise ValueError(f"node name {name!r} is taken")
        params = stage.Params() if params is None else params
        full = {inp: bindings.get(inp, inp) for inp in stage.inputs}
        unknown = set(bindings) - set(stage.inputs)
        if unknown:
            raise ValueError(f"stage {stage.name} has no inputs {sorted(unknown)}")
        self.nodes[name] = Node(stage, params, full)

    def set_params(self, name: str, params) -> None:
        """Replace a node's parameters (an edit; the cache keeps the old results)."""
        node = self.nodes[name]
        if not isinstance(params, node.stage.Params):
            raise TypeError(f"{name}: expected {node.stage.Params.__name__}")
        node.params = params

    def update_params(self, name: str, **changes) -> None:
        """Change some fields of a node's parameters."""
        self.set_params(name, dataclasses.replace(self.nodes[name].params, **changes))

    # --- keys and order --------------------------------------------------------------
    def upstream(self, name: str) -> list[str]:
        """Nodes ``name`` depends on, and ``name`` itself, in an order that runs them."""
        order: list[str] = []
        visiting: set[str] = set()

        def visit(n: str):
            if n in order or n in self.sources:
                return
            if n not in self.nodes:
                raise KeyError(f"nothing named {n!r} in the pipeline")
            if n in visiting:
                raise ValueError(f"cycle through {n!r}")
            visiting.add(n)
            for dep in self.nodes[n].bindings.values():
                visit(dep)
            visiting.discard(n)
            order.append(n)

        visit(name)
        return order

    def order(self) -> list[str]:
        """All nodes in an order that runs them."""
        seen: list[str] = []
        for name in self.nodes:
            for n in self.upstream(name):
                if n not in seen:
                    seen.append(n)
        return seen

    def downstream(self, name: str) -> list[str]:
        """Nodes whose result depends on ``name`` (a node or a source), not ``name`` itself."""
        return [n for n in self.order() if n != name and name in self._ancestors(n)]

    def _ancestors(self, name: str) -> set[str]:
        found: set[str] = set()
        stack = list(self.nodes[name].bindings.values())
        while stack:
            dep = stack.pop()
            if dep not in found:
                found.add(dep)
                if dep in self.nodes:
                    stack.extend(self.nodes[dep].bindings.values())
        return found

    def keys(self) -> dict[str, str]:
        """The cache key of every node under the current params and sources."""
        keys = {n: s.key for n, s in self.sources.items()}
        for name in self.order():
            node = self.nodes[name]
            upstream = {inp: keys[dep] for inp, dep in node.bindings.items()}
            keys[name] = cache_key(node.stage.name, node.stage.version, node.params, upstream)
        return {n: keys[n] for n in self.nodes}

    def is_cached(self, name: str) -> bool:
        return self.keys()[name] in self.cache

    def result(self, name: str):
        """The cached result of a node under the current params (KeyError when not computed)."""
        return self.cache.get(self.keys()[name])

    # --- running ---------------------------------------------------------------------
    def run(self, target: str | None = None,
            should_stop: Callable[[], bool] | None = None) -> Iterator[StageEvent]:
        """Compute ``target`` (default: every node), reusing cached results.

        A generator of :class:`StageEvent`; it returns the dict of results by node name.
        ``should_stop`` is polled at every yield of every stage; when it returns true the run
        raises :class:`Cancelled` there, and the cache holds only finished results.

        A node whose stage is :attr:`~hairstudio.core.stage.Stage.background` starts on a
        worker thread when the run reaches it and goes on there while the next nodes run;
        its events come when a node that needs it, or the end of the run, waits for it (its
        ``seconds`` are its own work's). A cancel or an error stops the worker at its next
        yield before the run ends.
        """
        # The graph's order, also for a target: a background node then starts where the
        # graph places it, not just before the node that needs it.
        names = self.order()
        if target:
            needed = set(self.upstream(target))
            names = [name for name in names if name in needed]
        keys = self.keys()
        results: dict[str, Any] = {}
        background = _BackgroundNodes(should_stop)
        try:
            for name in names:
                node = self.nodes[name]
                key = keys[name]
                if key in self.cache:
                    results[name] = self.cache.get(key)
                    yield StageEvent(name, Progress(1.0, "cached"), cached=True, seconds=0.0)
                    continue
                for dep in node.bindings.values():
                    if dep in background:
                        yield from self._finish_background(background, dep, keys, results)
                inputs = {inp: (self.sources[dep].value if dep in self.sources else results[dep])
                          for inp, dep in node.bindings.items()}
                if node.stage.background:
                    background.start(name, node.stage.run(inputs, node.params))
                    continue
                started = time.perf_counter()
                generator = node.stage.run(inputs, node.params)
                try:
                    while True:
                        progress = next(generator)
                        if should_stop is not None and should_stop():
                            generator.close()
                            raise Cancelled(f"{name} cancelled")
                        yield StageEvent(name, progress)
                except StopIteration as finished:
                    result = finished.value
                self.cache.put(key, result)
                results[name] = result
                yield StageEvent(name, Progress(1.0, "done"), seconds=time.perf_counter() - started)
            for name in background.pending():
                yield from self._finish_background(background, name, keys, results)
        finally:
            background.stop()
        return results

    def _finish_background(self, background: "_BackgroundNodes", name: str, keys: dict,
                           results: dict) -> Iterator[StageEvent]:
        """Wait for a background node (its events), then cache and keep its result."""
        result, seconds = yield from background.wait(name)
        self.cache.put(keys[name], result)
        results[name] = result
        yield StageEvent(name, Progress(1.0, "done"), seconds=seconds)

    def compute(self, target: str | None = None) -> dict[str, Any]:
        """Run to completion without reporting; returns the results by node name."""
        return drain(self.run(target))


class _BackgroundNodes:
    """The background nodes of one run, each on its own worker thread.

    A worker runs its stage's generator to the end, keeping only the last progress; it
    stops at the next yield once the run is cancelled (``should_stop``) or has ended
    (:meth:`stop`). It runs its numba kernels on one thread: the run's other nodes keep
    theirs.
    """

    POLL_SECONDS = 0.05

    def __init__(self, should_stop: Callable[[], bool] | None):
        self.should_stop = should_stop
        self.stopping = threading.Event()
        self.futures: dict[str, Future] = {}
        self.executor: ThreadPoolExecutor | None = None

    def __contains__(self, name: str) -> bool:
        return name in self.futures

    def pending(self) -> list[str]:
        return list(self.futures)

    def start(self, name: str, generator) -> None:
        if self.executor is None:
            self.executor = ThreadPoolExecutor(max_workers=4, thread_name_prefix="hairstudio-node")
        self.futures[name] = self.executor.submit(self._work, name, generator)

    def _work(self, name: str, generator):
        import numba

        numba.set_num_threads(1)  # this thread's own setting
        started = time.perf_counter()
        try:
            while True:
                next(generator)
                if self.stopping.is_set() or (self.should_stop is not None and self.should_stop()):
                    generator.close()
                    raise Cancelled(f"{name} cancelled")
        except StopIteration as finished:
            return finished.value, time.perf_counter() - started

    def wait(self, name: str):
        """A generator of progress events while ``name`` runs on; returns its result and
        seconds (the worker's error is raised here)."""
        future = self.futures[name]
        while True:
            try:
                result = future.result(timeout=self.POLL_SECONDS)
                break
            except FuturesTimeout:
                if self.should_stop is not None and self.should_stop():
                    self.stopping.set()
                    raise Cancelled(f"{name} cancelled") from None
                yield StageEvent(name, Progress(0.5, "running beside the other stages"))
        del self.futures[name]
        return result

    def stop(self) -> None:
        """Stop the workers at their next yield and wait for them."""
        self.stopping.set()
        if self.executor is not None:
            self.executor.shutdown(wait=True)


def drain(events: Iterator[StageEvent]) -> Mapping[str, Any]:
    """Exhaust a run generator and return its results."""
    while True:
        try:
            next(events)
        except StopIteration as finished:
            return finished.value
