"""A head for hair to grow on: its closed mesh, its scalp, the body below it, and distances to them."""

from __future__ import annotations

import atexit
import functools
import os
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.volume import Volume
from hairstudio.head import distance, stored
from hairstudio.head.body import reference_body_mesh
from hairstudio.head.reference import CRANIUM_CENTRE, reference_head_mesh
from hairstudio.head.scalp import scalp_face_mask

#: Space kept around the head in signed-distance volumes, metres.
SDF_MARGIN = 0.04

#: Largest total size of the images :meth:`HeadModel.kept_view` keeps, bytes
#: (16 views of 1,000 x 1,000 pixels).
DEPTH_CACHE_BYTES = 64 * 2**20
#: Guards every head's kept views (:meth:`HeadModel.kept_view`) across threads.
_KEPT_VIEWS_LOCK = threading.Lock()

#: Above this many points, a bounded distance query uses libigl's own search (see
#: :meth:`HeadModel.nearest_surface`).
BOUNDED_SEARCH_POINTS = 20_000

#: Largest distance a user's scalp vertex may lie off the head surface, metres.
SCALP_TOLERANCE = 0.001

#: Joins the disk cache's key of the reference's distance volumes; bump it when
#: :mod:`hairstudio.head.distance` changes what it computes.
DISTANCE_VERSION = 2


#: Heads holding libigl search trees; they are dropped at exit, before nanobind's check for
#: objects still alive (which would report the shared reference head's trees as leaks).
_HEADS_WITH_TREES: "weakref.WeakSet[HeadModel]" = weakref.WeakSet()


@atexit.register
def _drop_trees() -> None:
    for head in list(_HEADS_WITH_TREES):
        head._distances.clear()


