"""``clip``: keep the outer hair surface (paper Sec. 4.1.4) -> G.

The inner surface of G_DEF (the part that lies on the head, or faces the head's centre
from inside the hair) is removed; what is left is the open outer surface that the texture
lives on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairstudio.core.stage import Progress, Stage


@dataclass(frozen=True)
class ClipParams:
    """Parameters of ``clip``.

    Attributes
    ----------
    head_margin : float, default: 0.006
        Faces closer than this to the head (metres) belong to the inner surface.
    inward_cosine : float, default: -0.3
        Faces whose normal points toward the head's centre more than this are inner faces.
    """

    head_margin: float = 0.006
    inward_cosine: float = -0.3


def outer_surface(mesh, head, head_margin: float, inward_cosine: float):
    """The faces of a closed hair mesh that face away from, and lie off, the head."""
    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    distance = head.signed_distance_volume().sample(centroids, fill=1.0)
    outward = centroids - head.centre
    outward /= np.maximum(np.linalg.norm(outward, axis=1, keepdims=True), 1e-12)
    facing = np.einsum("ij,ij->i", mesh.face_normals(), outward)
    keep = (distance > head_margin) & (facing > inward_cosine)
    return mesh.submesh(keep)


class Clip(Stage):
    """Outer surface of G_DEF."""

    name, version = "clip", 1
    inputs = ("deformed", "head")
    Params = ClipParams

    def run(self, inputs, params: ClipParams):
        yield Progress(0.0, "clipping the inner surface")
        return outer_surface(inputs["deformed"], inputs["head"], params.head_margin, params.inward_cosine)
