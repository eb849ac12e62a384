"""The built-in reference head: an implicit sculpture meshed with marching cubes.

The head is a smooth union of ellipsoids, capsules and a capped neck cylinder
(eye sockets and ear bowls carved out), sampled on a regular grid, meshed with
``skimage.measure.marching_cubes``, decimated (libigl qslim) and Taubin-smoothed.
World frame: metres, +y up, +z out of the face, +x toward the subject's left.
Crown at y ~ +0.12, chin at y ~ -0.11, neck closed at y = -0.25.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import igl
import numpy as np
from scipy import sparse

from hairstudio.core.mesh import TriangleMesh
from hairstudio.head import implicit, stored
from hairstudio.head.stored import library_versions

#: (3,) float64, metres: centre of the cranium ellipsoid.
CRANIUM_CENTRE = np.array([0.0, 0.03, -0.01])

#: Grid spacing used to mesh the reference head, metres.
REFERENCE_SPACING = 0.002

#: Face count of the reference head mesh.
REFERENCE_FACES = 60000

# Box sampled for the head, metres; wide enough that the surface never reaches it.
_LOWER = np.array([-0.105, -0.255, -0.125])
_UPPER = np.array([0.105, 0.135, 0.135])
_NECK_BOTTOM = -0.25


@dataclass(frozen=True)
class Part:
    """One primitive of the sculpture and how it joins the shape so far."""

    name: str
    kind: str        # "ellipsoid", "capsule" or "cylinder"
    params: dict
    blend: float     # smooth-min width, metres
    carve: bool = False

    def box(self, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box, metres, outside which the part leaves the surface unchanged."""
        p = self.params
        if self.kind == "ellipsoid":
            reach = max(p["radii"])
            lower, upper = np.asarray(p["centre"]) - reach, np.asarray(p["centre"]) + reach
        elif self.kind == "capsule":
            ends = np.array([p["start"], p["end"]])
            lower, upper = ends.min(axis=0) - p["radius"], ends.max(axis=0) + p["radius"]
        else:
            (ax, az), r = p["axis_xz"], p["radius"]
            lower = np.array([ax - r, p["y_bottom"], az - r])
            upper = np.array([ax + r, p["y_top"], az + r])
        # Near the surface, beyond the blend width the smooth min is the plain min.
        pad = self.blend + 3 * spacing
        return lower - pad, upper + pad

    def field(self, x, y, z):
        p = self.params
        if self.kind == "ellipsoid":
            return implicit.ellipsoid(x, y, z, p["centre"], p["radii"], p.get("rotation"))
        if self.kind == "capsule":
            return implicit.capsule(x, y, z, p["start"], p["end"], p["radius"])
        return implicit.vertical_cylinder(x, y, z, p["axis_xz"], p["radius"], p["y_bottom"], p["y_top"])


def ellipsoid_part(name, centre, radii, blend, rotation=None, carve=False):
    params = {"centre": tuple(centre), "radii": tuple(radii)}
    if rotation is not None:
        params["rotation"] = rotation
    return Part(name, "ellipsoid", params, blend, carve)


def capsule_part(name, start, end, radius, blend):
    return Part(name, "capsule", {"start": tuple(start), "end": tuple(end), "radius": radius}, blend)


