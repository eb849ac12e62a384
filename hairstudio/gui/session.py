"""The window's model: one reconstruction being edited. Qt-free and observable.

A :class:`Session` holds the capture, the head, the pipeline (every node's params, and the
results by cache key) and what is running. Widgets read it and connect to its
:class:`~hairstudio.gui.signals.Signal` attributes; they change it only through its
commands (:meth:`Session.set_params`, :meth:`Session.run`, :meth:`Session.cancel`, ...),
which the undo commands of :mod:`hairstudio.gui.commands` call. The stages themselves run
behind a runner (a worker process in the window, :mod:`hairstudio.gui.engine`), which
answers with messages that :meth:`Session.on_message` turns into state and signals.

An edit changes params only; the cache keys then say which results are still valid, so an
undo finds its earlier results at once without recomputing.

This module holds the session's state, queries and edit commands; its runs are
:mod:`hairstudio.gui.scheduler`'s, its files :mod:`hairstudio.gui.project`'s, and how a node
is shown :mod:`hairstudio.gui.node_state`'s.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hairstudio.core.pipeline import Pipeline, ResultCache
from hairstudio.gui.engine import CACHE_CAPACITY, InlineRunner, RunRequest
from hairstudio.gui.node_state import NodeState
from hairstudio.gui.project import ProjectFiles
from hairstudio.gui.scheduler import STARTUP_TARGETS, RunScheduling
from hairstudio.gui.signals import Signal
from hairstudio.stages.inputs.cameras import CameraAdjustment, adjusted_camera
from hairstudio.stages.graph import STAGE_ORDER, build_pipeline, capture_params


class Session(RunScheduling, ProjectFiles):
    """One reconstruction being edited.

    Parameters
    ----------
    capture : Capture
    head : HeadModel
    preset : str, default: "preview"
    params : dict of str to dataclass, optional
        Params that replace the preset's, per node.
    runner : object, optional
        Runs requests (``set_sources``, ``submit``, ``cancel``); default an
        :class:`~hairstudio.gui.engine.InlineRunner` (in this thread).
    cache : ResultCache, optional
        Shared with other sessions of the same capture, results survive reopening.
    project_path : str, optional
    auto_start : bool, default: True
        Run :data:`STARTUP_TARGETS` once the engine is ready.

    Signals
    -------
    params_changed(node), states_changed(), result_ready(node), preview(node, image),
    log(text, level), selection_changed(node), picked(point), cameras_changed(),
    run_started(), run_finished(status, seconds), ready()
    """

    def __init__(self, capture, head, preset: str = "preview", params: dict | None = None,
                 runner=None, cache: ResultCache | None = None, project_path: str | None = None,
                 auto_start: bool = True):
        self.capture, self.head, self.preset = capture, head, preset
        self.project_path = project_path
        self.runner = runner if runner is not None else InlineRunner()
        self.pipeline = build_pipeline(capture, head, preset, pipeline=Pipeline(
            cache if cache is not None else ResultCache(CACHE_CAPACITY)))
        # The engine loads the database and says its key; until then nothing is known.
        self.pipeline.set_source("database", None, "pending")
        for name, value in (params or {}).items():
            self.pipeline.set_params(name, value)
        for name in ("params_changed", "states_changed", "result_ready", "preview", "log",
                     "selection_changed", "picked", "cameras_changed", "run_started",
                     "run_finished", "ready"):
            setattr(self, name, Signal())
        self.is_ready = False
        self.extras: dict = {}
        self.selected = "segment"
        self.picked_point = None
        self.auto_run = True
        self.follow_run = True
        self.goal: tuple | None = STARTUP_TARGETS  # None: every node
        self.edits = 0  # counts edits, for autosave
        self.seconds: dict[str, float] = {}
        self.camera_preview: dict[str, CameraAdjustment] = {}
        self.hair_colour = _hair_colour(capture)
        self._keys: dict | None = None
        self._failures: dict[str, str] = {}
        self._consistency: tuple = (None, None)  # (deform key, mask_consistency of it)
        self._active: RunRequest | None = None
        self._active_keys: dict = {}
        self._plan: list[str] = []
        self._running: str | None = None
        self._progress: tuple[float, str] = (0.0, "")
        self._pending: tuple | None = None
        self._run_started_at = 0.0
        self._auto_start = auto_start
        self.cancel_requested_at = self.stopped_at = 0.0  # time.monotonic(), for measuring
        self.runner.set_sources(self, capture, head)

    # --- queries ---------------------------------------------------------------------
    @property
    def nodes(self) -> tuple:
        return STAGE_ORDER

    @property
    def view_names(self) -> list[str]:
        return self.capture.names

    @property
    def busy(self) -> bool:
        return self._active is not None

    @property
    def running_node(self) -> str | None:
        return self._running

    def params(self, node: str):
        return self.pipeline.nodes[node].params

    def all_params(self) -> dict:
        return {name: node.params for name, node in self.pipeline.nodes.items()}

    def keys(self) -> dict:
        if self._keys is None:
            self._keys = self.pipeline.keys()
        return self._keys

    def result(self, node: str):
        """The node's result under the current params, or None when not computed."""
        key = self.keys()[node]
        return self.pipeline.cache.get(key) if key in self.pipeline.cache else None

    def state(self, node: str) -> NodeState:
        if not self.is_ready:
            return NodeState("starting", message="starting the engine")
        key = self.keys()[node]
        if self._active is not None and node == self._running:
            return NodeState("running", *self._progress)
        if key in self.pipeline.cache:
            return NodeState("done", 1.0, seconds=self.seconds.get(node))
        if key in self._failures:
            return NodeState("failed", message=self._failures[key])
        if self._active is not None and node in self._plan:
            return NodeState("queued")
        return NodeState("stale")

    def run_fraction(self) -> float:
        """Share of the current run done, 0 to 1 (1 when idle)."""
        if self._active is None or not self._plan:
            return 1.0
        done = sum(self._active_keys[n] in self.pipeline.cache for n in self._plan)
        running = self._progress[0] if self._running and self._running in self._plan else 0.0
        return min(1.0, (done + running) / len(self._plan))

    def cameras(self) -> dict:
        """The current cameras by view: the loaded ones with the adjustments (and a drag's)."""
        adjustments = [a for a in self.params("cameras").adjustments
                       if a.view not in self.camera_preview]
        adjustments += list(self.camera_preview.values())
        cameras = dict(self.capture.cameras)
        for adjustment in adjustments:
            if adjustment.view in cameras:
                cameras[adjustment.view] = adjusted_camera(cameras[adjustment.view], adjustment)
        return cameras

    def adjustment(self, view: str) -> CameraAdjustment:
        """The current adjustment of one view (identity when there is none)."""
        if view in self.camera_preview:
            return self.camera_preview[view]
        found = [a for a in self.params("cameras").adjustments if a.view == view]
        return found[-1] if found else CameraAdjustment(view)

    def masks(self) -> dict:
        """The hair masks by view: the segment result, else the masks that came with the photos."""
        result = self.result("segment")
        if result is not None:
            return result
        return {v.name: v.hair_mask for v in self.capture.views if v.hair_mask is not None}

    def mask_consistency(self) -> dict | None:
        """Whether one shape explains every mask (paper Fig. 9): see
        :func:`~hairstudio.eval.consistency.mask_consistency`; None until ``deform`` is done."""
        from hairstudio.eval.consistency import mask_consistency

        deformed, masks, cameras = self.result("deform"), self.result("segment"), self.result("cameras")
        if deformed is None or masks is None or cameras is None:
            return None
        key = self.keys()["deform"]
        if self._consistency[0] != key:
            self._consistency = (key, mask_consistency(deformed, masks, cameras, self.head.occluder))
        return self._consistency[1]

    @property
    def supports_direction_strokes(self) -> bool:
        return "strokes" in {f.name for f in dataclasses.fields(self.params("orient"))}

    def direction_strokes(self) -> tuple:
        return tuple(getattr(self.params("orient"), "strokes", ()))

    # --- pure helpers for edits (the undo commands apply what they return) -------------
    def with_segment_stroke(self, view: str, kind: str, points) -> object:
        stroke = (view, kind, tuple((float(u), float(v)) for u, v in points))
        params = self.params("segment")
        return dataclasses.replace(params, strokes=tuple(params.strokes) + (stroke,))

    def with_direction_stroke(self, view: str, points) -> object:
        stroke = (view, tuple((float(u), float(v)) for u, v in points))
        params = self.params("orient")
        return dataclasses.replace(params, strokes=tuple(params.strokes) + (stroke,))

    def with_adjustment(self, adjustment: CameraAdjustment) -> object:
        kept = tuple(a for a in self.params("cameras").adjustments if a.view != adjustment.view)
        identity = CameraAdjustment(adjustment.view)
        changed = () if adjustment == identity else (adjustment,)
        return dataclasses.replace(self.params("cameras"), adjustments=kept + changed)

    def preset_change(self, preset: str) -> dict:
        """Every node's params at ``preset``, keeping the user's strokes and adjustments."""
        chosen = capture_params(preset, self.capture)
        for node, params in chosen.items():
            current = self.params(node)
            kept = {f.name: getattr(current, f.name) for f in dataclasses.fields(current)
                    if isinstance(getattr(current, f.name), tuple)
                    and hasattr(params, f.name)}
            chosen[node] = dataclasses.replace(params, **kept)
        return chosen

    # --- commands --------------------------------------------------------------------
    def set_params(self, node: str, params) -> None:
        """Replace one node's params (an edit); re-runs what depends on it when auto-run is on."""
        self.set_many_params({node: params})

    def set_many_params(self, changes: dict, preset: str | None = None) -> None:
        """Replace several nodes' params as one edit."""
        changed = [node for node, params in changes.items() if params != self.params(node)]
        if preset is not None:
            self.preset = preset
        if not changed:
            return
        for node in changed:
            self.pipeline.set_params(node, changes[node])
        self._keys = None
        self.edits += 1
        for node in changed:
            self.params_changed.emit(node)
        if "cameras" in changed:
            self.cameras_changed.emit()
        self.states_changed.emit()
        self.result_ready.emit(self.selected)  # what is shown may now be cached or gone
        if self.auto_run:
            self._rerun_after_edit(changed)

    def preview_adjustment(self, adjustment: CameraAdjustment | None, view: str | None = None) -> None:
        """Show a camera adjustment live (during a drag) without editing; None ends it."""
        if adjustment is None:
            self.camera_preview.pop(view, None)
        else:
            self.camera_preview[adjustment.view] = adjustment
        self.cameras_changed.emit()

    def select(self, node: str) -> None:
        if node != self.selected:
            self.selected = node
            self.selection_changed.emit(node)

    def pick(self, point) -> None:
        """Mark a world point (or None): the photos show where it projects."""
        self.picked_point = None if point is None else np.asarray(point, dtype=np.float64)
        self.picked.emit(self.picked_point)


def _hair_colour(capture) -> tuple:
    """The photos' median colour under the given hair masks (sRGB 0-255), for drawing strands."""
    samples = [v.image[v.hair_mask] for v in capture.views if v.hair_mask is not None]
    samples = [s for s in samples if len(s)]
    if not samples:
        return (92, 58, 36)
    return tuple(int(c) for c in np.median(np.concatenate(samples), axis=0))
