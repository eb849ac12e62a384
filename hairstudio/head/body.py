"""The built-in reference bust: neck, shoulders, upper chest and upper back.

Made like the reference head (:mod:`hairstudio.head.reference`): a smooth union of
capsules and ellipsoids, cut flat at :data:`BODY_BOTTOM`, meshed with marching cubes,
decimated and Taubin-smoothed. World frame: metres, +y up, +z out of the face, +x toward
the subject's left. Its neck is a capsule 1 mm wider than the head's neck cylinder that
comes out of it about 5 cm below the chin and buries the head's closed neck end
(y = -0.25); shoulders 0.44 m across at y ~ -0.30, the upper back at z ~ -0.14 and the
chest at z ~ +0.09. The two meshes overlap in the neck: each is closed on its own, and
together (:attr:`hairstudio.head.HeadModel.occluder`) they are the person.
"""

from __future__ import annotations

import functools

import numpy as np

from hairstudio.core.mesh import TriangleMesh
from hairstudio.head.reference import (Part, capsule_part, ellipsoid_part, mesh_field, sample_parts,
                                       stored_mesh)

#: The bust is cut flat here, metres.
BODY_BOTTOM = -0.45

#: Grid spacing used to mesh the reference bust, metres (it has no small features).
BODY_SPACING = 0.004

#: Face count of the reference bust mesh.
BODY_FACES = 16000

# Box sampled for the bust, metres; wide enough that the surface never reaches it.
_LOWER = np.array([-0.25, BODY_BOTTOM - 0.012, -0.19])
_UPPER = np.array([0.25, -0.135, 0.14])

# Axis of the neck in x and z, as the head's neck cylinder's (reference.py).
_NECK_X, _NECK_Z = 0.0, -0.025


def _body_parts() -> list[Part]:
    """The sculpture, in the order the parts are blended in."""
    neck = capsule_part("neck", (_NECK_X, -0.34, _NECK_Z), (_NECK_X, -0.21, _NECK_Z), 0.055, blend=0.0)
    parts = [
        neck,
        # Upper torso: the rib cage, its top under the collar bones.
        ellipsoid_part("torso", (0.0, -0.40, -0.030), (0.150, 0.140, 0.100), blend=0.05),
        # Collar bones to shoulders, one bar across.
        capsule_part("shoulder line", (-0.170, -0.285, -0.035), (0.170, -0.285, -0.035), 0.042,
                     blend=0.04),
        ellipsoid_part("chest", (0.0, -0.375, 0.005), (0.135, 0.085, 0.085), blend=0.04),
        ellipsoid_part("upper back", (0.0, -0.345, -0.065), (0.135, 0.090, 0.075), blend=0.04),
    ]
    for side in (+1.0, -1.0):
        label = "left" if side > 0 else "right"
        parts += [
            # The trapezius: the slope from the neck down to the shoulder.
            capsule_part(f"trapezius {label}", (side * 0.030, -0.200, -0.045),
                         (side * 0.150, -0.270, -0.045), 0.026, blend=0.04),
            ellipsoid_part(f"deltoid {label}", (side * 0.178, -0.345, -0.030), (0.045, 0.090, 0.052),
                           blend=0.04),
        ]
    return parts


def body_field(spacing: float = BODY_SPACING):
    """The bust's implicit field sampled on a regular grid.

    Parameters
    ----------
    spacing : float
        Grid spacing, metres.

    Returns
    -------
    field : (NX, NY, NZ) float32, metres
        Negative inside the bust; roughly the distance to the surface near it.
    origin : (3,) float64, metres
        Position of sample ``(0, 0, 0)``.
    """
    field, origin = sample_parts(_body_parts(), _LOWER, _UPPER, spacing)
    y = (origin[1] + spacing * np.arange(field.shape[1])).astype(np.float32)
    # Cut flat at the bottom: the intersection with the half-space above it.
    np.maximum(field, np.float32(BODY_BOTTOM) - y[None, :, None], out=field)
    return field, origin


def build_reference_body(spacing: float = BODY_SPACING, target_faces: int = BODY_FACES) -> TriangleMesh:
    """Build the reference bust mesh from scratch (deterministic, not cached).

    Parameters
    ----------
    spacing : float
        Grid spacing, metres.
    target_faces : int
        Face count after decimating the marching-cubes surface.

    Returns
    -------
    TriangleMesh
        Closed, watertight, faces counter-clockwise seen from outside.
    """
    field, origin = body_field(spacing)
    return mesh_field(field, origin, spacing, target_faces)


@functools.lru_cache(maxsize=1)
def _cached_reference_body() -> TriangleMesh:
    return stored_mesh("reference-body", _body_parts(), BODY_BOTTOM, BODY_SPACING, BODY_FACES, _LOWER, _UPPER,
                       build=build_reference_body)


def reference_body_mesh() -> TriangleMesh:
    """The reference bust, built once (kept in the user's cache folder) and loaded once per process.

    Returns
    -------
    TriangleMesh
        A fresh copy each call, so callers may modify it freely.
    """
    mesh = _cached_reference_body()
    return TriangleMesh(mesh.vertices.copy(), mesh.faces.copy())
