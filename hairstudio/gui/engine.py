"""The engine: where the stages run, away from the window.

The window's session never runs a stage itself: it sends a :class:`RunRequest` (every node's
params and the targets) and receives messages back — the StageEvents of
:meth:`Pipeline.run <hairstudio.core.pipeline.Pipeline.run>` and each finished result with its
cache key. :class:`Worker` does the work; it runs in a separate process behind
:class:`EngineClient` (the window), or inline behind :class:`InlineRunner` (headless tests).

Why a process and not only a thread: some stages spend long stretches inside C extensions
that keep Python's GIL (measured on the small sample at ``preview``: pymeshlab's remeshing
0.30 s, the deformation's factorisation 0.18 s), and a GUI thread that waits for the GIL
cannot answer the user. In its own process no stage can freeze the window, and a stage that
does not yield soon enough can still be stopped: the client kills the process when a cancel
is not honoured within its grace time, and restarts it.

Messages from the worker are tuples: ``("sources", keys)``, ``("started", run_id)``,
``("event", run_id, StageEvent)``, ``("result", run_id, node, key, value)``,
``("failed", run_id, node, message, details)``, ``("done", run_id, status, worker_keys,
stopped_at)`` with status ``finished``, ``cancelled``, ``failed`` or ``lost`` (the worker process
died, killed or crashed in a C extension; the client starts a new one) and the ``time.monotonic()``
at which the work stopped (one clock for all processes), ``("log", text)`` and
``("error", text)``. Qt-free.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import queue
import threading
import time
import traceback
from dataclasses import dataclass, field
from typing import Any, Callable

from hairstudio.core.errors import Cancelled, InputError
from hairstudio.core.pipeline import Pipeline, ResultCache
from hairstudio.core.precompile import start_background_compile

#: Run ids are unique in the process, so several sessions may share one engine.
_RUN_IDS = itertools.count(1)
#: Results kept by the worker (and by default by a session), least recently used dropped.
CACHE_CAPACITY = 40
#: How much lower the worker process's priority is than the window's (POSIX nice), unless
#: ``$HAIRSTUDIO_WORKER_NICENESS`` says. 5, not 10: the window still comes first (its one
#: thread weighs three times a worker thread), but beside other busy programs a worker at 10
#: got a tenth of a core and took minutes to start (two busy loops on two cores).
WORKER_NICENESS = 5
#: Share of the machine's memory the worker process may address (see worker_memory_limit).
WORKER_MEMORY_SHARE = 0.6
#: Least seconds between two plain progress messages of one node (previews always go).
PROGRESS_INTERVAL = 0.05


def next_run_id() -> int:
    return next(_RUN_IDS)


@dataclass(frozen=True)
class RunRequest:
    """One run of the pipeline.

    Attributes
    ----------
    run_id : int
    targets : tuple of str
        Nodes to bring up to date (with what they need); empty: every node.
    params : dict of str to dataclass
        Every node's parameters.
    known : frozenset of str
        Keys of results the requester holds; the worker does not send those back.
    preload : dict of str to object
        Results (by key) the worker may lack, e.g. after a restart.
    """

    run_id: int
    targets: tuple
    params: dict
    known: frozenset = frozenset()
    preload: dict = field(default_factory=dict)


def build_worker_pipeline(cache: ResultCache, sources: dict, params: dict) -> Pipeline:
    """The reconstruction graph over ``sources`` (name -> (value, key)) with ``params``."""
    from hairstudio.stages.graph import GRAPH

    pipeline = Pipeline(cache=cache)
    for name, (value, key) in sources.items():
        pipeline.set_source(name, value, key)
    for name, (stage, bindings) in GRAPH.items():
        pipeline.add(name, stage, params[name], **bindings)
    return pipeline


def plan_of(pipeline: Pipeline, targets) -> list[str]:
    """The nodes a run of ``targets`` visits, in order."""
    if not targets:
        return pipeline.order()
    plan: list[str] = []
    for target in targets:
        plan.extend(n for n in pipeline.upstream(target) if n not in plan)
    return [n for n in pipeline.order() if n in plan]


class Worker:
    """Runs requests against its own result cache; reports through ``send``.

    Parameters
    ----------
    send : callable
        Takes one message tuple.
    cancelled : callable
        ``cancelled(run_id)`` is true once that run should stop.
    """

    def __init__(self, send: Callable, cancelled: Callable[[int], bool]):
        self.send = send
        self.cancelled = cancelled
        self.cache = ResultCache(CACHE_CAPACITY)
        self.sources: dict[str, tuple[Any, str]] = {}
        self._database = None

    def handle(self, message) -> None:
        kind = message[0]
        if kind == "sources":
            self.set_sources(*message[1:])
        elif kind == "run":
            self.run(message[1])

    def set_sources(self, capture, head, use_database: bool = True) -> None:
        from hairstudio.stages.graph import capture_key, database_key, head_key

        try:
            if use_database and self._database is None:
                from hairstudio.database.store import HairDatabase

                self.send(("log", "loading the hair database (it is built on first use)"))
                self._database = HairDatabase.load(progress=False)
            database = self._database if use_database else None
            self.sources = {"capture": (capture, capture_key(capture)),
                            "head": (head, head_key(head)),
                            "database": (database, database_key(database))}
        except InputError as error:
            self.send(("error", str(error)))
            return
        self.send(("sources", {name: key for name, (_, key) in self.sources.items()}))

    def run(self, request: RunRequest) -> None:
        run_id = request.run_id
        self.send(("started", run_id))
        if not self.sources:
            self.send(("failed", run_id, None, "the engine has no photos yet", ""))
            self.send(("done", run_id, "failed", self.cache.keys(), time.monotonic()))
            return
        for key, value in request.preload.items():
            self.cache.put(key, value)
        pipeline = build_worker_pipeline(self.cache, self.sources, request.params)
        keys = pipeline.keys()
        plan = plan_of(pipeline, request.targets)
        finished: set[str] = set()
        last_sent: dict[str, float] = {}
        status = "finished"
        try:
            for target in request.targets or (None,):
                events = pipeline.run(target, should_stop=lambda: self.cancelled(run_id))
                for event in events:
                    node = event.node
                    if node in finished:
                        continue  # an upstream node already reported for an earlier target
                    now = time.monotonic()
                    done = event.seconds is not None
                    if done or event.progress.preview is not None or node not in last_sent \
                            or now - last_sent[node] >= PROGRESS_INTERVAL:
                        last_sent[node] = now
                        self.send(("event", run_id, event))
                    if done:
                        finished.add(node)
                        if keys[node] not in request.known:
                            self.send(("result", run_id, node, keys[node],
                                       self.cache.get(keys[node])))
        except Cancelled:
            status = "cancelled"
        except Exception as error:  # a stage failed: report it, keep the engine alive
            # A background node still running beside the others is not the one that failed.
            failed = next((n for n in plan if n not in finished
                           and not pipeline.nodes[n].stage.background), None)
            message = str(error) if isinstance(error, InputError) else \
                f"{type(error).__name__}: {error}"
            self.send(("failed", run_id, failed, message, traceback.format_exc()))
            status = "failed"
        self.send(("done", run_id, status, self.cache.keys(), time.monotonic()))


def worker_niceness() -> int:
    """``$HAIRSTUDIO_WORKER_NICENESS`` (0 to 19), else :data:`WORKER_NICENESS`."""
    try:
        return min(max(int(os.environ["HAIRSTUDIO_WORKER_NICENESS"]), 0), 19)
    except (KeyError, ValueError):
        return WORKER_NICENESS


def worker_memory_limit() -> int | None:
    """Bytes of address space the worker may use: ``$HAIRSTUDIO_WORKER_MEMORY_GB``, else
    :data:`WORKER_MEMORY_SHARE` of the machine's memory (None when unknown).

    A parameter far out of range (a 10^9-strand count, a 50,000-texel texture) then ends
    its stage with a MemoryError, shown as a failed stage, instead of taking the machine's
    memory from the window and everything else.
    """
    text = os.environ.get("HAIRSTUDIO_WORKER_MEMORY_GB")
    if text:
        try:
            return int(float(text) * 2**30)
        except ValueError:
            return None
    try:
        return int(WORKER_MEMORY_SHARE * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def limit_memory(limit: int | None) -> None:
    """Cap this process's address space at ``limit`` bytes (POSIX; nothing elsewhere)."""
    if not limit:
        return
    try:
        import resource

        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    except (ImportError, ValueError, OSError):
        pass


