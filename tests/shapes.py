"""Closed test meshes shared by the test modules (importable as ``shapes``: pytest puts
this folder on ``sys.path`` for its conftest)."""

import numpy as np

from hairstudio.core.mesh import TriangleMesh


def box_mesh(lower, upper) -> TriangleMesh:
    """A closed axis-aligned box, 12 triangles counter-clockwise seen from outside."""
    lo, hi = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    # Corner i has x = hi if bit 0, y = hi if bit 1, z = hi if bit 2.
    vertices = np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1],
                          hi[2] if i & 4 else lo[2]] for i in range(8)])
    faces = np.array([[0, 2, 1], [1, 2, 3],   # z = lo, normal -z
                      [4, 5, 6], [5, 7, 6],   # z = hi, normal +z
                      [0, 1, 4], [1, 5, 4],   # y = lo, normal -y
                      [2, 6, 3], [3, 6, 7],   # y = hi, normal +y
                      [0, 4, 2], [2, 4, 6],   # x = lo, normal -x
                      [1, 3, 5], [3, 7, 5]])  # x = hi, normal +x
    return TriangleMesh(vertices, faces)


def icosphere(radius: float, subdivisions: int = 3, centre=(0.0, 0.0, 0.0)) -> TriangleMesh:
    """A closed, outward-facing sphere mesh: a subdivided icosahedron (20 * 4**n faces)."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    corners = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
               [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    faces = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
             [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
             [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    vertices = [np.array(c, dtype=np.float64) / np.linalg.norm(c) for c in corners]
    for _ in range(subdivisions):
        middle = {}

        def midpoint(a, b):
            key = (min(a, b), max(a, b))
            if key not in middle:
                m = vertices[a] + vertices[b]
                vertices.append(m / np.linalg.norm(m))
                middle[key] = len(vertices) - 1
            return middle[key]

        finer = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            finer += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = finer
    return TriangleMesh(np.array(vertices) * radius + np.asarray(centre, dtype=np.float64),
                        np.array(faces))
