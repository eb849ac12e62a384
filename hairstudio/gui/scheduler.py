"""Run scheduling of a :class:`~hairstudio.gui.session.Session`: runs, cancels, restarts.

The session asks for targets; this part plans which nodes to compute, sends the request to
the runner (a worker process in the window), stops a run that an edit made stale and
restarts it with the edit, and turns the runner's messages into cached results, state and
signals. Qt-free.
"""

from __future__ import annotations

import time

from hairstudio.gui.engine import RunRequest, next_run_id, plan_of

#: What the window runs on its own when it opens (quick, and shows the masks and cameras).
STARTUP_TARGETS = ("segment", "cameras")
#: Times in a row a run is resumed after its worker process died.
RESUMES_AFTER_LOSS = 2


class RunScheduling:
    """The session's runs (a mixin of :class:`~hairstudio.gui.session.Session`).

    Uses the session's ``pipeline``, ``runner``, ``keys()``, ``goal`` and signals; owns
    ``_active`` (the running request), ``_active_keys``, ``_plan``, ``_running``,
    ``_progress``, ``_pending``, ``_failures`` and ``_lost_runs``.
    """

    _lost_runs = 0  # runs in a row whose worker died

    def run(self, targets=None) -> None:
        """Bring ``targets`` (a node, nodes, or None for all) up to date, in the background."""
        if isinstance(targets, str):
            targets = (targets,)
        targets = tuple(targets or ())
        self.goal = targets or None
        self._request(targets)

    def cancel(self) -> None:
        """Stop the running work; later edits re-run only the quick first stages."""
        self._pending = None
        self.goal = STARTUP_TARGETS
        if self._active is not None:
            self.cancel_requested_at = time.monotonic()
            self.runner.cancel(self._active.run_id)

    # --- runs ------------------------------------------------------------------------
    def _rerun_after_edit(self, changed: list) -> None:
        if self.goal is None:
            targets = ()
        else:
            targets = tuple(dict.fromkeys(self.goal + tuple(changed)))
            self.goal = targets
        self._request(targets)

    def _request(self, targets: tuple) -> None:
        if self._active is None:
            self._start(targets)
            return
        self._pending = _merge_targets(self._pending, targets)
        keys = self.keys()
        if any(self._active_keys[n] != keys[n] for n in self._plan):
            # The running work is out of date: stop it; the restart recomputes from the edit.
            self.runner.cancel(self._active.run_id)

    def _start(self, targets: tuple) -> None:
        keys = self.keys()
        plan = plan_of(self.pipeline, targets)
        if self.is_ready and all(keys[n] in self.pipeline.cache for n in plan):
            self.states_changed.emit()
            return  # nothing to compute: an undo lands here
        request = RunRequest(next_run_id(), targets, self.all_params(),
                             frozenset(self.pipeline.cache.keys()), self._preload(plan, keys))
        self._active, self._active_keys, self._plan = request, keys, plan
        self._running, self._progress = None, (0.0, "")
        self._run_started_at = time.monotonic()
        self.run_started.emit()
        self.states_changed.emit()
        self.runner.submit(self, request)

    def _preload(self, plan: list, keys: dict) -> dict:
        """Cached results the worker lost (a restart) and the plan still needs."""
        worker_keys = getattr(self.runner, "worker_keys", None)
        if worker_keys is None:
            return {}
        missing = [n for n in plan if keys[n] not in self.pipeline.cache]
        needed = {dep for n in missing for dep in self.pipeline.nodes[n].bindings.values()
                  if dep in self.pipeline.nodes}
        return {keys[n]: self.pipeline.cache.get(keys[n]) for n in needed
                if keys[n] in self.pipeline.cache and keys[n] not in worker_keys}

    # --- messages from the runner ----------------------------------------------------
    def on_message(self, message) -> None:
        handler = getattr(self, f"_on_{message[0]}", None)
        if handler is not None:
            handler(*message[1:])

    def _on_sources(self, keys: dict) -> None:
        for name in ("capture", "head"):
            if keys.get(name) != self.pipeline.sources[name].key:
                self.log.emit(f"the engine's {name} differs from the window's", "warning")
        self.pipeline.set_source("database", None, keys["database"])
        self._keys = None
        self.is_ready = True
        self.ready.emit()
        self.states_changed.emit()
        self.result_ready.emit(self.selected)
        if self._auto_start:
            self._auto_start = False
            self._request(STARTUP_TARGETS)

    def _on_event(self, run_id: int, event) -> None:
        if self._active is None or run_id != self._active.run_id:
            return  # a cancelled run's last words
        if event.seconds is not None:
            if not event.cached:
                self.seconds[event.node] = event.seconds
                self.log.emit(f"{event.node}: done in {event.seconds:.2f} s", "info")
            self._running = None
        else:
            if event.node != self._running:
                self._running = event.node
                if self.follow_run:
                    self.select(event.node)
            self._progress = (float(event.progress.fraction), event.progress.message)
            if event.progress.preview is not None:
                self.preview.emit(event.node, event.progress.preview)
        self.states_changed.emit()

    def _on_result(self, run_id: int, node: str, key: str, value) -> None:
        self.pipeline.cache.put(key, value)
        if key == self.keys()[node]:
            self.result_ready.emit(node)
        self.states_changed.emit()

    def _on_failed(self, run_id: int, node, message: str, details: str) -> None:
        if node is not None:
            key = (self._active_keys if self._active and run_id == self._active.run_id
                   else self.keys()).get(node)
            self._failures[key] = message
        self.log.emit(f"{node or 'run'} failed: {message}", "error")
        if details:
            self.log.emit(details.rstrip(), "detail")

    def _on_done(self, run_id: int, status: str, worker_keys, stopped_at: float = 0.0) -> None:
        if self._active is None or run_id != self._active.run_id:
            return
        self.stopped_at = stopped_at
        seconds = time.monotonic() - self._run_started_at
        request, running = self._active, self._running
        self._active, self._running, self._plan = None, None, []
        pending, self._pending = self._pending, None
        self.states_changed.emit()
        self._lost_runs = self._lost_runs + 1 if status == "lost" else 0
        cancelled = self.cancel_requested_at >= self._run_started_at
        if status == "lost" and self._lost_runs <= RESUMES_AFTER_LOSS and not cancelled:
            # The worker died (killed, or a crash in a C extension); the results finished
            # so far are here, a fresh worker goes on from them.
            self.log.emit(f"the engine stopped during {running or 'the run'}; going on with a "
                          "new one", "warning")
            self._start(_merge_targets(pending, request.targets))
            return
        if status == "lost":
            self.log.emit(f"the engine stopped {self._lost_runs} times in a row during "
                          f"{running or 'the run'}; stopped trying (Run to try again)", "error")
        self.log.emit(f"run {status} after {seconds:.1f} s", "info")
        self.run_finished.emit(status, seconds)
        if pending is not None and status not in ("failed", "lost"):
            self._start(pending)

    def _on_log(self, text: str) -> None:
        self.log.emit(text, "info")

    def _on_error(self, text: str) -> None:
        self.log.emit(text, "error")


def _merge_targets(first: tuple | None, second: tuple) -> tuple:
    """Targets of both (an empty tuple means every node)."""
    if first is None:
        return second
    if not first or not second:
        return ()
    return tuple(dict.fromkeys(first + second))