def _head_parts() -> list[Part]:
    """The sculpture, in the order the parts are blended in."""
    nose_tilt = implicit.rotation_xyz(-33.0, 0.0, 0.0)
    parts = [
        ellipsoid_part("cranium", CRANIUM_CENTRE, (0.075, 0.09, 0.095), blend=0.0),
        # Lower face: cheekbones to jaw, set forward of the cranium centre.
        ellipsoid_part("face", (0.0, -0.03, 0.020), (0.062, 0.068, 0.068), blend=0.03),
        # The mouth region bulges forward over the teeth.
        ellipsoid_part("muzzle", (0.0, -0.050, 0.066), (0.030, 0.028, 0.020), blend=0.02),
        ellipsoid_part("chin", (0.0, -0.092, 0.066), (0.019, 0.014, 0.013), blend=0.02),
        ellipsoid_part("brow ridge", (0.0, 0.026, 0.074), (0.050, 0.010, 0.013), blend=0.018),
        ellipsoid_part("nose", (0.0, 0.002, 0.097), (0.0085, 0.022, 0.010), blend=0.01, rotation=nose_tilt),
        ellipsoid_part("nose tip", (0.0, -0.015, 0.106), (0.0095, 0.0085, 0.0095), blend=0.008),
        ellipsoid_part("nostrils", (0.0, -0.022, 0.096), (0.016, 0.0075, 0.009), blend=0.008),
        ellipsoid_part("upper lip", (0.0, -0.046, 0.088), (0.022, 0.0055, 0.009), blend=0.007),
        ellipsoid_part("lower lip", (0.0, -0.0575, 0.086), (0.019, 0.006, 0.009), blend=0.007),
    ]
    for side in (+1.0, -1.0):
        label = "left" if side > 0 else "right"
        ear_turn = implicit.rotation_xyz(-15.0, side * -20.0, 0.0)
        parts += [
            ellipsoid_part(f"cheekbone {label}", (side * 0.042, -0.008, 0.058), (0.022, 0.016, 0.020),
                       blend=0.02),
            capsule_part(f"jaw {label}", (side * 0.052, -0.058, -0.015), (side * 0.018, -0.095, 0.055),
                     0.010, blend=0.025),
            # Eye sockets carved under the brow, with eyeballs set in them.
            ellipsoid_part(f"eye socket {label}", (side * 0.032, 0.010, 0.090), (0.018, 0.011, 0.012),
                       blend=0.006, carve=True),
            ellipsoid_part(f"eyeball {label}", (side * 0.032, 0.009, 0.071), (0.0125, 0.0125, 0.0125),
                       blend=0.003),
            # Ears: flattened ellipsoids, tilted back and turned so their rims stand out.
            ellipsoid_part(f"ear {label}", (side * 0.075, 0.0, -0.012), (0.009, 0.031, 0.019),
                       blend=0.006, rotation=ear_turn),
            ellipsoid_part(f"concha {label}", (side * 0.0845, -0.004, -0.008), (0.004, 0.012, 0.009),
                       blend=0.003, carve=True, rotation=ear_turn),
        ]
    parts.append(Part("neck", "cylinder", {"axis_xz": (0.0, -0.025), "radius": 0.054,
                                           "y_bottom": _NECK_BOTTOM, "y_top": 0.01}, blend=0.035))
    return parts


def head_field(spacing: float = REFERENCE_SPACING):
    """The head's implicit field sampled on a regular grid.

    Parameters
    ----------
    spacing : float
        Grid spacing, metres.

    Returns
    -------
    field : (NX, NY, NZ) float32, metres
        Negative inside the head; roughly the distance to the surface near it.
    origin : (3,) float64, metres
        Position of sample ``(0, 0, 0)``.
    """
    return sample_parts(_head_parts(), _LOWER, _UPPER, spacing)


def sample_parts(parts, lower, upper, spacing: float):
    """Blend a sculpture's parts, in order, on a regular grid over a box.

    Parameters
    ----------
    parts : list of Part
    lower, upper : (3,) float, metres
        The box sampled; wide enough that the surface never reaches it.
    spacing : float
        Grid spacing, metres.

    Returns
    -------
    field : (NX, NY, NZ) float32, metres
        Negative inside; roughly the distance to the surface near it.
    origin : (3,) float64, metres
        Position of sample ``(0, 0, 0)`` (``lower``).
    """
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    shape = np.ceil((upper - lower) / spacing).astype(int) + 1
    axes = [(lower[a] + spacing * np.arange(shape[a])).astype(np.float32) for a in range(3)]
    field = np.full(tuple(shape), np.float32(1.0), dtype=np.float32)
    for part in parts:
        part_lower, part_upper = part.box(spacing)
        start = np.clip(np.floor((part_lower - lower) / spacing).astype(int), 0, shape)
        stop = np.clip(np.ceil((part_upper - lower) / spacing).astype(int) + 1, 0, shape)
        block = tuple(slice(a, b) for a, b in zip(start, stop))
        x = axes[0][block[0], None, None]
        y = axes[1][None, block[1], None]
        z = axes[2][None, None, block[2]]
        d = part.field(x, y, z).astype(np.float32, copy=False)
        current = field[block]
        if part.carve:
            field[block] = implicit.smooth_subtract(current, d, part.blend)
        elif part.blend > 0:
            field[block] = implicit.smooth_union(current, d, part.blend)
        else:
            field[block] = np.minimum(current, d)
    return field, lower.copy()


