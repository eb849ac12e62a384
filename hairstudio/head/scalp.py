"""The scalp: the part of a head mesh where hair grows.

The region is defined by a hairline height that varies smoothly with the angle
around the head's vertical axis (high on the forehead, lower at the temples and
sideburns, lowest at the nape), minus a zone around each ear. Heights and
offsets are measured from the head's own crown and axis, so a user head in the
world frame (upright, +z forward, adult size) gets a sensible scalp too.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.interpolate import PchipInterpolator
from scipy.sparse import csgraph

from hairstudio.core.mesh import TriangleMesh

# Hairline height below the crown, metres, against the angle around the vertical
# axis in degrees (0 = front midline, 90 = over the ear, 180 = back midline).
# For the reference head (crown at y = 0.12): 0.065 at the forehead, receding at
# the temples, down the sideburns to ear level, over the ear, then to y = -0.06
# at the nape.
_HAIRLINE_ANGLE = np.array([0.0, 20.0, 40.0, 55.0, 66.0, 76.0, 84.0, 100.0, 118.0, 145.0, 180.0])
_HAIRLINE_DEPTH = np.array([0.055, 0.057, 0.064, 0.076, 0.088, 0.104, 0.122, 0.125, 0.142, 0.172, 0.180])
_hairline_depth = PchipInterpolator(_HAIRLINE_ANGLE, _HAIRLINE_DEPTH)

# Ear zone in the reference head's frame: centre relative to (axis x, crown y, axis z),
# semi-axes, and tilt, all matching the ears in hairstudio.head.reference.
_EAR_OFFSET = np.array([0.075, -0.12, -0.002])
_EAR_ZONE_RADII = np.array([0.026, 0.038, 0.026])
_EAR_TILT_DEGREES = -15.0

# Reference cranium half-width (x) and half-depth (z), metres, for scaling to other heads.
_REFERENCE_HALF_WIDTH = 0.075
_REFERENCE_HALF_DEPTH = 0.095


def _head_frame(mesh: TriangleMesh):
    """The crown height, vertical axis position and horizontal scale of a head.

    Returns
    -------
    crown_y : float, metres
    axis_xz : (2,) float64, metres
        Centre of the cranium's horizontal extent.
    scale_xz : (2,) float64
        Cranium half-width and half-depth relative to the reference head.
    """
    vertices = mesh.vertices
    crown_y = float(vertices[:, 1].max())
    # The cranium well above the ears and nose: its extent sets the axis and scale.
    cranium = vertices[vertices[:, 1] > crown_y - 0.08]
    low, high = cranium[:, [0, 2]].min(axis=0), cranium[:, [0, 2]].max(axis=0)
    axis_xz = 0.5 * (low + high)
    scale_xz = 0.5 * (high - low) / np.array([_REFERENCE_HALF_WIDTH, _REFERENCE_HALF_DEPTH])
    return crown_y, axis_xz, scale_xz


def hairline_height(angle_degrees, crown_y: float = 0.12) -> np.ndarray:
    """Height of the hairline, metres, at angles around the vertical axis.

    Parameters
    ----------
    angle_degrees : (N,) float
        ``atan2(x, z)`` around the head's axis, degrees; 0 is the front, the sign
        (left or right) is ignored.
    crown_y : float
        Height of the top of the head, metres.

    Returns
    -------
    (N,) float64, metres
    """
    angle = np.clip(np.abs(np.asarray(angle_degrees, dtype=np.float64)), 0.0, 180.0)
    return crown_y - _hairline_depth(angle)


def _in_ear_zone(points, crown_y, axis_xz, scale_xz) -> np.ndarray:
    """(N,) bool: points inside the ellipsoidal zone around either ear."""
    tilt = np.radians(_EAR_TILT_DEGREES)
    inside = np.zeros(len(points), dtype=bool)
    for side in (+1.0, -1.0):
        centre = np.array([axis_xz[0] + side * _EAR_OFFSET[0] * scale_xz[0], crown_y + _EAR_OFFSET[1],
                           axis_xz[1] + _EAR_OFFSET[2] * scale_xz[1]])
        d = points - centre
        # Undo the ear's backward tilt about x.
        up = np.cos(tilt) * d[:, 1] + np.sin(tilt) * d[:, 2]
        forward = -np.sin(tilt) * d[:, 1] + np.cos(tilt) * d[:, 2]
        inside |= ((d[:, 0] / _EAR_ZONE_RADII[0]) ** 2 + (up / _EAR_ZONE_RADII[1]) ** 2
                   + (forward / _EAR_ZONE_RADII[2]) ** 2) < 1.0
    return inside


def _largest_component(mesh: TriangleMesh, face_mask: np.ndarray) -> np.ndarray:
    """The faces of ``face_mask`` in its largest edge-connected component."""
    faces = np.flatnonzero(face_mask)
    if len(faces) == 0:
        return face_mask
    labels = face_components(mesh.submesh(face_mask))
    largest = np.argmax(np.bincount(labels))
    result = np.zeros_like(face_mask)
    result[faces[labels == largest]] = True
    return result


def face_components(mesh: TriangleMesh) -> np.ndarray:
    """(F,) int64 label of each face's edge-connected component, labels from 0."""
    corners = mesh.faces
    edges = np.sort(np.concatenate([corners[:, [0, 1]], corners[:, [1, 2]], corners[:, [2, 0]]]), axis=1)
    face_of_edge = np.tile(np.arange(mesh.n_faces), 3)
    _, edge_id = np.unique(edges, axis=0, return_inverse=True)
    edge_id = edge_id.ravel()
    # Faces sharing an edge are joined through a node standing for that edge.
    n_edges = int(edge_id.max()) + 1 if len(edge_id) else 0
    graph = sparse.coo_matrix((np.ones(len(edge_id)), (face_of_edge, mesh.n_faces + edge_id)),
                              shape=(mesh.n_faces + n_edges,) * 2)
    _, labels = csgraph.connected_components(graph, directed=False)
    return labels[:mesh.n_faces].astype(np.int64)


def scalp_face_mask(head_mesh: TriangleMesh) -> np.ndarray:
    """The head faces where hair grows.

    A face is scalp when its centroid lies above the hairline height for its
    angle around the head's vertical axis and outside the zones around the ears;
    only the largest connected piece is kept, so the scalp is one region.

    Parameters
    ----------
    head_mesh : TriangleMesh
        A head in the world frame (+y up, +z forward, metres).

    Returns
    -------
    (F,) bool
    """
    crown_y, axis_xz, scale_xz = _head_frame(head_mesh)
    centroids = head_mesh.vertices[head_mesh.faces].mean(axis=1)
    # Angles in the reference head's proportions, so a wider head keeps its hairline shape.
    angle = np.degrees(np.arctan2((centroids[:, 0] - axis_xz[0]) / scale_xz[0],
                                  (centroids[:, 2] - axis_xz[1]) / scale_xz[1]))
    mask = centroids[:, 1] > hairline_height(angle, crown_y)
    mask &= ~_in_ear_zone(centroids, crown_y, axis_xz, scale_xz)
    return _largest_component(head_mesh, mask)


def scalp_mesh(head_mesh: TriangleMesh) -> TriangleMesh:
    """The scalp of a head as its own mesh (``head_mesh.submesh(scalp_face_mask(...))``)."""
    return head_mesh.submesh(scalp_face_mask(head_mesh))