@dataclass(eq=False)
class HeadModel:
    """A head: its closed surface, the scalp where hair grows, the body below it, and a name.

    The head and the body are both colliders (strands stay outside them:
    :meth:`signed_distance`, :meth:`signed_distance_volume`) and occluders (what they hide
    of the hair a photo cannot show: :attr:`occluder`).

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
    body : TriangleMesh, optional
        Closed surface of the neck, shoulders, chest and back, same frame; it may overlap
        the head (its neck goes up into the head's). None: a head alone.
    """

    mesh: TriangleMesh
    scalp: TriangleMesh
    name: str
    cranium_centre: np.ndarray | None = None
    body: TriangleMesh | None = None
    _volumes: dict = field(default_factory=dict, init=False, repr=False)
    _distances: dict = field(default_factory=dict, init=False, repr=False)
    _depths: OrderedDict = field(default_factory=OrderedDict, init=False, repr=False)
    _occluder: TriangleMesh | None = field(default=None, init=False, repr=False)
    _stored: bool = field(default=False, init=False, repr=False)

    @classmethod
    def reference(cls, body: bool = True) -> "HeadModel":
        """The built-in reference head (built once per process, shared).

        Parameters
        ----------
        body : bool, default: True
            With the reference bust (:mod:`hairstudio.head.body`); False gives the head
            alone, as the hairstyle database and the bundled sample were grown on it.
        """
        return _reference_model(bool(body))

    def without_body(self) -> "HeadModel":
        """This head with no body (the reference's is shared, like :meth:`reference`)."""
        if self.body is None:
            return self
        if self._stored:
            return _reference_model(False)
        return HeadModel(self.mesh, self.scalp, self.name, self.cranium_centre)

    def with_body(self, body: TriangleMesh | None) -> "HeadModel":
        """This head on another body (None: no body)."""
        if body is None:
            return self.without_body()
        return HeadModel(self.mesh, self.scalp, self.name, self.cranium_centre, body)

    @property
    def occluder(self) -> TriangleMesh:
        """The head and the body as one mesh, for drawing and for what they hide.

        Two closed surfaces that may overlap (not a closed surface when there is a body):
        right for depth, masks and shading, not for inside tests (use
        :meth:`signed_distance`). Shared: do not modify.
        """
        if self.body is None:
            return self.mesh
        if self._occluder is None:
            self._occluder = TriangleMesh(np.vstack([self.mesh.vertices, self.body.vertices]),
                                          np.vstack([self.mesh.faces, self.body.faces + self.mesh.n_vertices]))
        return self._occluder

    def __getstate__(self) -> dict:
        # The search trees are libigl objects that do not pickle, and the depths are cheap
        # to render again: a head sent to another process (the window's engine, a batch
        # worker) leaves both behind.
        state = dict(self.__dict__)
        state["_distances"], state["_depths"] = {}, OrderedDict()
        return state

    def kept_view(self, key, make: Callable[[], np.ndarray]) -> np.ndarray:
        """An image of the head kept for later callers: ``make()`` the first time a
        ``key`` is asked, read-only, up to :data:`DEPTH_CACHE_BYTES` of the last ones kept.

        For what many stages render of the head in the same views (its depth:
        :func:`hairstudio.stages.inputs.projection.occluder_depth`); the renderer lives
        above this layer, so the caller makes it.
        """
        # Views drawn side by side (the synthesis, the report) share the cache: its
        # changes are made under a lock, the drawing outside it.
        with _KEPT_VIEWS_LOCK:
            image = self._depths.get(key)
            if image is not None:
                self._depths.move_to_end(key)
                return image
        image = make()
        image.setflags(write=False)
        with _KEPT_VIEWS_LOCK:
            self._depths[key] = image
            while len(self._depths) > 1 and sum(d.nbytes for d in self._depths.values()) > DEPTH_CACHE_BYTES:
                self._depths.popitem(last=False)
        return image

    @classmethod
    def load(cls, head_path, scalp_path=None, body_path=None) -> "HeadModel":
        """A user's head from mesh files (OBJ or PLY).

        Parameters
        ----------
        head_path : str or os.PathLike
            Closed head mesh in the world frame, metres. Faces wound clockwise
            (negative volume) are flipped.
        scalp_path : str or os.PathLike, optional
            Mesh of the scalp, lying on the head surface; when omitted, the scalp
            is chosen by :func:`hairstudio.head.scalp.scalp_face_mask`.
        body_path : str or os.PathLike, optional
            The body below the head (:func:`load_body`); when omitted, the head has none.

        Raises
        ------
        InputError
            A file cannot be read, the head is not closed or not head-sized in
            metres, the scalp is empty or off the head surface, or the body is bad.
        """
        from hairstudio.io.mesh_files import read_mesh  # written alongside; import late

        body = None if body_path is None else load_body(body_path)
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
        return cls(mesh, scalp, name=os.path.basename(os.fspath(head_path)), body=body)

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
        """Exact signed distance to the head and the body (the nearer of the two).

        Parameters
        ----------
        points : (N, 3) float, metres
        bound : float, default: inf
            Distances beyond ``bound`` (metres) come back as NaN, found much faster.

        Returns
        -------
        (N,) float64, metres
            Negative inside the head or the body.

        Notes
        -----
        libigl AABB queries: a few microseconds per point near the surface, far
        slower deep inside (where the whole cranium is almost equally far).
        """
        return self.nearest_surface(points, bound)[0]

    def nearest_surface(self, points, bound: float = np.inf):
        """Exact signed distance to the head and the body, and the closest surface point.

        Parameters
        ----------
        points : (N, 3) float, metres
        bound : float, default: inf
            Distances beyond ``bound`` (metres) come back as NaN (closest points too).

        Returns
        -------
        distance : (N,) float64, metres
            Negative inside the head or the body: the head's or the body's, whichever is
            less (the union's distance outside both).
        closest : (N, 3) float64, metres
            The closest point on the surface that distance is to.
        """
        # Many points with a bound, most of them far: libigl's bounded search stops early
        # for those, which pays for building its tree anew.
        fresh_tree = np.isfinite(bound) and len(points) > BOUNDED_SEARCH_POINTS

        def query(part, mesh):
            if fresh_tree:
                return distance.signed_distance(mesh, points, bound)
            return self._distance(part)(points, bound)

        result, closest = query("head", self.mesh)
        if self.body is not None:
            body, body_closest = query("body", self.body)
        if self.body is not None:
            nearer = np.isnan(result) | (body < result)
            result = np.where(nearer, body, result)
            closest = np.where(nearer[:, None], body_closest, closest)
        return result, closest

    def nearest_on_head(self, points, bound: float = np.inf):
        """:meth:`nearest_surface` of the head alone, not the body: signed distance and
        closest point, by the head's kept search tree.

        For the hairstyle database, whose strands keep off the head: a new tree per call
        (libigl's ``signed_distance``) was a sixth of a model's growth. Within ``bound``
        the same distances and closest points as that call (the sign by
        :class:`~hairstudio.head.distance.MeshDistance`'s pseudonormal test); the
        database grown either way is the same bit for bit.
        """
        return self._distance("head")(points, bound)

    def _distance(self, part: str) -> distance.MeshDistance:
        """The head's or the body's distance query, its search tree built on first use."""
        if part not in self._distances:
            self._distances[part] = distance.MeshDistance(self.mesh if part == "head" else self.body)
            _HEADS_WITH_TREES.add(self)
        return self._distances[part]

    def signed_distance_volume(self, spacing: float = 0.002) -> Volume:
        """The signed distance to the head and the body on a grid (cached per spacing).

        Parameters
        ----------
        spacing : float, default: 0.002
            Voxel edge, metres.

        Returns
        -------
        Volume
            ``values`` (NX, NY, NZ) float32, metres, negative inside the head or the
            body; covers their bounding boxes plus :data:`SDF_MARGIN` (see
            :func:`hairstudio.head.distance.union_signed_distance_volume`). The reference's
            are kept in the user's cache folder (:mod:`hairstudio.head.stored`). Shared: do
            not modify.

        Notes
        -----
        At 2 mm the reference head alone is 127 x 227 x 152 voxels (17 MB), with its bust
        265 x 328 x 172 (60 MB).
        """
        key = round(float(spacing), 9)
        if key not in self._volumes:
            meshes = [self.mesh] if self.body is None else [self.mesh, self.body]
            if self._stored:
                self._volumes[key] = _stored_volume(meshes, key)
            else:
                self._volumes[key] = distance.union_signed_distance_volume(meshes, key, SDF_MARGIN)
        return self._volumes[key]


