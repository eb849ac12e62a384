"""A head for hair to grow on: its closed mesh, its scalp, and distances to it."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.volume import Volume
from hairstudio.head import distance
from hairstudio.head.reference import CRANIUM_CENTRE, reference_head_mesh
from hairstudio.head.scalp import scalp_face_mask

#: Space kept around the head in signed-distance volumes, metres.
SDF_MARGIN = 0.04

#: Largest distance a user's scalp vertex may lie off the head surface, metres.
SCALP_TOLERANCE = 0.001


@dataclass(eq=False)
class HeadModel:
    """A head: its closed surface, the scalp where hair grows, and a name.

    Parameters
    ----------
    mesh : TriangleMesh
        Closed, watertight head surface, faces counter-clockwise seen from outside,
        world frame (metres, +y up, +z forward).
    scalp : TriangleMesh
        The part of the head surface hair grows from (its vertices lie on ``mesh``).
    name : str
        ``"reference"`` for the built-in head, else the file name.
    cranium_centre : (3,) float64, optional, metres
        Known centre of the cranium; when omitted, ``centre`` derives it from the scalp.
    """

    mesh: TriangleMesh
    scalp: TriangleMesh
    name: str
    cranium_centre: np.ndarray | None = None
    _volumes: dict = field(default_factory=dict, init=False, repr=False)

    @classmethod
    def reference(cls) -> "HeadModel":
        """The built-in reference head (built once per process, shared)."""
        return _reference_model()

    @classmethod
    def load(cls, head_path, scalp_path=None) -> "HeadModel":
        """A user's head from mesh files (OBJ or PLY).

        Parameters
        ----------
        head_path : str or os.PathLike
            Closed head mesh in the world frame, metres. Faces wound clockwise
            (negative volume) are flipped.
        scalp_path : str or os.PathLike, optional
            Mesh of the scalp, lying on the head surface; when omitted, the scalp
            is chosen by :func:`hairstudio.head.scalp.scalp_face_mask`.

        Raises
        ------
        InputError
            A file cannot be read, the head is not closed or not head-sized in
            metres, or the scalp is empty or off the head surface.
        """
        from hairstudio.io.mesh_files import read_mesh  # written alongside; import late

        mesh = _weld(read_mesh(head_path))
        _check_closed(mesh, head_path)
        size = float(np.ptp(mesh.vertices, axis=0).max())
        if not 0.08 <= size <= 1.5:
            raise InputError(head_path, f"head mesh is {size:g} units across; expected a head in metres"
                                        " (about 0.2 to 0.5)")
        if mesh.volume() < 0:
            mesh = TriangleMesh(mesh.vertices, mesh.faces[:, ::-1])
        if scalp_path is None:
            scalp = mesh.submesh(scalp_face_mask(mesh))
            if scalp.n_faces == 0:
                raise InputError(head_path, "no scalp found on the head mesh"
                                            " (is it upright, +y up, in metres?)")
        else:
            scalp = read_mesh(scalp_path)
            if scalp.n_faces == 0:
                raise InputError(scalp_path, "scalp mesh has no faces")
            # Bounded search: fast, and any vertex beyond the bound is off anyway (NaN).
            off = np.abs(distance.signed_distance(mesh, scalp.vertices, bound=0.01)[0])
            wrong = ~(off <= SCALP_TOLERANCE)
            if wrong.any():
                worst = "over 10" if np.isnan(off).any() else f"{np.nanmax(off) * 1000:.1f}"
                raise InputError(scalp_path, f"scalp is not on the head surface: {int(wrong.sum())}"
                                             f" vertices are further than {SCALP_TOLERANCE * 1000:g} mm"
                                             f" from it (up to {worst} mm)")
        return cls(mesh, scalp, name=os.path.basename(os.fspath(head_path)))

    @property
    def centre(self) -> np.ndarray:
        """(3,) float64 cranium centre, metres.

        The reference head's is :data:`hairstudio.head.reference.CRANIUM_CENTRE`;
        a user head's is the middle of its scalp's bounding box.
        """
        if self.cranium_centre is not None:
            return np.array(self.cranium_centre, dtype=np.float64)
        # On the reference head this lands within a few millimetres of CRANIUM_CENTRE.
        lower, upper = self.scalp.bounds()
        return 0.5 * (lower + upper)

    def signed_distance(self, points, bound: float = np.inf) -> np.ndarray:
        """Exact signed distance to the head surface.

        Parameters
        ----------
        points : (N, 3) float, metres
        bound : float, default: inf
            Distances beyond ``bound`` (metres) come back as NaN, found much faster.

        Returns
        -------
        (N,) float64, metres
            Negative inside the head.

        Notes
        -----
        libigl AABB queries: a few microseconds per point near the surface, far
        slower deep inside (where the whole cranium is almost equally far).
        """
        return distance.signed_distance(self.mesh, points, bound)[0]

    def signed_distance_volume(self, spacing: float = 0.002) -> Volume:
        """The signed distance to the head on a grid around it (cached per spacing).

        Parameters
        ----------
        spacing : float, default: 0.002
            Voxel edge, metres.

        Returns
        -------
        Volume
            ``values`` (NX, NY, NZ) float32, metres, negative inside; covers the
            head's bounding box plus :data:`SDF_MARGIN`. Shared: do not modify.
        """
        key = round(float(spacing), 9)
        if key not in self._volumes:
            self._volumes[key] = distance.signed_distance_volume(self.mesh, key, SDF_MARGIN)
        return self._volumes[key]


def _weld(mesh: TriangleMesh) -> TriangleMesh:
    """Merge vertices at the same position (within 10 nm), as files split them at UV seams."""
    key = np.round(mesh.vertices / 1e-8).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    if len(first) == mesh.n_vertices:
        return mesh
    faces = inverse.ravel()[mesh.faces]
    # Faces that collapse to an edge or a point once merged carry no surface.
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    return TriangleMesh(mesh.vertices[first], faces[keep])


def _check_closed(mesh: TriangleMesh, path) -> None:
    """Raise InputError naming ``path`` unless the mesh is a closed, consistently wound surface."""
    if mesh.n_faces == 0:
        raise InputError(path, "head mesh has no faces")
    if mesh.is_watertight():
        return
    pairs = np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]])
    _, uses = np.unique(np.sort(pairs, axis=1), axis=0, return_counts=True)
    boundary, shared = int((uses == 1).sum()), int((uses > 2).sum())
    if boundary:
        raise InputError(path, f"head mesh is not closed ({boundary} boundary edges)")
    if shared:
        raise InputError(path, f"head mesh is not a simple closed surface ({shared} edges shared by"
                               " more than two faces)")
    raise InputError(path, "head mesh faces are not consistently oriented (some are wound the other way)")


@functools.lru_cache(maxsize=1)
def _reference_model() -> HeadModel:
    mesh = reference_head_mesh()
    return HeadModel(mesh, mesh.submesh(scalp_face_mask(mesh)), name="reference",
                     cranium_centre=CRANIUM_CENTRE.copy())