def taubin_smooth(mesh: TriangleMesh, iterations: int = 5, lam: float = 0.5,
                  mu: float = -0.53) -> TriangleMesh:
    """Taubin (lambda/mu) smoothing with the uniform Laplacian; connectivity is unchanged.

    Removes marching-cubes terracing without shrinking the shape.
    """
    edges = mesh.edges()
    n = mesh.n_vertices
    adjacency = sparse.coo_matrix((np.ones(2 * len(edges)), (np.r_[edges[:, 0], edges[:, 1]],
                                                             np.r_[edges[:, 1], edges[:, 0]])),
                                  shape=(n, n)).tocsr()
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    averaging = sparse.diags(1.0 / np.maximum(degree, 1)) @ adjacency
    vertices = mesh.vertices.copy()
    for _ in range(iterations):
        for factor in (lam, mu):
            vertices = vertices + factor * (averaging @ vertices - vertices)
    return TriangleMesh(vertices, mesh.faces.copy())


def build_reference_head(spacing: float = REFERENCE_SPACING,
                         target_faces: int = REFERENCE_FACES) -> TriangleMesh:
    """Build the reference head mesh from scratch (deterministic, not cached).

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
    field, origin = head_field(spacing)
    return mesh_field(field, origin, spacing, target_faces)


def mesh_field(field, origin, spacing: float, target_faces: int) -> TriangleMesh:
    """The zero level of a sampled field as a closed mesh: marching cubes, qslim, Taubin.

    Parameters
    ----------
    field : (NX, NY, NZ) float32, metres
        Negative inside, positive on the grid's border.
    origin : (3,) float64, metres
        Position of sample ``(0, 0, 0)``.
    spacing : float
        Grid spacing, metres.
    target_faces : int
        Face count after decimation.

    Returns
    -------
    TriangleMesh
        Closed, watertight, faces counter-clockwise seen from outside.
    """
    from skimage import measure  # slow to import; only needed when building

    # A border of positive samples guarantees the marching-cubes surface is closed.
    field = np.pad(field, 1, mode="constant", constant_values=np.float32(1.0))
    origin = origin - spacing
    # Nudge exact zeros off the level so no triangle collapses onto a grid corner.
    field[field == 0.0] = np.float32(1e-7)
    vertices, faces, _, _ = measure.marching_cubes(field, level=0.0, spacing=(spacing,) * 3)
    surface = TriangleMesh(vertices.astype(np.float64) + origin, faces.astype(np.int64))
    # Quadric-error edge collapses: fewer faces, marching-cubes slivers gone, still closed.
    vertices, faces, _, _ = igl.qslim(np.asfortranarray(surface.vertices),
                                      np.asfortranarray(surface.faces.astype(np.int32)), target_faces)
    mesh = TriangleMesh(vertices, faces)
    if not mesh.is_watertight():  # never seen; keep the full surface rather than a broken one
        mesh = surface
    if mesh.volume() < 0:
        mesh = TriangleMesh(mesh.vertices, mesh.faces[:, ::-1])
    return taubin_smooth(mesh)


def stored_mesh(name: str, parts, *sizes, build) -> TriangleMesh:
    """A reference mesh from the disk cache (:mod:`hairstudio.head.stored`), built when missing.

    Parameters
    ----------
    name : str
        The cache file's prefix.
    parts : list of Part
        The sculpture (part of the cache key).
    *sizes
        Everything else the mesh depends on (boxes, spacing, face count; part of the key).
    build : callable
        Returns the TriangleMesh.
    """
    key = stored.content_key(repr(parts), *sizes, library_versions())

    def arrays():
        mesh = build()
        return {"vertices": mesh.vertices, "faces": mesh.faces}

    found = stored.stored_arrays(name, key, arrays)
    return TriangleMesh(found["vertices"], found["faces"])


@functools.lru_cache(maxsize=1)
def _cached_reference_head() -> TriangleMesh:
    return stored_mesh("reference-head", _head_parts(), REFERENCE_SPACING, REFERENCE_FACES, _LOWER, _UPPER,
                       build=build_reference_head)


def reference_head_mesh() -> TriangleMesh:
    """The reference head, built once (kept in the user's cache folder) and loaded once per process.

    Returns
    -------
    TriangleMesh
        A fresh copy each call, so callers may modify it freely.
    """
    mesh = _cached_reference_head()
    return TriangleMesh(mesh.vertices.copy(), mesh.faces.copy())