def load_body(path) -> TriangleMesh:
    """A user's body mesh (neck, shoulders, chest, back) from an OBJ or PLY file.

    Parameters
    ----------
    path : str or os.PathLike
        Closed mesh in the world frame of the head, metres. Faces wound clockwise are
        flipped.

    Returns
    -------
    TriangleMesh

    Raises
    ------
    InputError
        The file cannot be read, or the mesh is not closed or not body-sized in metres.
    """
    from hairstudio.io.mesh_files import read_mesh  # written alongside; import late

    mesh = _weld(read_mesh(path))
    _check_closed(mesh, path, what="body")
    size = float(np.ptp(mesh.vertices, axis=0).max())
    if not 0.1 <= size <= 2.5:
        raise InputError(path, f"body mesh is {size:g} units across; expected a bust in metres"
                               " (about 0.3 to 0.6)")
    if mesh.volume() < 0:
        mesh = TriangleMesh(mesh.vertices, mesh.faces[:, ::-1])
    return mesh


def _stored_volume(meshes, spacing: float) -> Volume:
    """:func:`~hairstudio.head.distance.union_signed_distance_volume` through the disk cache."""
    parts = [DISTANCE_VERSION, spacing, SDF_MARGIN, stored.library_versions()]
    for mesh in meshes:
        parts += [mesh.vertices, mesh.faces]

    def build():
        volume = distance.union_signed_distance_volume(meshes, spacing, SDF_MARGIN)
        return {"values": volume.values, "origin": volume.origin, "spacing": np.float64(volume.spacing)}

    arrays = stored.stored_arrays("distance", stored.content_key(*parts), build)
    return Volume(arrays["values"], arrays["origin"], float(arrays["spacing"]))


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


def _check_closed(mesh: TriangleMesh, path, what: str = "head") -> None:
    """Raise InputError naming ``path`` unless the mesh is a closed, consistently wound surface."""
    if mesh.n_faces == 0:
        raise InputError(path, f"{what} mesh has no faces")
    if mesh.is_watertight():
        return
    pairs = np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]])
    _, uses = np.unique(np.sort(pairs, axis=1), axis=0, return_counts=True)
    boundary, shared = int((uses == 1).sum()), int((uses > 2).sum())
    if boundary:
        raise InputError(path, f"{what} mesh is not closed ({boundary} boundary edges)")
    if shared:
        raise InputError(path, f"{what} mesh is not a simple closed surface ({shared} edges shared by"
                               " more than two faces)")
    raise InputError(path, f"{what} mesh faces are not consistently oriented (some are wound the other way)")


@functools.lru_cache(maxsize=2)
def _reference_model(body: bool) -> HeadModel:
    mesh = reference_head_mesh()
    model = HeadModel(mesh, mesh.submesh(scalp_face_mask(mesh)), name="reference",
                      cranium_centre=CRANIUM_CENTRE.copy(), body=reference_body_mesh() if body else None)
    model._stored = True
    return model