def _process_main(connection, cancel_upto) -> None:
    """The worker process: handle messages until ``quit`` or the window goes away."""
    try:
        # Background work: on a busy machine the window's process comes first.
        os.nice(worker_niceness())
    except (AttributeError, OSError):
        pass
    limit_memory(worker_memory_limit())
    # A first run's kernels compile beside the worker (at most one such process per cache).
    start_background_compile()
    worker = Worker(connection.send, lambda run_id: cancel_upto.value >= run_id)
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message[0] == "quit":
            return
        try:
            worker.handle(message)
        except (BrokenPipeError, EOFError, OSError):
            return


class EngineClient:
    """The window's end of the worker process.

    :meth:`post` and :meth:`cancel` may be called from any thread; :meth:`pump` (all pipe
    I/O) from one thread only, the bridge thread of :mod:`hairstudio.gui.runner`.

    Parameters
    ----------
    grace : float, default: 0.25
        Seconds a running stage gets to honour a cancel before the process is killed.
    """

    def __init__(self, grace: float = 0.25):
        self.grace = grace
        self.worker_keys: set[str] = set()
        self.restarts = 0
        self._context = multiprocessing.get_context("spawn")
        self._outbox: queue.Queue = queue.Queue()
        self._lock = threading.Lock()
        self._process = None
        self._dead: list = []
        self._connection = None
        self._cancel_upto = None
        self._cancelled_upto = 0
        self._cancel_deadline: tuple[int, float] | None = None
        self._running: int | None = None
        self._sent_runs: set[int] = set()
        self._sources = None

    # --- any thread ----------------------------------------------------------------------
    def post(self, message) -> None:
        """Queue a message for the worker (``sources`` or ``run``)."""
        self._outbox.put(message)

    def cancel(self, run_id: int) -> None:
        """Ask run ``run_id`` (and every earlier one) to stop."""
        with self._lock:
            self._cancelled_upto = max(self._cancelled_upto, run_id)
            if self._cancel_upto is not None:
                self._cancel_upto.value = self._cancelled_upto
            self._cancel_deadline = (run_id, time.monotonic() + self.grace)

    # --- the bridge thread -------------------------------------------------------------
    def start(self) -> None:
        parent, child = self._context.Pipe()
        with self._lock:
            self._cancel_upto = self._context.RawValue("q", self._cancelled_upto)
        self._process = self._context.Process(target=_process_main, args=(child, self._cancel_upto),
                                              name="hairstudio-engine", daemon=True)
        self._process.start()
        child.close()
        self._connection = parent
        self.worker_keys = set()
        if self._sources is not None:
            self._connection.send(self._sources)

    def pump(self, timeout: float = 0.02) -> list:
        """Send what is queued, return what arrived within ``timeout`` seconds."""
        if self._process is None:
            self.start()
        messages = []
        while True:
            try:
                message = self._outbox.get_nowait()
            except queue.Empty:
                break
            messages.extend(self._send(message))
        try:
            if self._connection.poll(timeout):
                while True:
                    messages.append(self._received(self._connection.recv()))
                    if not self._connection.poll(0):
                        break
        except (EOFError, OSError):
            messages.extend(self._restart("the engine stopped unexpectedly; restarted it", "lost"))
        messages.extend(self._check_cancel())
        return messages

    def _send(self, message) -> list:
        if message[0] == "sources":
            self._sources = message
        if message[0] == "run":
            run_id = message[1].run_id
            if run_id <= self._cancelled_upto:
                return [("done", run_id, "cancelled", sorted(self.worker_keys), time.monotonic())]
        try:
            if self._process is None:
                self.start()  # (which sends the sources)
                if message[0] == "sources":
                    return []
            self._connection.send(message)
        except (BrokenPipeError, EOFError, OSError):
            # The worker died (killed, or a crash in a C extension): a fresh one gets it.
            reported = self._restart("the engine stopped unexpectedly; restarted it", "lost")
            self.start()
            if message[0] != "sources":
                self._connection.send(message)
            if message[0] == "run":
                self._sent_runs.add(message[1].run_id)
            return reported
        if message[0] == "run":
            self._sent_runs.add(message[1].run_id)
        return []

    def _received(self, message):
        kind = message[0]
        if kind == "started":
            self._running = message[1]
        elif kind == "done":
            self._running = None
            self._sent_runs.discard(message[1])
            self.worker_keys = set(message[3])
        return message

    def _check_cancel(self) -> list:
        with self._lock:
            deadline = self._cancel_deadline
        if deadline is None or time.monotonic() < deadline[1]:
            return []
        with self._lock:
            self._cancel_deadline = None
        if self._running is not None and self._running <= deadline[0]:
            return self._restart(f"a stage did not stop within {self.grace:.1f} s; "
                                 "restarted the engine")
        return []

    def recover(self, why: str) -> list:
        """After an unexpected error in :meth:`pump`: kill the worker (the next pump starts a
        fresh one) and end its runs as ``lost`` (the sessions run them again)."""
        try:
            return self._restart(why, "lost")
        except Exception:  # noqa: BLE001 - the process or pipe may be half gone
            self._process = self._connection = None
            return [("log", why)]

    def _restart(self, why: str, status: str = "cancelled") -> list:
        """Kill the worker (the next :meth:`pump` starts a fresh one); its runs end with
        ``status``: ``cancelled`` (a stage did not honour a cancel), ``lost`` (the worker
        died: the session runs them again)."""
        ended = sorted(self._sent_runs)
        self._kill()
        self.restarts += 1
        self._running = None
        self._sent_runs.clear()
        self.worker_keys = set()
        # Report at once: starting the new process takes a second, the user should not wait.
        stopped = time.monotonic()
        return [("log", why)] + [("done", run_id, status, [], stopped) for run_id in ended]

    def _kill(self, wait: bool = False) -> None:
        if self._process is not None:
            self._process.kill()
            if wait:
                self._process.join(2.0)
            else:  # reaped later: waiting for a big process to die delays the cancel
                self._dead.append(self._process)
        if self._connection is not None:
            self._connection.close()
        self._process = self._connection = None
        self._dead = [p for p in self._dead if p.is_alive()]

    def close(self) -> None:
        """Stop the worker (politely first)."""
        if self._process is None:
            return
        try:
            self._connection.send(("quit",))
            self._process.join(1.0)
        except (OSError, BrokenPipeError):
            pass
        self._kill(wait=True)


class InlineRunner:
    """Runs the requests of sessions in the calling thread (headless use and tests).

    The same interface as the window's :class:`~hairstudio.gui.runner.Runner`:
    :meth:`set_sources`, :meth:`submit`, :meth:`cancel`; messages go to
    ``session.on_message``.
    """

    def __init__(self):
        self._owner = None
        self._cancelled_upto = 0
        self.worker = Worker(self._deliver, lambda run_id: run_id <= self._cancelled_upto)

    def _deliver(self, message) -> None:
        if self._owner is not None:
            self._owner.on_message(message)

    def set_sources(self, session, capture, head, use_database: bool = True) -> None:
        self._owner = session
        self.worker.set_sources(capture, head, use_database)

    def submit(self, session, request: RunRequest) -> None:
        self._owner = session
        self.worker.run(request)

    def cancel(self, run_id: int) -> None:
        self._cancelled_upto = max(self._cancelled_upto, run_id)

    def close(self) -> None:
        self._owner = None
