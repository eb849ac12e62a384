"""The hair volume of a strand model: voxels on a world-aligned lattice, packed for storage.

A model's occupancy is a 0/1 grid of :data:`OCCUPANCY_SPACING` voxels over its own bounding
box plus :data:`OCCUPANCY_MARGIN` voxels. Voxel centres lie on one lattice shared by every
model (whole multiples of the spacing in the world frame), so two models' grids line up
voxel for voxel and comparing them needs no resampling.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage

from hairstudio.core.strands import Strands
from hairstudio.core.volume import Volume

#: Voxel edge of the stored hair volumes, metres.
OCCUPANCY_SPACING = 0.004
#: Empty voxels kept around the hair's bounding box.
OCCUPANCY_MARGIN = 2
#: Gaps between strands narrower than about twice this many voxels are closed.
CLOSING_RADIUS = 2


def lattice_grid(lower, upper, spacing: float = OCCUPANCY_SPACING,
                 margin: int = OCCUPANCY_MARGIN) -> tuple[np.ndarray, tuple[int, int, int]]:
    """The world-aligned grid covering a box plus a margin.

    Parameters
    ----------
    lower, upper : (3,) float, metres
    spacing : float
        Voxel edge, metres.
    margin : int
        Voxels added on every side.

    Returns
    -------
    origin : (3,) float64, metres
        Centre of voxel (0, 0, 0), a whole multiple of ``spacing``.
    shape : (3,) tuple of int
    """
    first = np.floor(np.asarray(lower, np.float64) / spacing + 0.5).astype(np.int64) - margin
    last = np.floor(np.asarray(upper, np.float64) / spacing + 0.5).astype(np.int64) + margin
    return first * spacing, tuple(int(n) for n in last - first + 1)


@njit(cache=True)
def _mark_point(x, y, z, origin, spacing, shape, out):
    i = int(np.floor((x - origin[0]) / spacing + 0.5))
    j = int(np.floor((y - origin[1]) / spacing + 0.5))
    k = int(np.floor((z - origin[2]) / spacing + 0.5))
    if 0 <= i < shape[0] and 0 <= j < shape[1] and 0 <= k < shape[2]:
        out[i, j, k] = 1


@njit(cache=True)
def _mark_segments(points, offsets, origin, spacing, shape, out):
    # Walk each segment in sub-steps of at most a third of a voxel, marking every voxel hit.
    for s in range(len(offsets) - 1):
        start, stop = offsets[s], offsets[s + 1]
        if stop - start == 1:
            _mark_point(points[start, 0], points[start, 1], points[start, 2], origin, spacing,
                        shape, out)
        for p in range(start, stop - 1):
            dx = points[p + 1, 0] - points[p, 0]
            dy = points[p + 1, 1] - points[p, 1]
            dz = points[p + 1, 2] - points[p, 2]
            pieces = max(1, int(np.ceil(np.sqrt(dx * dx + dy * dy + dz * dz) / (spacing / 3.0))))
            for k in range(pieces + 1):
                t = k / pieces
                _mark_point(points[p, 0] + t * dx, points[p, 1] + t * dy, points[p, 2] + t * dz,
                            origin, spacing, shape, out)


def mark_strand_voxels(strands: Strands, origin, spacing: float, shape) -> np.ndarray:
    """(NX, NY, NZ) bool: the voxels any strand segment passes through.

    Parameters
    ----------
    strands : Strands
    origin : (3,) float, metres
        Centre of voxel (0, 0, 0).
    spacing : float
        Voxel edge, metres.
    shape : (3,) int
    """
    out = np.zeros(tuple(shape), np.uint8)
    _mark_segments(strands.points.astype(np.float64), strands.offsets,
                   np.asarray(origin, np.float64), float(spacing), np.asarray(shape, np.int64), out)
    return out.astype(bool)


def ball_offsets(radius: int) -> np.ndarray:
    """(K, 3) int64 voxel offsets of a digital ball (``|d|^2 <= radius^2 + 1``)."""
    r = np.arange(-radius, radius + 1)
    grid = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid[(grid ** 2).sum(axis=1) <= radius ** 2 + 1].astype(np.int64)


@njit(cache=True)
def _dilate(mask, offsets, out):
    nx, ny, nz = mask.shape
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if mask[i, j, k]:
                    for o in range(len(offsets)):
                        a, b, c = i + offsets[o, 0], j + offsets[o, 1], k + offsets[o, 2]
                        if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz:
                            out[a, b, c] = True


@njit(cache=True)
def _erode(mask, offsets, out):
    # Outside the grid counts as empty.
    nx, ny, nz = mask.shape
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if mask[i, j, k]:
                    keep = True
                    for o in range(len(offsets)):
                        a, b, c = i + offsets[o, 0], j + offsets[o, 1], k + offsets[o, 2]
                        if not (0 <= a < nx and 0 <= b < ny and 0 <= c < nz and mask[a, b, c]):
                            keep = False
                            break
                    out[i, j, k] = keep


def dilate(mask: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(NX, NY, NZ) bool: ``mask`` dilated by the structuring element ``offsets`` (K, 3) int."""
    out = np.zeros_like(mask, dtype=np.bool_)
    _dilate(np.ascontiguousarray(mask, dtype=np.bool_), offsets, out)
    return out


