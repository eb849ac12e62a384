"""Algorithm 1: multi-source hair texture synthesis, coarse to fine (Sec. 4.2.2).

Before the scales, the patches' tangent frames are turned to follow the hair flow the photos
show (:mod:`.flow`; off with ``flow_frames=False``, the paper's ``n x y`` frames). Per scale
and iteration: the single-source synthesis for every photo (patch search and
colour voting, Sec. 4.3), the colours blended by the view weights alpha_i (normal . inverse
view direction, normalised), the gradients taken per texel from the photo with the largest
alpha_i |grad I_i|, and the screened Poisson solve for the new texture. The whole run is a
generator: it yields :class:`~hairstudio.core.stage.Progress` between bounded pieces of
work (so a cancel lands quickly) and the current texture at least once per iteration.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import cv2
import numba
import numpy as np
from scipy.spatial import cKDTree

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.parallel import each_view_in_parallel
from hairstudio.core.stage import Progress
from hairstudio.render import dilate_texture
from hairstudio.stages.surface.synthesis import patchmatch, voting
from hairstudio.stages.surface.synthesis.flow import flow_tensor_steps, turned_frames
from hairstudio.stages.surface.synthesis.patches import patch_layout_steps
from hairstudio.stages.surface.synthesis.poisson import ScreenedPoisson, texel_neighbours
from hairstudio.stages.surface.synthesis.sources import (source_stack_steps, turn_frames,
                                                         view_geometry, view_stack)

#: Longest stretch of numba work between two yields, seconds (a cancel lands within it).
WORK_SLICE_SECONDS = 0.15
#: Texels voted between two yields.
VOTE_CHUNK = 200_000
#: Least vertex spacing of the scale the hair flow is solved on, metres.
FLOW_SPACING = 0.003


@dataclass(frozen=True)
class SynthesisSettings:
    """The knobs of Algorithm 1, angles in radians (the stage's
    :class:`~hairstudio.stages.surface.synthesize.SynthesizeParams` documents each and makes these
    with its ``settings()``; the defaults here are the same)."""

    patch_size: int = 7
    iterations: tuple = (20, 10, 5, 2)
    max_angle: float = np.pi / 15
    min_scale: float = 0.9
    max_scale: float = 1.1
    source_angle: float = np.pi / 3
    screening: float = 0.05
    poisson_iterations: int = 20
    alpha_power: float = 4.0
    prefer_source_gradients: bool = True
    seed: int = 0
    flow_frames: bool = True
    flow_smoothness: float = 4.0
    flow_prior: float = 0.05


@dataclass(eq=False)
class ScaleState:
    """What a scale hands to the next: its texture and nearest-neighbour field."""

    colour: np.ndarray        # (T, 3) float32 over the scale's valid texels
    valid: np.ndarray         # (S, S) bool
    vertices: np.ndarray      # (V, 3)
    frames: np.ndarray        # (V, 3, 3)
    nnf: np.ndarray           # (n, V, 2)
    angle: np.ndarray         # (n, V)
    scale: np.ndarray         # (n, V)


@dataclass(eq=False)
class SynthesisResult:
    """The finest texture and what it was made from.

    Parameters
    ----------
    colour : (S, S, 3) uint8
        Chart borders not yet dilated.
    seen : (S, S) bool
        Texels some photo sees.
    source_share : dict of str to float
        Share of texels in each photo's source region S.
    seconds : dict of str to float
        Time per scale.
    """

    colour: np.ndarray
    seen: np.ndarray
    source_share: dict
    seconds: dict


def flow_level_of(levels: list):
    """The scale the hair flow is solved on: the finest whose vertices are at least
    :data:`FLOW_SPACING` apart (the flow is smooth at that size; solving it on the finest
    scale of ``full`` would cost seconds), else the coarsest."""
    coarse_enough = [level for level in levels if level.spacing >= FLOW_SPACING]
    return coarse_enough[-1] if coarse_enough else levels[0]


def iterations_per_scale(iterations: tuple, scales: int) -> tuple:
    """Iterations for ``scales`` scales: the last ones of ``iterations``, or its first repeated."""
    iterations = tuple(int(n) for n in iterations)
    if len(iterations) >= scales:
        return iterations[len(iterations) - scales:]
    return (iterations[0],) * (scales - len(iterations)) + iterations


@numba.njit(cache=True)
def _vertices_in_source(vertex_start, vertex_entries, entry_texel, texel_in_source, vertex_ok):
    """Vertices all of whose patch texels lie in S (and whose centre pixel is valid)."""
    out = np.zeros(vertex_ok.shape[0], np.bool_)
    for j in range(vertex_ok.shape[0]):
        if not vertex_ok[j] or vertex_start[j + 1] == vertex_start[j]:
            continue
        inside = True
        for slot in range(vertex_start[j], vertex_start[j + 1]):
            if not texel_in_source[entry_texel[vertex_entries[slot]]]:
                inside = False
                break
        out[j] = inside
    return out


def initial_texture(sources, texel_xyz: np.ndarray) -> np.ndarray:
    """The texture before synthesis (Sec. 4.2.1): the photo that faces each texel best; the
    rest filled from the covered texels around by inverse-distance weighting.

    Returns
    -------
    (T, 3) float32
    """
    facing = np.where(sources.texel_seen, sources.texel_facing, -np.inf)
    best = np.argmax(facing, axis=0)
    covered = np.isfinite(facing.max(axis=0))
    colour = sources.texel_photo[best, np.arange(len(best))]
    holes = np.flatnonzero(~covered)
    if len(holes) and covered.any():
        known = np.flatnonzero(covered)
        tree = cKDTree(texel_xyz[known])
        distance, nearest = tree.query(texel_xyz[holes], k=min(8, len(known)))
        distance, nearest = distance.reshape(len(holes), -1), nearest.reshape(len(holes), -1)
        weight = 1.0 / np.maximum(distance, 1e-6) ** 2
        colour[holes] = ((weight[..., None] * colour[known[nearest]]).sum(axis=1)
                         / weight.sum(axis=1, keepdims=True))
    return colour.astype(np.float32)


def upsampled_texture(previous: ScaleState, valid: np.ndarray) -> np.ndarray:
    """(T, 3) float32 colours of a finer scale's texels from the coarser texture (same atlas)."""
    size = previous.valid.shape[0]
    image = np.zeros((size, size, 3), np.float32)
    image[previous.valid] = previous.colour
    image, _ = dilate_texture(image, previous.valid, 3)
    fine = cv2.resize(image, (valid.shape[1], valid.shape[0]), interpolation=cv2.INTER_LINEAR)
    return fine[valid].astype(np.float32)


