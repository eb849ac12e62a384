"""``clip``: visibility- and boundary-based clipping (paper Sec. 4.1.4) -> G.

Inner surface: for each vertex of the closed G_DEF, the segment from the head's centre to
the vertex is tested against the hair volume; when the segment passes through hair before
it reaches the vertex, another part of the shape lies between, so the vertex is on the
outer surface and kept; otherwise it faces the head and goes. Hair-face boundary: a vertex
that some view sees in front of the head where the photo shows no hair (the face, the
neck) goes too. What remains is the open outer surface G the texture lives on; G_DEF stays
the hair volume of the later stages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.volume import Volume
from hairstudio.render import voxelize_mesh
from hairstudio.stages.inputs.projection import occluder_depth


@dataclass(frozen=True)
class ClipParams:
    """Parameters of ``clip``.

    Attributes
    ----------
    spacing : float, default: 0.003
        Voxel edge of the hair volume the segments are tested against, metres.
    vertex_clearance : float, default: 0.008
        The part of each segment next to its vertex that is not tested (the vertex's own
        side of the shell), metres.
    samples : int, default: 48
        Test points along each segment.
    boundary_margin : float, default: 0.004
        A vertex this much in front of the head on a face pixel is clipped, metres.
    head_margin : float, default: 0.004
        Vertices closer than this to the head lie on it: inner surface, whatever the
        segment test says (it is fooled where the neck is thinner than the skull).
    """

    spacing: float = 0.003
    vertex_clearance: float = 0.008
    samples: int = 48
    boundary_margin: float = 0.004
    head_margin: float = 0.004


def outer_vertices(mesh, head, spacing: float, clearance: float, samples: int) -> np.ndarray:
    """(V,) bool: vertices whose segment from the head's centre crosses the hair first.

    The hair is the inside of ``mesh`` outside the head.
    """
    centre = head.centre
    lower, upper = mesh.bounds()
    grid = Volume.around(np.minimum(lower, centre), np.maximum(upper, centre), spacing, margin=2)
    inside = voxelize_mesh(mesh, grid.origin, grid.spacing, grid.shape)
    outside_head = head.signed_distance_volume().sample(grid.grid_points(), fill=1.0).reshape(grid.shape) > 0
    grid.values = (inside & outside_head).astype(np.float32)
    offsets = mesh.vertices - centre
    length = np.linalg.norm(offsets, axis=1)
    # Test points from the centre up to `clearance` before the vertex.
    fractions = np.linspace(0.0, 1.0, samples)[None, :] * np.maximum(length - clearance, 0.0)[:, None]
    unit = offsets / np.maximum(length, 1e-12)[:, None]
    outer = np.zeros(len(offsets), dtype=bool)
    # From the vertex end inward, each test point only for the vertices not yet found
    # outer: an outer vertex is usually found at its first one, just below it.
    pending = np.arange(len(offsets))
    for sample in reversed(range(samples)):
        if not len(pending):
            break
        points = centre + fractions[pending, sample, None] * unit[pending]
        found = grid.sample(points, fill=0.0) > 0.5
        outer[pending[found]] = True
        pending = pending[~found]
    return outer


def face_vertices(mesh, masks: dict, cameras: dict, head, margin: float) -> np.ndarray:
    """(V,) bool: vertices seen in front of the head where a photo shows no hair."""
    clipped = np.zeros(mesh.n_vertices, dtype=bool)
    for name, hair_mask in masks.items():
        camera = cameras[name]
        head_depth = occluder_depth(head, camera)
        pixels = np.rint(camera.project(mesh.vertices)).astype(np.int64)
        u, v = pixels[:, 0], pixels[:, 1]
        inside = (u >= 0) & (v >= 0) & (u < camera.width) & (v < camera.height)
        index = np.flatnonzero(inside)
        ui, vi = u[index], v[index]
        on_face = ~hair_mask[vi, ui] & np.isfinite(head_depth[vi, ui])
        in_front = camera.depth(mesh.vertices[index]) < head_depth[vi, ui] - margin
        clipped[index[on_face & in_front]] = True
    return clipped


def clip_shape(mesh, head, masks: dict, cameras: dict, params: ClipParams):
    """The outer hair surface G of G_DEF (faces whose three vertices are all kept)."""
    keep = outer_vertices(mesh, head, params.spacing, params.vertex_clearance, params.samples)
    keep &= ~face_vertices(mesh, masks, cameras, head, params.boundary_margin)
    keep &= head.signed_distance_volume().sample(mesh.vertices, fill=1.0) > params.head_margin
    return mesh.submesh(keep[mesh.faces].all(axis=1))


class Clip(Stage):
    """Outer surface of G_DEF, clipped at the hair-face boundary."""

    name, version = "clip", 2
    inputs = ("deformed", "head", "masks", "cameras")
    Params = ClipParams

    def run(self, inputs, params: ClipParams):
        yield Progress(0.0, "clipping the inner surface")
        return clip_shape(inputs["deformed"], inputs["head"], inputs["masks"], inputs["cameras"], params)