def erode(mask: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(NX, NY, NZ) bool: ``mask`` eroded by the symmetric structuring element ``offsets``."""
    out = np.zeros_like(mask, dtype=np.bool_)
    _erode(np.ascontiguousarray(mask, dtype=np.bool_), offsets, out)
    return out


def fill_enclosed(mask: np.ndarray) -> np.ndarray:
    """(NX, NY, NZ) bool: ``mask`` plus every empty region not 6-connected to the grid's border."""
    labels, _ = ndimage.label(~mask)
    border = np.unique(np.concatenate([labels[[0, -1]].ravel(), labels[:, [0, -1]].ravel(),
                                       labels[:, :, [0, -1]].ravel()]))
    outside = np.isin(labels, border[border > 0])
    return ~outside


@dataclass(eq=False)
class HeadOnLattice:
    """A head's signed distance at the voxel centres of the world-aligned lattice.

    Parameters
    ----------
    first : (3,) int64
        Lattice index (world position / spacing) of ``depth[0, 0, 0]``.
    depth : (NX, NY, NZ) float32, metres
        Signed distance to the head, negative inside.
    spacing : float
        Lattice spacing, metres.
    """

    first: np.ndarray
    depth: np.ndarray
    spacing: float

    def crop(self, origin, shape) -> np.ndarray:
        """The signed distance, (shape) float32, on the lattice-aligned grid at ``origin``.

        Voxels beyond the head's distance grid get +1 (far outside).
        """
        first = np.floor(np.asarray(origin) / self.spacing + 0.5).astype(np.int64)
        out = np.ones(tuple(shape), np.float32)
        lo = np.maximum(first, self.first)
        hi = np.minimum(first + np.asarray(shape), self.first + np.asarray(self.depth.shape))
        if np.all(hi > lo):
            target = tuple(slice(a, b) for a, b in zip(lo - first, hi - first))
            source = tuple(slice(a, b) for a, b in zip(lo - self.first, hi - self.first))
            out[target] = self.depth[source]
        return out


@functools.lru_cache(maxsize=4)
def head_on_lattice(head, spacing: float = OCCUPANCY_SPACING) -> HeadOnLattice:
    """The head's signed distance sampled once on the lattice around it (cached per head)."""
    distance = head.signed_distance_volume()
    origin, shape = lattice_grid(distance.origin, distance.upper, spacing, margin=0)
    grid = Volume(np.zeros(shape, np.float32), origin, spacing)
    depth = distance.sample(grid.grid_points(), fill=1.0).reshape(shape).astype(np.float32)
    return HeadOnLattice(np.floor(origin / spacing + 0.5).astype(np.int64), depth, float(spacing))


def hair_occupancy(strands: Strands, head, spacing: float = OCCUPANCY_SPACING) -> Volume:
    """The solid hair volume of a strand model, minus the head.

    The voxels the strands pass through, closed with a ball of :data:`CLOSING_RADIUS` voxels
    (together with the head, so the gap between the scalp and the hair fills too, but only
    near hair) and with enclosed holes filled, minus the voxels whose centre is inside the
    head; the voxels a strand passes through stay unless their centre lies more than half a
    voxel inside the head (hair lying on the scalp keeps the voxels it shares with the skin,
    a voxel that is mostly head is never hair).

    Parameters
    ----------
    strands : Strands
        Points (M, 3) float32, metres; a dense set (a couple of thousand strands).
    head : HeadModel
    spacing : float
        Voxel edge, metres.

    Returns
    -------
    Volume
        ``values`` (NX, NY, NZ) float32, 1 in the hair, on the world-aligned lattice over the
        strands' bounding box plus :data:`OCCUPANCY_MARGIN` voxels.
    """
    ball = ball_offsets(CLOSING_RADIUS)
    # A wider working grid, so the closing's dilation never reaches the border.
    trim = CLOSING_RADIUS + 1
    origin, shape = lattice_grid(strands.points.min(axis=0), strands.points.max(axis=0), spacing,
                                 OCCUPANCY_MARGIN + trim)
    marked = mark_strand_voxels(strands, origin, spacing, shape)
    head_depth = head_on_lattice(head, spacing).crop(origin, shape)
    head_inside = head_depth < 0.0
    near_hair = dilate(marked, ball)
    solid = erode(dilate(marked | (head_inside & near_hair), ball), ball) & near_hair
    solid = fill_enclosed(solid | head_inside) & ~head_inside
    # Strands lying on the scalp keep the voxels they share with the skin.
    solid |= marked & ~(head_depth < -0.5 * spacing)
    values = solid[trim:-trim, trim:-trim, trim:-trim].astype(np.float32)
    return Volume(values, origin + trim * spacing, spacing)


@njit(cache=True, nogil=True)
def _boundary_voxels(occupied):
    nx, ny, nz = occupied.shape
    count = 0
    for twice in range(2):
        if twice == 1:
            out = np.empty((count, 3), np.int64)
            count = 0
        for i in range(nx):
            for j in range(ny):
                for k in range(nz):
                    if not occupied[i, j, k]:
                        continue
                    if (i == 0 or j == 0 or k == 0 or i == nx - 1 or j == ny - 1 or k == nz - 1
                            or not occupied[i - 1, j, k] or not occupied[i + 1, j, k]
                            or not occupied[i, j - 1, k] or not occupied[i, j + 1, k]
                            or not occupied[i, j, k - 1] or not occupied[i, j, k + 1]):
                        if twice == 1:
                            out[count, 0] = i
                            out[count, 1] = j
                            out[count, 2] = k
                        count += 1
    return out


def boundary_voxels(occupied: np.ndarray) -> np.ndarray:
    """(K, 3) int64 indices of occupied voxels with an empty 6-neighbour (outside counts as empty).

    Parameters
    ----------
    occupied : (NX, NY, NZ) bool
        C order: the indices come out in that order.
    """
    return _boundary_voxels(np.ascontiguousarray(occupied, dtype=np.bool_))


@dataclass(eq=False)
class PackedOccupancy:
    """A 0/1 volume stored as bits (``np.packbits`` of the C-order voxels).

    Parameters
    ----------
    bits : (ceil(NX*NY*NZ / 8),) uint8
    shape : (3,) tuple of int
    origin : (3,) float64, metres
        Centre of voxel (0, 0, 0).
    spacing : float
        Voxel edge, metres.
    known_boundary : (K, 3) uint16, optional
        :func:`boundary_voxels` of the volume, when known (a database archive stores
        them: finding them for 300 models took 0.35 s of every reconstruction); otherwise
        found on the first :meth:`boundary` call and kept.
    """

    bits: np.ndarray
    shape: tuple
    origin: np.ndarray
    spacing: float
    known_boundary: np.ndarray | None = None

    @classmethod
    def pack(cls, volume: Volume) -> "PackedOccupancy":
        """Pack a volume whose values are > 0.5 in the hair."""
        return cls(np.packbits((volume.values > 0.5).ravel()), tuple(int(n) for n in volume.shape),
                   np.asarray(volume.origin, np.float64), float(volume.spacing))

    def occupied(self) -> np.ndarray:
        """(NX, NY, NZ) bool."""
        count = int(np.prod(self.shape))
        return np.unpackbits(self.bits, count=count).reshape(self.shape).astype(bool)

    def unpack(self) -> Volume:
        """The volume, ``values`` (NX, NY, NZ) float32 0/1."""
        return Volume(self.occupied().astype(np.float32), self.origin.copy(), self.spacing)

    def boundary(self) -> np.ndarray:
        """(K, 3) uint16 indices of the boundary voxels (see :func:`boundary_voxels`)."""
        if self.known_boundary is None:
            self.known_boundary = boundary_voxels(self.occupied()).astype(np.uint16)
        return self.known_boundary

    def surface_points(self) -> np.ndarray:
        """(K, 3) float32 centres of the boundary voxels, metres (see :func:`boundary_voxels`)."""
        return (self.origin + self.spacing * self.boundary()).astype(np.float32)