def texture_image(colour: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(S, S, 3) uint8 image of per-texel colours."""
    image = np.zeros(valid.shape + (3,), np.uint8)
    image[valid] = np.clip(np.rint(colour), 0, 255).astype(np.uint8)
    return image


@numba.njit(cache=True, parallel=True)
def choose_gradient_sources(neighbours, alpha, per_view, in_source, prefer_sources, choice):
    """Per texel, the photo with the largest ``alpha_i |grad I_i|`` (L1 over the neighbours).

    With ``prefer_sources``, a texel inside some photo's source region S chooses among
    those photos only: their texture there is the photo itself, not a synthesis.
    """
    for t in numba.prange(per_view.shape[1]):
        any_source = False
        if prefer_sources:
            for i in range(per_view.shape[0]):
                any_source = any_source or in_source[i, t]
        best, best_score = 0, -1.0
        for i in range(per_view.shape[0]):
            if any_source and not in_source[i, t]:
                continue
            magnitude = 0.0
            for slot in range(4):
                n = neighbours[t, slot]
                if n >= 0:
                    for ch in range(per_view.shape[2]):
                        magnitude += abs(per_view[i, n, ch] - per_view[i, t, ch])
            score = alpha[i, t] * magnitude
            if score > best_score:
                best, best_score = i, score
        choice[t] = best


def view_blend_weights(facing: np.ndarray, power: float = 1.0) -> np.ndarray:
    """(n, T) alpha_i: ``normal . (-view direction)`` clamped at 0, to ``power``, normalised
    over the photos (the paper: power 1)."""
    alpha = np.maximum(facing, 0.0).astype(np.float32) ** np.float32(power)
    total = alpha.sum(axis=0)
    return np.where(total > 1e-6, alpha / np.maximum(total, 1e-6),
                    np.float32(1.0 / len(alpha))).astype(np.float32)


def blend_and_solve(per_view: np.ndarray, alpha: np.ndarray, poisson: ScreenedPoisson,
                    start: np.ndarray, iterations: int, in_source: np.ndarray,
                    prefer_sources: bool = True):
    """Blend the photos' textures, pick gradients, solve (a generator returning (T, 3)).

    Parameters
    ----------
    per_view : (n, T, 3) float32
        Each photo's synthesised texture.
    alpha : (n, T) float32
        View weights (:func:`view_blend_weights`).
    poisson : ScreenedPoisson
    start : (T, 3) float
        Initial guess (the current texture).
    iterations : int
    in_source : (n, T) bool
        Texels in each photo's source region S.
    prefer_sources : bool
        See :func:`choose_gradient_sources`.
    """
    anchor = np.einsum("it,itc->tc", alpha, per_view)
    choice = np.empty(per_view.shape[1], np.int64)
    choose_gradient_sources(poisson.neighbours, alpha, per_view, in_source, prefer_sources, choice)
    yield
    rhs = poisson.rhs(anchor, per_view, choice)
    solution = yield from poisson.solve(rhs, start, iterations)
    return np.clip(solution, 0.0, 255.0).astype(np.float32)


class _Clock:
    """Tells the kernels' driver how many vertices fit in one work slice."""

    def __init__(self):
        self.seconds_per_item = None

    def chunk(self, default: int) -> int:
        if self.seconds_per_item is None:
            return default
        return max(64, int(WORK_SLICE_SECONDS / max(self.seconds_per_item, 1e-9)))

    def record(self, items: int, seconds: float) -> None:
        if items > 0:
            rate = seconds / items
            self.seconds_per_item = rate if self.seconds_per_item is None else (
                0.5 * self.seconds_per_item + 0.5 * rate)


class PhaseTimes(dict):
    """Seconds spent per phase of the synthesis, summed over scales (for the benchmark)."""

    @contextmanager
    def __call__(self, phase: str):
        started = time.perf_counter()
        try:
            yield
        finally:
            self[phase] = self.get(phase, 0.0) + time.perf_counter() - started


def synthesize_texture(surface, capture, masks: dict, cameras: dict, head,
                       settings: SynthesisSettings):
    """Algorithm 1 over the surface's scales; a generator that returns a SynthesisResult.

    Parameters
    ----------
    surface : Surface
        With ``levels`` (coarse to fine, from ``remesh``).
    capture : Capture
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    head : HeadModel
    settings : SynthesisSettings

    Yields
    ------
    Progress
        With ``preview`` the current (S, S, 3) uint8 texture after each iteration.
    """
    levels = surface.levels
    counts = iterations_per_scale(settings.iterations, len(levels))
    work = [(n + 1) * len(level.vertices) for n, level in zip(counts, levels)]
    total_work, done_work = float(sum(work)), 0.0
    finest = levels[-1]
    names = list(masks)
    phases, clock = PhaseTimes(), _Clock()
    fine_mesh = TriangleMesh(finest.vertices, finest.faces)
    yield Progress(0.0, "seeing G from the photos")
    with phases("sources"):
        # The views side by side: each drawing's serial parts (projection, numpy) overlap.
        geometry = dict(zip(names, each_view_in_parallel(
            lambda name: view_geometry(fine_mesh, head, cameras[name],
                                       frames=not settings.flow_frames), names)))
    tensors, flow_tree = None, None
    if settings.flow_frames:
        yield Progress(0.0, "the hair flow the photos show")
        flow_level = flow_level_of(levels)
        tensors = yield from _timed_steps(
            flow_tensor_steps(flow_level.vertices, flow_level.normals, flow_level.faces,
                              capture, masks, cameras, geometry, settings.flow_smoothness,
                              settings.flow_prior),
            phases, "flow", 0.0, "the hair flow the photos show")
        with phases("flow"):
            flow_tree = cKDTree(flow_level.vertices)
            fine_tensors = tensors[flow_tree.query(finest.vertices)[1]]
        yield Progress(0.0, "turning the photos' frames to the flow")
        with phases("flow"):
            geometry = dict(zip(names, each_view_in_parallel(
                lambda name: turn_frames(geometry[name], fine_mesh, cameras[name],
                                         fine_tensors), names)))
    previous, seconds, iteration_counter = None, {}, 0
    views = None  # what the photos' pixels show of G: the same at every scale
    for scale_index, (level, iterations) in enumerate(zip(levels, counts)):
        started = time.perf_counter()
        label = f"scale {scale_index + 1}/{len(levels)}"
        valid = level.valid
        pixel_size = 2.0 * level.spacing / settings.patch_size
        unit = len(level.vertices)
        yield Progress(done_work / total_work, f"{label}: patches")
        texel_xyz = level.positions[valid].astype(np.float64)
        texel_normal = level.texel_normals[valid].astype(np.float64)
        frames = None
        if tensors is not None:
            with phases("flow"):
                nearest = flow_tree.query(level.vertices)[1]
                frames = turned_frames(level.normals, tensors[nearest])
        yield Progress(done_work / total_work, f"{label}: patches")
        layout = yield from _timed_steps(
            patch_layout_steps(level.vertices, level.normals, level.faces, texel_xyz,
                               texel_normal, pixel_size, settings.patch_size, frames),
            phases, "patches", done_work / total_work, f"{label}: patches")
        entry_texel = layout.entry_texel
        yield Progress(done_work / total_work, f"{label}: sources")
        with phases("sources"):
            neighbours, texel_size = texel_neighbours(valid, level.positions)
            poisson = ScreenedPoisson(neighbours, settings.screening)
        if views is None:
            with phases("sources"):
                views = view_stack(masks, cameras, geometry, settings.source_angle)
        sources = yield from _timed_steps(
            source_stack_steps(capture, masks, cameras, geometry, texel_xyz, texel_normal,
                               texel_size, settings.source_angle, views=views),
            phases, "sources", done_work / total_work, f"{label}: sources")
        alpha = view_blend_weights(sources.texel_facing, settings.alpha_power)
        yield Progress(done_work / total_work, f"{label}: initialising")
        with phases("initialise"):
            colour = (initial_texture(sources, texel_xyz) if previous is None
                      else upsampled_texture(previous, valid))
        yield Progress(done_work / total_work, f"{label}: initialising")
        with phases("initialise"):
            nnf, angle, scale, fixed = _initial_field(layout, sources, cameras, names, previous,
                                                      entry_texel, settings.seed + 7919 * scale_index)
            weights = (layout.pixel_texels > 0).astype(np.float32)
            totals = weights.sum(axis=1)
            targets = np.zeros((layout.n_vertices, settings.patch_size ** 2, 3), np.float32)
            cost = np.zeros(fixed.shape)
            per_view = np.zeros((len(names), len(texel_xyz), 3), np.float32)
            axes = np.zeros((len(names), layout.n_vertices, 4))
        for iteration in range(iterations):
            iteration_counter += 1
            step = f"{label}, iteration {iteration + 1}/{iterations}"
            with phases("targets"):
                patchmatch.read_target_patches(layout.vertex_start, layout.vertex_entries,
                                               entry_texel, layout.entry_pixel, layout.pixel_texels,
                                               colour, targets)
            yield Progress((done_work + unit * iteration) / total_work, f"{step}: patch search")
            backward = iteration % 2 == 1
            position = 0
            while position < layout.n_vertices:
                stop = min(layout.n_vertices, position + clock.chunk(1024))
                with phases("search"):
                    tick = time.perf_counter()
                    patchmatch.search(layout.order, layout.rank, layout.neighbour_start,
                                      layout.neighbours, layout.vertices, layout.frames,
                                      sources.images, sources.frame_maps, sources.valid,
                                      sources.sizes, pixel_size, layout.offsets, targets, weights,
                                      totals, nnf, angle, scale, cost, fixed, position, stop,
                                      backward, settings.seed, iteration_counter,
                                      settings.max_angle, settings.min_scale, settings.max_scale)
                    clock.record(stop - position, time.perf_counter() - tick)
                position = stop
                yield Progress((done_work + unit * (iteration + stop / unit)) / total_work,
                               f"{step}: patch search")
            fraction = (done_work + unit * (iteration + 1)) / total_work
            with phases("voting"):
                voting.source_patch_axes(sources.frame_maps, sources.sizes, pixel_size, nnf, angle,
                                         scale, axes)
            for first in range(0, len(texel_xyz), VOTE_CHUNK):
                with phases("voting"):
                    voting.vote(layout.texel_start, layout.entry_vertex, layout.entry_ab,
                                layout.entry_gamma, axes, nnf, sources.images, sources.sizes,
                                sources.texel_in_source, sources.texel_photo, colour, per_view,
                                first, min(first + VOTE_CHUNK, len(texel_xyz)))
                yield Progress(fraction, f"{step}: colour voting")
            solver = blend_and_solve(per_view, alpha, poisson, colour, settings.poisson_iterations,
                                     sources.texel_in_source, settings.prefer_source_gradients)
            colour = yield from _timed_steps(solver, phases, "poisson", fraction,
                                             f"{step}: screened Poisson")
            yield Progress(fraction, f"{step} done", preview=texture_image(colour, valid))
        done_work += work[scale_index]
        previous = ScaleState(colour, valid, layout.vertices, layout.frames, nnf, angle, scale)
        seconds[label] = time.perf_counter() - started
    yield Progress(1.0, "the texture's image")
    seen = np.zeros(finest.valid.shape, bool)
    seen[finest.valid] = sources.texel_seen.any(axis=0)
    share = {name: float(sources.texel_in_source[i].mean()) for i, name in enumerate(names)}
    seconds.update({f"phase {name}": value for name, value in phases.items()})
    return SynthesisResult(texture_image(colour, finest.valid), seen, share, seconds)


def _timed_steps(steps, phases: PhaseTimes, phase: str, fraction: float, message: str):
    """Relay a generator's steps as progress, timing its work (not the pauses); return its value.

    A step that yields a number is reported as that many steps done.
    """
    while True:
        try:
            with phases(phase):
                count = next(steps)
        except StopIteration as finished:
            return finished.value
        yield Progress(fraction, message if count is None else f"{message}, {count} steps")


def _initial_field(layout, sources, cameras, names, previous, entry_texel, seed):
    """The field at the start of a scale.

    Vertices whose patch lies in a photo's S take their back-projection (and keep it:
    they are source patches); the others the coarser scale's field carried over, or a
    random pixel in S where there is none or it leaves S.
    """
    count, vertices = len(names), layout.n_vertices
    nnf = np.zeros((count, vertices, 2))
    angle = np.zeros((count, vertices))
    scale = np.ones((count, vertices))
    if previous is not None:
        nearest = cKDTree(previous.vertices).query(layout.vertices)[1].astype(np.int64)
        patchmatch.transfer_field(layout.vertices, previous.vertices, previous.frames, nearest,
                                  sources.frame_maps, sources.sizes, previous.nnf, previous.angle,
                                  previous.scale, nnf, angle, scale)
    fixed = np.zeros((count, vertices), bool)
    rng = np.random.default_rng(seed)
    for i, name in enumerate(names):
        height, width = sources.sizes[i]
        pixels = cameras[name].project(layout.vertices)
        u = np.rint(pixels[:, 0]).astype(np.int64)
        v = np.rint(pixels[:, 1]).astype(np.int64)
        inside = (u >= 0) & (v >= 0) & (u < width) & (v < height)
        ok = inside & sources.valid[i, np.clip(v, 0, height - 1), np.clip(u, 0, width - 1)]
        fixed[i] = _vertices_in_source(layout.vertex_start, layout.vertex_entries, entry_texel,
                                       sources.texel_in_source[i], ok)
        nnf[i, fixed[i]] = pixels[fixed[i]]
        angle[i, fixed[i]], scale[i, fixed[i]] = 0.0, 1.0
        gu, gv = np.rint(nnf[i, :, 0]), np.rint(nnf[i, :, 1])
        finite = np.isfinite(gu) & np.isfinite(gv)
        gu_i = np.where(finite, gu, -1).astype(np.int64)
        gv_i = np.where(finite, gv, -1).astype(np.int64)
        landed = (finite & (gu_i >= 0) & (gv_i >= 0) & (gu_i < width) & (gv_i < height))
        landed[landed] = sources.valid[i, gv_i[landed], gu_i[landed]]
        redo = ~fixed[i] & ~landed
        candidates = sources.valid_pixels[i]
        if redo.any() and len(candidates):
            nnf[i, redo] = candidates[rng.integers(0, len(candidates), int(redo.sum()))]
            angle[i, redo], scale[i, redo] = 0.0, 1.0
    return nnf, angle, scale, fixed
