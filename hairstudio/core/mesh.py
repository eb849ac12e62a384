"""Triangle meshes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(eq=False)
class TriangleMesh:
    """A triangle mesh, optionally with a UV atlas.

    Parameters
    ----------
    vertices : (V, 3) float64, metres
    faces : (F, 3) int64
        Vertex indices, counter-clockwise seen from outside.
    uv : (U, 2) float32, optional
        Texture coordinates in [0, 1], ``v`` up.
    uv_faces : (F, 3) int64, optional
        Indices into ``uv`` for each face corner (a UV atlas splits vertices at seams).
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None
    uv_faces: np.ndarray | None = None

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64).reshape(-1, 3)
        if self.uv is not None:
            self.uv = np.ascontiguousarray(self.uv, dtype=np.float32).reshape(-1, 2)
            self.uv_faces = np.ascontiguousarray(self.uv_faces, dtype=np.int64).reshape(-1, 3)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def face_normals(self, normalize: bool = True) -> np.ndarray:
        """(F, 3) float64 face normals (unit, or twice the area when not normalised)."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        normals = np.cross(b - a, c - a)
        if normalize:
            length = np.linalg.norm(normals, axis=1, keepdims=True)
            normals = normals / np.maximum(length, 1e-30)
        return normals

    def face_areas(self) -> np.ndarray:
        """(F,) float64 face areas, square metres."""
        return 0.5 * np.linalg.norm(self.face_normals(normalize=False), axis=1)

    def vertex_normals(self) -> np.ndarray:
        """(V, 3) float64 unit vertex normals, area-weighted from the faces."""
        weighted = self.face_normals(normalize=False)
        # Each face's normal added to its three corners, first corners first: the additions
        # np.add.at makes, in its order, at a fraction of its cost.
        corners = self.faces.T.reshape(-1)
        normals = np.stack([np.bincount(corners, weights=np.tile(weighted[:, axis], 3),
                                        minlength=self.n_vertices) for axis in range(3)], axis=1)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        return normals / np.maximum(length, 1e-30)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(lower (3,), upper (3,))``, metres."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def edges(self) -> np.ndarray:
        """(E, 2) int64 unique undirected edges, smaller index first."""
        pairs = np.concatenate([self.faces[:, [0, 1]], self.faces[:, [1, 2]], self.faces[:, [2, 0]]])
        return np.unique(np.sort(pairs, axis=1), axis=0)

    def is_watertight(self) -> bool:
        """True when every edge is shared by exactly two faces with opposite orientation."""
        directed = np.concatenate([self.faces[:, [0, 1]], self.faces[:, [1, 2]], self.faces[:, [2, 0]]])
        n = max(self.n_vertices, 1)
        forward = directed[:, 0] * n + directed[:, 1]
        backward = directed[:, 1] * n + directed[:, 0]
        if len(np.unique(forward)) != len(forward):
            return False
        return bool(np.isin(forward, backward).all())

    def volume(self) -> float:
        """Enclosed volume, cubic metres (meaningful for closed meshes)."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def submesh(self, face_mask) -> "TriangleMesh":
        """The faces where ``face_mask`` is true, with unused vertices dropped."""
        faces = self.faces[np.asarray(face_mask, dtype=bool)]
        used, inverse = np.unique(faces, return_inverse=True)
        return TriangleMesh(self.vertices[used], inverse.reshape(-1, 3))

    def sample_surface(self, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Points uniformly distributed by area over the surface.

        Parameters
        ----------
        count : int
        rng : numpy.random.Generator

        Returns
        -------
        points : (count, 3) float64, metres
        face_index : (count,) int64
        """
        areas = self.face_areas()
        face_index = rng.choice(self.n_faces, size=count, p=areas / areas.sum())
        r1, r2 = rng.random(count), rng.random(count)
        s = np.sqrt(r1)
        w0, w1, w2 = 1.0 - s, s * (1.0 - r2), s * r2
        f = self.faces[face_index]
        points = (w0[:, None] * self.vertices[f[:, 0]] + w1[:, None] * self.vertices[f[:, 1]]
                  + w2[:, None] * self.vertices[f[:, 2]])
        return points, face_index
