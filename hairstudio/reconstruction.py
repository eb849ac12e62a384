"""A whole reconstruction: load, run the pipeline with progress, write the outputs.

Used by the command line and (later) the GUI's "export"; it sits above the stages, io and
eval layers and below the front ends.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import tracemalloc
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from hairstudio import __version__
from hairstudio.core.errors import InputError, warn_input
from hairstudio.core.parallel import each_view_in_parallel
from hairstudio.core.pipeline import StageEvent
from hairstudio.core.precompile import start_background_compile
from hairstudio.eval.consistency import mask_consistency
from hairstudio.eval.masks import STRAND_WIDTH_PX, mask_iou, visible_hair_mask
from hairstudio.render import rasterize_mesh, render_mesh_mask
from hairstudio.render.compare import compare_sheet
from hairstudio.head import HeadModel
from hairstudio.io.cameras_file import read_cameras
from hairstudio.io.images import write_png
from hairstudio.io.mesh_files import write_mesh
from hairstudio.io.strand_formats import write_data, write_hair, write_obj, write_ply
from hairstudio.io.strokes_file import FILE_NAME as STROKES_NAME, Strokes, read_strokes
from hairstudio.render import rasterize_strands, render_strands_shaded, srgb_to_linear, strand_shading
from hairstudio.usd_export import write_hair_usd
from hairstudio.stages.graph import (COLOR_NODE, FINAL_NODE, STAGE_ORDER, build_pipeline, preset_params,
                                     strands_method_overrides)


@dataclass
class Reconstruction:
    """What a run produced, in memory.

    Attributes
    ----------
    results : dict of str to object
        Each node's result.
    seconds : dict of str to float
        Wall time per node (0 for cache hits).
    peak_bytes : dict of str to int
        Peak traced Python memory per node (when measured).
    """

    results: dict
    seconds: dict
    peak_bytes: dict = field(default_factory=dict)
    _frames: dict = field(default_factory=dict, repr=False)
    _visible_masks: dict = field(default_factory=dict, repr=False)
    _mesh_frames: dict = field(default_factory=dict, repr=False)
    _mesh_masks: dict = field(default_factory=dict, repr=False)
    _segments: np.ndarray | None = field(default=None, repr=False)

    @property
    def strands(self):
        """The final strands (after the mask constraint)."""
        return self.results[FINAL_NODE].strands

    def strand_frame(self, view: str):
        """The final strands rasterized in ``view`` at the masks' strand width (a StrandRaster).

        Drawn once and kept, so that the report's mask IoU, ``compare.png`` and the previews
        share it (at ``full`` each drawing of 2.7 million points costs about a quarter of a
        second); :meth:`forget_frames` frees them.
        """
        if view not in self._frames:
            camera = self.results["cameras"][view]
            if self._segments is None:
                self._segments = self.strands.segments()
            self._frames[view] = rasterize_strands(self.strands, camera, STRAND_WIDTH_PX,
                                                   segments=self._segments)
        return self._frames[view]

    def mesh_frame(self, name: str, mesh, view: str):
        """``mesh`` rasterized in ``view`` (a MeshRaster), drawn once and kept under ``name``.

        The head is drawn in every view by the report (its IoUs, the mask consistency), the
        visible hair masks and the previews: once per view with this (G_DEF and the
        smoothed shape, whose silhouettes only are needed: :meth:`mesh_mask`).
        """
        key = (name, view)
        if key not in self._mesh_frames:
            self._mesh_frames[key] = rasterize_mesh(mesh, self.results["cameras"][view])
        return self._mesh_frames[key]

    def mesh_mask(self, name: str, mesh, view: str) -> np.ndarray:
        """(H, W) bool pixels ``mesh`` covers in ``view``, drawn once and kept under ``name``
        (for the shapes the report only needs the silhouettes of: G_DEF and the smoothed
        shape; :func:`~hairstudio.render.render_mesh_mask` draws no depths)."""
        key = (name, view)
        if key not in self._mesh_masks:
            self._mesh_masks[key] = render_mesh_mask(mesh, self.results["cameras"][view])
        return self._mesh_masks[key]

    def draw_views(self, names, head, report: bool = True) -> None:
        """Draw what the report and the pictures need in the views ``names``, views in parallel.

        The strands, the head and the visible hair mask of each view and, with ``report``,
        the silhouettes of G_DEF and the smoothed shape (the report's IoUs and mask
        consistency), kept as :meth:`strand_frame`, :meth:`mesh_frame`,
        :meth:`visible_mask` and :meth:`mesh_mask` keep them.
        See :func:`each_view_in_parallel` for the threads.
        """
        if self._segments is None:
            self._segments = self.strands.segments()

        def draw(name):
            self.visible_mask(name, head)
            if report:
                self.mesh_mask("deform", self.results["deform"], name)
                self.mesh_mask("smooth", self.results["smooth"], name)

        each_view_in_parallel(draw, list(names))

    def forget_frames(self) -> None:
        """Free the rasterizations :meth:`strand_frame`, :meth:`mesh_frame` and
        :meth:`mesh_mask` keep."""
        self._frames.clear()
        self._mesh_frames.clear()
        self._mesh_masks.clear()
        self._segments = None

    def visible_mask(self, view: str, head) -> np.ndarray:
        """(H, W) bool: the hair mask a photo of the final strands would have in ``view``
        (computed once; the report's IoU and ``compare.png`` share it)."""
        if view not in self._visible_masks:
            camera = self.results["cameras"][view]
            head_depth = self.mesh_frame("head", head.occluder, view).depth.astype(np.float32)
            self._visible_masks[view] = visible_hair_mask(self.strands, camera, head.occluder,
                                                          frame=self.strand_frame(view),
                                                          head_depth=head_depth)
        return self._visible_masks[view]

    @property
    def colors(self):
        """(M, 3) uint8 sRGB colour of every final strand vertex, or None."""
        colored = self.results.get(COLOR_NODE)
        return None if colored is None else colored.colors


#: ``--body`` value for no body at all: the head alone.
NO_BODY = "none"


def load_inputs(cameras_json, head_path=None, scalp_path=None, body_path=None):
    """Read the capture and the head; raises InputError on bad input.

    The reference head comes with the reference bust; ``body_path`` replaces it (or gives
    ``head_path`` one: a user's head has no body unless one is given); ``"none"`` (the
    :data:`NO_BODY` word) takes the head alone, for photos that show no body.
    """
    from hairstudio.head.model import load_body

    no_body = body_path is not None and os.fspath(body_path) == NO_BODY
    body = load_body(body_path) if body_path and not no_body else None
    capture = read_cameras(cameras_json)
    if head_path:
        head = HeadModel.load(head_path, scalp_path).with_body(body)
    elif no_body:
        head = HeadModel.reference(body=False)
    else:
        head = HeadModel.reference() if body is None else HeadModel.reference().with_body(body)
    return capture, head


def load_strokes(cameras_json, capture, strokes_path=None) -> Strokes:
    """The user's strokes: ``strokes_path``, else a ``strokes.json`` beside ``cameras_json``.

    Returns empty strokes when neither is there; raises InputError for a bad file.
    """
    path = Path(strokes_path) if strokes_path else Path(cameras_json).parent / STROKES_NAME
    if strokes_path is None and not path.is_file():
        return Strokes()
    return read_strokes(path, [view.name for view in capture.views],
                        {view.name: (view.camera.width, view.camera.height) for view in capture.views})


def write_debug(out_dir, reconstruction: Reconstruction) -> list:
    """``OUTDIR/debug/directions_<view>.png``: the direction texture from five views.

    Returns the paths written.
    """
    from hairstudio.stages.orientation.orient import render_direction_views

    folder = Path(out_dir) / "debug"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    views = render_direction_views(reconstruction.results["remesh"],
                                   reconstruction.results["orient"])
    for name, image in views.items():
        write_png(folder / f"directions_{name}.png", image)
        written.append(folder / f"directions_{name}.png")
    return written


def load_database(shape: str):
    """The hairstyle database when the shape method needs it (built on first use), else None."""
    if shape != "database":
        return None
    from hairstudio.database import HairDatabase

    return HairDatabase.load()


def run_pipeline(pipeline, on_event: Callable[[StageEvent], None] | None = None,
                 measure_memory: bool = False) -> Reconstruction:
    """Run every node, reporting each event; returns the Reconstruction."""
    seconds, peaks = {}, {}
    events = pipeline.run()
    current = None
    if measure_memory:
        tracemalloc.start()
    try:
        while True:
            try:
                event = next(events)
            except StopIteration as finished:
                results = finished.value
                break
            if measure_memory and event.node != current:
                current = event.node
                tracemalloc.reset_peak()
            if event.seconds is not None:
                seconds[event.node] = event.seconds
                if measure_memory:
                    peaks[event.node] = tracemalloc.get_traced_memory()[1]
            if on_event is not None:
                on_event(event)
    finally:
        if measure_memory:
            tracemalloc.stop()
    return Reconstruction(results, seconds, peaks)


def write_outputs(out_dir, reconstruction: Reconstruction, capture, head,
                  report: dict | Callable[[], dict], obj: bool = False,
                  usd_ascii: bool = False) -> dict:
    """Write the contract's outputs into ``out_dir``; returns the report written.

    ``hair.usdc`` (``hair.usda`` with ``usd_ascii``), ``hair.data``, ``hair.hair``,
    ``hair.ply``, and ``hair.obj`` only with ``obj``; ``shape.ply``, ``texture.png``, the
    previews, ``compare.png`` and ``report.json``. Everything is written into a hidden
    staging folder first and moved into place at the end, ``report.json`` last, so a failed
    run never leaves output that looks complete.

    The files that do not need the strands drawn (the strand files, ``shape.ply``,
    ``texture.png``) are written by a second thread while this one draws the strands for
    the report and the pictures: the drawing kernels run without Python's lock, and the
    writers spend much of their time outside it too (array copies, PNG compression, the
    writes and ``fsync``). ``report`` may therefore be a function that makes the report
    (:func:`make_report`), so that its drawings overlap the writing too.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    staging = out_dir / ".hairstudio-partial"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="hairstudio-files") as pool:
            files = pool.submit(_write_files, staging, reconstruction, head, obj, usd_ascii)
            try:
                reconstruction.draw_views([view.name for view in capture.views], head,
                                          report=callable(report))
                if callable(report):
                    report = report()
                _write_pictures(staging, reconstruction, capture, head, report)
                (staging / "report.json").write_text(json.dumps(report, indent=2) + "\n",
                                                     encoding="utf-8")
            finally:
                reconstruction.forget_frames()
                done = files.exception()  # waits; the pictures' error, if any, goes first
        if done is not None:
            raise done
        names = sorted(p.name for p in staging.iterdir() if p.name != "report.json") + ["report.json"]
        for name in names:
            os.replace(staging / name, out_dir / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return report


def _write_files(staging: Path, reconstruction: Reconstruction, head, obj: bool,
                 usd_ascii: bool) -> None:
    """The strand files, ``shape.ply`` and ``texture.png`` into ``staging``."""
    results = reconstruction.results
    strands = reconstruction.strands
    colors = reconstruction.colors
    write_hair_usd(staging / ("hair.usda" if usd_ascii else "hair.usdc"), results, strands,
                   head, colors)
    write_data(staging / "hair.data", strands)
    write_hair(staging / "hair.hair", strands,
               colors=None if colors is None else srgb_to_linear(colors))
    write_ply(staging / "hair.ply", strands, colors)
    if obj:
        write_obj(staging / "hair.obj", strands)
    write_mesh(staging / "shape.ply", results["clip"])
    write_png(staging / "texture.png", results["synthesize"].color)


def _write_pictures(staging: Path, reconstruction: Reconstruction, capture, head,
                    report: dict) -> None:
    """``preview_<view>.png`` (every standard view) and ``compare.png`` into ``staging``."""
    results = reconstruction.results
    strands = reconstruction.strands
    cameras = results["cameras"]
    colors = reconstruction.colors
    shading = strand_shading(strands, vertex_colors=colors)  # the same in every view
    views = {view.name: view for view in capture.views}
    extra = {name: camera for name, camera in preview_cameras(cameras, head).items()
             if name not in cameras}  # the sides no photo shows, drawn all the same

    def draw(name):
        if name in views:
            preview = render_strands_shaded(strands, cameras[name], head_mesh=head.occluder,
                                            width_px=STRAND_WIDTH_PX, vertex_colors=colors,
                                            frame=reconstruction.strand_frame(name),
                                            head_frame=reconstruction.mesh_frame("head", head.occluder,
                                                                                 name),
                                            shading=shading)
        else:
            preview = render_strands_shaded(strands, extra[name], head_mesh=head.occluder,
                                            width_px=STRAND_WIDTH_PX, vertex_colors=colors,
                                            shading=shading)
        write_png(staging / f"preview_{name}.png", preview)
        return preview

    names = list(views) + list(extra)
    previews = dict(zip(names, each_view_in_parallel(draw, names)))
    rows = [(name, view.image, previews[name], results["segment"][name],
             reconstruction.visible_mask(name, head),
             report.get("views", {}).get(name, {}).get("iou"))
            for name, view in views.items()]
    write_png(staging / "compare.png", compare_sheet(rows))


def preview_cameras(cameras: dict, head) -> dict:
    """A camera for every input view and every standard view the input lacks.

    A missing standard view gets the first input camera's scale and image size, with the
    head's centre where that camera shows it (no roll), so a one- to three-view project
    still has ``preview_front/back/left/right.png``.

    Parameters
    ----------
    cameras : dict of str to Camera
    head : HeadModel

    Returns
    -------
    dict of str to Camera
        The input views first, then the missing standard views.
    """
    from hairstudio.core.camera import STANDARD_VIEWS, Camera

    result = dict(cameras)
    first = next(iter(cameras.values()))
    centre = head.centre
    principal = first.project(centre[None])[0]
    for name in STANDARD_VIEWS:
        if name not in result:
            result[name] = Camera.standard(name, first.pixels_per_metre, centre, first.width,
                                           first.height, principal=principal)
    return result


def make_report(reconstruction: Reconstruction, capture, head, preset: str, total_seconds: float,
                options: dict) -> dict:
    """The ``report.json`` document."""
    results = reconstruction.results
    strands = reconstruction.strands
    masks, cameras = results["segment"], results["cameras"]
    ious = {name: mask_iou(reconstruction.visible_mask(name, head), mask)
            for name, mask in masks.items()}
    model = results["retrieve"]
    views, head_masks, deformed_masks = {}, {}, {}
    for name, mask in masks.items():
        # G_MC and G_DEF wrap the head: their silhouettes with the head's (and body's) are
        # compared with the hair mask's with the head's (what the deformation fits).
        head_masks[name] = reconstruction.mesh_frame("head", head.occluder, name).covered
        deformed_masks[name] = reconstruction.mesh_mask("deform", results["deform"], name)
        smoothed = reconstruction.mesh_mask("smooth", results["smooth"], name)
        with_head = mask | head_masks[name]
        views[name] = {
            "iou": round(ious[name], 4),
            "iou_retrieved": round(model.silhouette_iou.get(name, float("nan")), 4),
            "iou_smoothed": round(mask_iou(smoothed | head_masks[name], with_head), 4),
            "iou_deformed": round(mask_iou(deformed_masks[name] | head_masks[name], with_head), 4),
        }
    return {
        "format": "hairstudio-report",
        "version": 1,
        "hairstudio": __version__,
        "preset": preset,
        "options": options,
        "total_seconds": round(total_seconds, 3),
        "stages": {name: round(reconstruction.seconds.get(name, 0.0), 3) for name in STAGE_ORDER},
        "strands": len(strands),
        "points": int(strands.n_points),
        "views": views,
        "retrieved_model": model.name,
        "mask_constraint": dict(results[FINAL_NODE].counts),
        "guides": len(results["guides"].strands) if results.get("guides") is not None else 0,
        "refine_detail": getattr(results.get("refine"), "detail", None),
        "hair_color": (None if reconstruction.colors is None or not len(reconstruction.colors)
                       else median_colour(reconstruction.colors)),
        "retrieval_top": [{"model": name, "distance": round(distance, 4)} for name, distance in model.ranking],
        "mask_consistency": mask_consistency(results["deform"], masks, cameras, head.occluder,
                                             head_masks, deformed_masks),
        "cameras_file": capture.path,
    }


def median_colour(colors) -> list:
    """Each channel's median of (M, 3) colours, truncated to an int (M > 0).

    ``[int(c) for c in np.median(colors, axis=0)]``; for 8-bit colours from a histogram of
    each channel instead of partitioning the 3.2 million rows at ``full`` (0.1-0.2 s).
    """
    colors = np.asarray(colors)
    if colors.dtype != np.uint8:
        return [int(c) for c in np.median(colors, axis=0)]
    n = len(colors)
    channels = []
    for channel in range(colors.shape[1]):
        below = np.cumsum(np.bincount(colors[:, channel], minlength=256))
        # The values of the two middle rows (the same row when n is odd), as np.median does.
        lower, upper = np.searchsorted(below, [(n - 1) // 2, n // 2], side="right")
        channels.append(int((int(lower) + int(upper)) / 2))
    return channels


def reconstruct(cameras_json, out_dir, preset: str = "full", strands: int | None = None,
                seed: int = 0, shape: str = "database", texture: str = "synthesis",
                refine: bool = True, head_path=None, scalp_path=None, body_path=None,
                on_event: Callable[[StageEvent], None] | None = None, strokes_path=None,
                debug: bool = False, strands_method: str = "paper", obj: bool = False,
                usd_ascii: bool = False, refine_cameras: bool = False) -> dict:
    """Reconstruct the hair of ``cameras_json`` into ``out_dir``; returns the report.

    Raises
    ------
    InputError
        For bad input; nothing is left in ``out_dir`` that looks complete.

    ``strokes_path`` (default: a ``strokes.json`` beside ``cameras_json``) holds the user's
    strokes; ``debug`` also writes ``OUTDIR/debug/`` (the direction texture in five views).
    ``strands_method`` is ``paper`` (field, guides, skinned fill, helix detail, mask
    constraint) or ``simple`` (the foundation's field and growth). ``obj`` also writes
    ``hair.obj``; ``usd_ascii`` writes ``hair.usda`` instead of ``hair.usdc``.
    ``refine_cameras`` turns each view until the bust fits the photo's outline (the
    ``cameras`` stage's ``refine``). ``head_path``,
    ``scalp_path`` and ``body_path`` are a user's own meshes (see :func:`load_inputs`).
    """
    started = time.perf_counter()
    # On a first run the kernels compile in a second process while this one works.
    start_background_compile()
    capture, head = load_inputs(cameras_json, head_path, scalp_path, body_path)
    strokes = load_strokes(cameras_json, capture, strokes_path)
    overrides = strands_method_overrides(strands_method)
    overrides["grow"]["seed"] = overrides["guides"]["seed"] = int(seed)
    overrides["refine"]["enabled"] = bool(refine)
    overrides.update({"retrieve": {"method": shape}, "synthesize": {"method": texture, "seed": int(seed)},
                      "cameras": {"refine": bool(refine_cameras)}})
    if strands is not None:
        if strands <= 0:
            raise InputError(None, f"--strands must be positive (got {strands})")
        overrides["grow"]["strand_count"] = int(strands)
        overrides["guides"]["count"] = min(int(strands), preset_params(preset)["guides"].count)
    if strokes.direction_strokes():
        overrides["orient"] = {"strokes": strokes.direction_strokes()}
    if strokes.segment_strokes():
        overrides["segment"] = {"strokes": strokes.segment_strokes()}
    pipeline = build_pipeline(capture, head, preset, overrides, database=load_database(shape))
    reconstruction = run_pipeline(pipeline, on_event)
    options = {"strands": strands, "seed": seed, "shape": shape, "texture": texture, "refine": refine,
               "strands_method": strands_method, "refine_cameras": bool(refine_cameras),
               "direction_strokes": len(strokes.direction_strokes()),
               "segment_strokes": len(strokes.segment_strokes())}
    if debug:
        write_debug(out_dir, reconstruction)

    def full_report() -> dict:
        report = make_report(reconstruction, capture, head, preset, time.perf_counter() - started,
                             options)
        report["orient"] = reconstruction.results["orient"].stats
        if not report["mask_consistency"]["consistent"]:
            warn_input(capture.path, report["mask_consistency"]["message"])
        return report

    return write_outputs(out_dir, reconstruction, capture, head, full_report, obj=obj,
                         usd_ascii=usd_ascii)
