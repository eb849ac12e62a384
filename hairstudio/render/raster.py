"""Numba kernels of the software rasterizers.

Triangles are scanned with integer edge functions on vertices snapped to a fixed-point grid
(:data:`SUBPIXEL` steps per pixel), so the edge function of an edge shared by two triangles
is exactly the negative in one of them.  Ties (a pixel centre exactly on an edge or vertex)
are broken by one fixed rule, equivalent to moving every sample point by the same
infinitesimal offset ``(-e, -e**2)``: each sample on a shared edge or vertex then belongs to
exactly one triangle, which leaves no cracks, never covers a pixel twice, and is independent
of the triangle's winding.  The same rule makes ray-parity voxelization exact for watertight
meshes.

Pixel ``(row y, column x)`` has its centre at ``(u, v) = (x, y)``.  Buffers are written in
place; depth buffers keep the nearest value (strictly smaller wins, so the first primitive
wins ties and the result is deterministic).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange, types
from numba.extending import intrinsic

#: Fixed-point steps per pixel of the triangle rasterizer.
SUBPIXEL_BITS = 8
SUBPIXEL = 1 << SUBPIXEL_BITS
#: Vertices are clamped to this many pixels from the origin so integer products cannot overflow.
MAX_PIXEL = float(1 << 20)


def to_fixed(xy) -> tuple[np.ndarray, np.ndarray]:
    """Snap pixel coordinates to the rasterizer's fixed-point grid.

    Parameters
    ----------
    xy : (V, 2) float
        ``(u, v)`` pixel coordinates.

    Returns
    -------
    fixed : (V, 2) int64
        ``round(xy * SUBPIXEL)``, clamped to ``+-MAX_PIXEL`` pixels.
    valid : (V,) bool
        False for vertices with a non-finite coordinate (their faces are skipped).
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    valid = np.isfinite(xy).all(axis=1)
    clean = np.clip(np.where(np.isfinite(xy), xy, 0.0), -MAX_PIXEL, MAX_PIXEL)
    return np.ascontiguousarray(np.round(clean * SUBPIXEL).astype(np.int64)), valid


@njit(cache=True)
def _owned(dx, dy):
    # An edge owns the samples exactly on it when the (-e, -e**2) shift moves them inside.
    return dy > 0 or (dy == 0 and dx < 0)


@njit(cache=True)
def _ceil_div(a, b):
    return -((-a) // b)


@njit(cache=True, nogil=True)
def rasterize_triangles(xy, valid, z, faces, depth, face_id, bary):
    """Z-buffer triangles, keeping the nearest face and its barycentric coordinates.

    Parameters
    ----------
    xy : (V, 2) int64
        Fixed-point pixel coordinates (:func:`to_fixed`).
    valid : (V,) bool
    z : (V,) float64
        Depth of each vertex (any unit, smaller is nearer).
    faces : (F, 3) int64
    depth : (H, W) float64
        Z-buffer, updated in place (start it at +inf).
    face_id : (H, W) int32
        Nearest face, updated in place (start it at -1).
    bary : (H, W, 3) float32
        Barycentric weights of the face's three corners (in ``faces`` order), in place.
    """
    height, width = depth.shape
    step = SUBPIXEL
    for f in range(faces.shape[0]):
        i0, ib, ic = faces[f, 0], faces[f, 1], faces[f, 2]
        if not (valid[i0] and valid[ib] and valid[ic]):
            continue
        ax, ay = xy[i0, 0], xy[i0, 1]
        bx, by = xy[ib, 0], xy[ib, 1]
        cx, cy = xy[ic, 0], xy[ic, 1]
        area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area2 == 0:
            continue
        slot_b, slot_c = 1, 2
        if area2 < 0:
            # Make every triangle positive so the tie rule does not depend on winding.
            bx, by, cx, cy = cx, cy, bx, by
            ib, ic = ic, ib
            slot_b, slot_c = 2, 1
            area2 = -area2
        x0 = max(_ceil_div(min(ax, bx, cx), step), 0)
        x1 = min(max(ax, bx, cx) // step, width - 1)
        y0 = max(_ceil_div(min(ay, by, cy), step), 0)
        y1 = min(max(ay, by, cy) // step, height - 1)
        if x0 > x1 or y0 > y1:
            continue
        bias_ab = 1 if _owned(bx - ax, by - ay) else 0
        bias_bc = 1 if _owned(cx - bx, cy - by) else 0
        bias_ca = 1 if _owned(ax - cx, ay - cy) else 0
        inv_area = 1.0 / area2
        za, zb, zc = z[i0], z[ib], z[ic]
        for y in range(y0, y1 + 1):
            py = y * step
            px = x0 * step
            e_ab = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
            e_bc = (cx - bx) * (py - by) - (cy - by) * (px - bx)
            e_ca = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
            for x in range(x0, x1 + 1):
                if e_ab + bias_ab > 0 and e_bc + bias_bc > 0 and e_ca + bias_ca > 0:
                    wa = e_bc * inv_area
                    wb = e_ca * inv_area
                    wc = 1.0 - wa - wb
                    d = wa * za + wb * zb + wc * zc
                    if d < depth[y, x]:
                        depth[y, x] = d
                        face_id[y, x] = f
                        bary[y, x, 0] = wa
                        bary[y, x, slot_b] = wb
                        bary[y, x, slot_c] = wc
                e_ab -= (by - ay) * step
                e_bc -= (cy - by) * step
                e_ca -= (ay - cy) * step


@njit(cache=True)
def _span_start(start, base, rate, threshold):
    """Narrow ``start`` to the first x with ``base - rate * x >= threshold``, ``rate < 0``."""
    return max(start, _ceil_div(threshold - base, -rate))


@njit(cache=True, nogil=True)
def cover_triangles(xy, valid, faces, covered):
    """Mark the pixels whose centre a triangle covers, by the rule of
    :func:`rasterize_triangles` (the same pixels as its ``face_id >= 0``).

    Each triangle's rows are filled as spans: its three edge tests are linear in x, so
    the covered run of a row is found by integer division instead of testing every pixel
    of the bounding box (exact: the same integers the per-pixel tests compare).

    Parameters
    ----------
    xy : (V, 2) int64
        Fixed-point pixel coordinates (:func:`to_fixed`).
    valid : (V,) bool
    faces : (F, 3) int64
    covered : (H, W) bool
        Set in place.
    """
    height, width = covered.shape
    step = SUBPIXEL
    for f in range(faces.shape[0]):
        i0, ib, ic = faces[f, 0], faces[f, 1], faces[f, 2]
        if not (valid[i0] and valid[ib] and valid[ic]):
            continue
        ax, ay = xy[i0, 0], xy[i0, 1]
        bx, by = xy[ib, 0], xy[ib, 1]
        cx, cy = xy[ic, 0], xy[ic, 1]
        area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area2 == 0:
            continue
        if area2 < 0:
            bx, by, cx, cy = cx, cy, bx, by
        x0 = max(_ceil_div(min(ax, bx, cx), step), 0)
        x1 = min(max(ax, bx, cx) // step, width - 1)
        y0 = max(_ceil_div(min(ay, by, cy), step), 0)
        y1 = min(max(ay, by, cy) // step, height - 1)
        if x0 > x1 or y0 > y1:
            continue
        # Pixel x passes edge (p, q) when e(x) + bias > 0, i.e. e(x) >= 1 - bias, with
        # e(x) = (qx - px) * (Y - py) - (qy - py) * (x * step - px) for the row's Y.
        need_ab = 0 if _owned(bx - ax, by - ay) else 1
        need_bc = 0 if _owned(cx - bx, cy - by) else 1
        need_ca = 0 if _owned(ax - cx, ay - cy) else 1
        rate_ab, rate_bc, rate_ca = (by - ay) * step, (cy - by) * step, (ay - cy) * step
        for y in range(y0, y1 + 1):
            py = y * step
            start, stop = x0, x1
            for base, rate, need in (
                    ((bx - ax) * (py - ay) + (by - ay) * ax, rate_ab, need_ab),
                    ((cx - bx) * (py - by) + (cy - by) * bx, rate_bc, need_bc),
                    ((ax - cx) * (py - cy) + (ay - cy) * cx, rate_ca, need_ca)):
                # base - rate * x >= need
                if rate > 0:
                    stop = min(stop, (base - need) // rate)
                elif rate < 0:
                    start = _span_start(start, base, rate, need)
                elif base < need:
                    stop = start - 1
            for x in range(start, stop + 1):
                covered[y, x] = True


@njit(cache=True)
def triangle_crossings(xy, valid, z, faces, height, width, start, out):
    """Count, or write, the depths where triangles cross each pixel's ray.

    Run once with ``out`` empty to count crossings per pixel into ``start[1:]`` (``start`` is
    (H*W + 1,) int64 zeros), turn the counts into offsets with a cumulative sum, then run
    again with ``out`` of length ``start[-1]`` to write the depths of pixel ``p`` (row-major)
    into ``out[start[p]:start[p + 1]]``.  The second run uses ``start`` as scratch and
    restores it.

    Parameters
    ----------
    xy, valid, z, faces
        As for :func:`rasterize_triangles`.
    height, width : int
    start : (H*W + 1,) int64
    out : (K,) float64
    """
    step = SUBPIXEL
    write = out.shape[0] > 0
    for f in range(faces.shape[0]):
        i0, ib, ic = faces[f, 0], faces[f, 1], faces[f, 2]
        if not (valid[i0] and valid[ib] and valid[ic]):
            continue
        ax, ay = xy[i0, 0], xy[i0, 1]
        bx, by = xy[ib, 0], xy[ib, 1]
        cx, cy = xy[ic, 0], xy[ic, 1]
        area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area2 == 0:
            continue
        if area2 < 0:
            bx, by, cx, cy = cx, cy, bx, by
            ib, ic = ic, ib
            area2 = -area2
        x0 = max(_ceil_div(min(ax, bx, cx), step), 0)
        x1 = min(max(ax, bx, cx) // step, width - 1)
        y0 = max(_ceil_div(min(ay, by, cy), step), 0)
        y1 = min(max(ay, by, cy) // step, height - 1)
        if x0 > x1 or y0 > y1:
            continue
        bias_ab = 1 if _owned(bx - ax, by - ay) else 0
        bias_bc = 1 if _owned(cx - bx, cy - by) else 0
        bias_ca = 1 if _owned(ax - cx, ay - cy) else 0
        inv_area = 1.0 / area2
        za, zb, zc = z[i0], z[ib], z[ic]
        for y in range(y0, y1 + 1):
            py = y * step
            px = x0 * step
            e_ab = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
            e_bc = (cx - bx) * (py - by) - (cy - by) * (px - bx)
            e_ca = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
            for x in range(x0, x1 + 1):
                if e_ab + bias_ab > 0 and e_bc + bias_bc > 0 and e_ca + bias_ca > 0:
                    p = y * width + x
                    if write:
                        wa = e_bc * inv_area
                        wb = e_ca * inv_area
                        out[start[p]] = wa * za + wb * zb + (1.0 - wa - wb) * zc
                        start[p] += 1
                    else:
                        start[p + 1] += 1
                e_ab -= (by - ay) * step
                e_bc -= (cy - by) * step
                e_ca -= (ay - cy) * step
    if write:
        # Each start[p] now holds the end of pixel p: shift back to the offsets.
        for p in range(height * width, 0, -1):
            start[p] = start[p - 1]
        start[0] = 0


@njit(cache=True)
def fill_between_crossings(start, crossings, inside):
    """Mark the voxels between successive pairs of sorted ray crossings.

    Voxel ``k`` of column ``p`` is inside when ``z[2m] <= k < z[2m + 1]`` for some pair of
    its sorted crossings (voxel units); an unpaired last crossing (an open mesh) is ignored.

    Parameters
    ----------
    start : (NX*NY + 1,) int64
        Offsets of each column's crossings (see :func:`triangle_crossings`).
    crossings : (K,) float64
        Crossing depths, voxel units; each column's slice is sorted in place.
    inside : (NX, NY, NZ) bool
        Written in place.
    """
    nx, ny, nz = inside.shape
    for p in range(nx * ny):
        a, b = start[p], start[p + 1]
        if b - a < 2:
            continue
        i, j = p // ny, p % ny
        column = crossings[a:b]
        # Insertion sort: columns hold a handful of crossings (and it compiles fast).
        for m in range(1, b - a):
            value = column[m]
            n = m - 1
            while n >= 0 and column[n] > value:
                column[n + 1] = column[n]
                n -= 1
            column[n + 1] = value
        for m in range(0, (b - a) // 2 * 2, 2):
            k0 = max(int(np.ceil(column[m])), 0)
            k1 = min(int(np.ceil(column[m + 1])), nz)
            for k in range(k0, k1):
                inside[i, j, k] = True


@njit(parallel=True, cache=True, nogil=True)
def project_points(points, P, direction):
    """Project points with an orthographic camera matrix.

    Parameters
    ----------
    points : (M, 3) float32 or float64, metres
    P : (2, 4) float64
        World to pixel matrix.
    direction : (3,) float64
        Unit view direction.

    Returns
    -------
    uv : (M, 2) float64
        Pixel coordinates.
    z : (M,) float64
        Depth along ``direction``, metres.
    """
    m = points.shape[0]
    uv = np.empty((m, 2))
    z = np.empty(m)
    for i in prange(m):
        x, y, w = np.float64(points[i, 0]), np.float64(points[i, 1]), np.float64(points[i, 2])
        uv[i, 0] = P[0, 0] * x + P[0, 1] * y + P[0, 2] * w + P[0, 3]
        uv[i, 1] = P[1, 0] * x + P[1, 1] * y + P[1, 2] * w + P[1, 3]
        z[i] = direction[0] * x + direction[1] * y + direction[2] * w
    return uv, z


@njit(cache=True)
def _segment_band_range(uv, a, b, radius, height, width, band_height):
    # First and last band a segment's capsule touches; last < first when it misses.
    u0, v0 = uv[a, 0], uv[a, 1]
    u1, v1 = uv[b, 0], uv[b, 1]
    if not (np.isfinite(u0) and np.isfinite(v0) and np.isfinite(u1) and np.isfinite(v1)):
        return 0, -1
    if max(u0, u1) + radius < 0.0 or min(u0, u1) - radius > width - 1:
        return 0, -1
    lo = max(np.ceil(min(v0, v1) - radius), 0.0)
    hi = min(np.floor(max(v0, v1) + radius), height - 1.0)
    if lo > hi:
        return 0, -1
    return int(lo) // band_height, int(hi) // band_height


#: Segments per piece of :func:`bin_segments`'s parallel counting sort.
BIN_PIECE = 1 << 16


@njit(parallel=True, cache=True, nogil=True)
def bin_segments(uv, segments, radius, height, width, band_height):
    """Group segments by the horizontal image bands their capsules touch.

    A counting sort in parallel: pieces of :data:`BIN_PIECE` consecutive segments count
    their segments per band, the counts' prefix sums (band by band, piece by piece) give
    every piece its place in every band, and the pieces fill them; so each band lists its
    segments in ascending order whatever the thread count.

    Parameters
    ----------
    uv : (M, 2) float64
        Pixel coordinates of the points.
    segments : (S, 2) int64
        Point index pairs.
    radius : float
        Half line width, pixels.
    height, width, band_height : int

    Returns
    -------
    band_start : (B + 1,) int64
        Band ``b`` holds ``band_segments[band_start[b]:band_start[b + 1]]``.
    band_segments : (K,) int64
        Segment indices, ascending within each band.
    """
    n_bands = (height + band_height - 1) // band_height
    n = segments.shape[0]
    n_pieces = (n + BIN_PIECE - 1) // BIN_PIECE
    first = np.empty(n, np.int32)
    last = np.empty(n, np.int32)
    counts = np.zeros((n_pieces, n_bands), np.int64)
    for piece in prange(n_pieces):
        for s in range(piece * BIN_PIECE, min((piece + 1) * BIN_PIECE, n)):
            lo, hi = _segment_band_range(uv, segments[s, 0], segments[s, 1], radius, height,
                                         width, band_height)
            first[s], last[s] = lo, hi
            for band in range(lo, hi + 1):
                counts[piece, band] += 1
    band_start = np.zeros(n_bands + 1, np.int64)
    cursor = np.empty((n_pieces, n_bands), np.int64)
    total = 0
    for band in range(n_bands):
        band_start[band] = total
        for piece in range(n_pieces):
            cursor[piece, band] = total
            total += counts[piece, band]
    band_start[n_bands] = total
    band_segments = np.empty(total, np.int64)
    for piece in prange(n_pieces):
        for s in range(piece * BIN_PIECE, min((piece + 1) * BIN_PIECE, n)):
            for band in range(first[s], last[s] + 1):
                band_segments[cursor[piece, band]] = s
                cursor[piece, band] += 1
    return band_start, band_segments


@njit(cache=True)
def _spread_order(n):
    # 0 .. n - 1 in bit-reversed (van der Corput) order: every contiguous run is spread out.
    bits = 0
    while (1 << bits) < n:
        bits += 1
    order = np.empty(n, np.int64)
    count = 0
    for k in range(1 << bits):
        r = 0
        for b in range(bits):
            r |= ((k >> b) & 1) << (bits - 1 - b)
        if r < n:
            order[count] = r
            count += 1
    return order


@intrinsic
def _float32_bits(typingctx, value):
    # The bits of a float32 as a uint32 (a reinterpreting cast, like ``ndarray.view``).
    signature = types.uint32(types.float32)

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], context.get_value_type(types.uint32))

    return signature, codegen


@njit(cache=True)
def _depth_key(depth):
    # A float32 depth as a uint32 that sorts like the float: the sign bit flipped for
    # positive values, all bits for negative ones; -0.0 is made +0.0 first (they compare equal).
    bits = _float32_bits(depth + np.float32(0.0))
    flip = np.uint32(0x80000000) | (np.uint32(0) - (bits >> np.uint32(31)))
    return bits ^ flip


@njit(parallel=True, cache=True, nogil=True)
def rasterize_segments(uv, z, segments, radius, band_height, band_start, band_segments,
                       depth, segment_id, segment_t):
    """Z-buffer line segments drawn as capsules of a given radius.

    A pixel is covered by a segment when its centre lies within ``radius`` of it; its depth
    is interpolated linearly at the nearest point of the segment.  Bands of rows run in
    parallel.  Each pixel keeps the nearest fragment and, among equally near ones, the
    segment of lowest index, so the result depends neither on the thread count nor on the
    order of the segments.

    Per band, each pixel holds one 64-bit key: the fragment's depth as an integer that
    sorts like the float (high 32 bits) and its segment index (low 32 bits), so a fragment
    wins with one unsigned comparison and one store; the position along the segment is
    worked out once per covered pixel at the end from the winning segment, with the same
    arithmetic.  At ``full`` (3.2 million segments, about 140 fragments per covered pixel)
    most fragments lose: a segment whose nearest end is behind every pixel of its bounding
    box already is skipped after reading the keys.  Every pixel of a segment's bounding box
    is tested and the keys are written with selects rather than branches (the coverage and
    depth tests are unpredictable).

    Parameters
    ----------
    uv : (M, 2) float64
        Pixel coordinates of the points.
    z : (M,) float64
        Depth of the points.
    segments : (S, 2) int64
        Point index pairs; S < 2**32.
    radius : float
        Pixels.
    band_height : int
    band_start, band_segments
        From :func:`bin_segments`.
    depth : (H, W) float32
        Z-buffer, +inf where empty on entry; the covered pixels are written.
    segment_id : (H, W) int32
        Nearest segment, written at the covered pixels (start it at -1).
    segment_t : (H, W) float32
        Position along the nearest segment in [0, 1] (0 at ``segments[s, 0]``), written at
        the covered pixels.
    """
    height, width = depth.shape
    r2 = radius * radius
    low_bits = np.uint64(0xFFFFFFFF)
    # The key of +inf with segment 0: no finite fragment is behind it, and it loses ties.
    empty = np.uint64(_depth_key(np.float32(np.inf))) << np.uint64(32)
    # Threads take contiguous runs of the loop: in bit-reversed order each run holds bands
    # from all over the image (in row order one of two threads had 56 % of the hair).
    order = _spread_order(band_start.shape[0] - 1)
    for i in prange(order.shape[0]):
        band = order[i]
        row0 = band * band_height
        row1 = min(row0 + band_height, height) - 1
        keys = np.full((row1 - row0 + 1, width), empty, np.uint64)
        for q in range(band_start[band], band_start[band + 1]):
            s = band_segments[q]
            a, b = segments[s, 0], segments[s, 1]
            u0, v0, z0 = uv[a, 0], uv[a, 1], z[a]
            du, dv, dz = uv[b, 0] - u0, uv[b, 1] - v0, z[b] - z0
            y0 = max(int(np.ceil(min(v0, v0 + dv) - radius)), row0)
            y1 = min(int(np.floor(max(v0, v0 + dv) + radius)), row1)
            x0 = max(int(np.ceil(min(u0, u0 + du) - radius)), 0)
            x1 = min(int(np.floor(max(u0, u0 + du) + radius)), width - 1)
            low = np.uint64(s)
            # No fragment of the segment is nearer than its nearer end (rounding is monotone).
            nearest = (np.uint64(_depth_key(np.float32(min(z0, z0 + dz)))) << np.uint64(32)) | low
            hidden = True
            for y in range(y0, y1 + 1):
                for x in range(x0, x1 + 1):
                    hidden &= nearest >= keys[y - row0, x]
            if hidden:
                continue
            length2 = du * du + dv * dv
            inv_length2 = 1.0 / length2 if length2 > 0.0 else 0.0
            for y in range(y0, y1 + 1):
                py = y - v0
                for x in range(x0, x1 + 1):
                    px = x - u0
                    t = (px * du + py * dv) * inv_length2
                    t = min(max(t, 0.0), 1.0)
                    ex = px - t * du
                    ey = py - t * dv
                    key = (np.uint64(_depth_key(np.float32(z0 + t * dz))) << np.uint64(32)) | low
                    old = keys[y - row0, x]
                    keys[y - row0, x] = key if (ex * ex + ey * ey <= r2) & (key < old) else old
        for y in range(row0, row1 + 1):
            for x in range(width):
                key = keys[y - row0, x]
                if key >= empty:
                    continue
                s = np.int64(key & low_bits)
                a, b = segments[s, 0], segments[s, 1]
                u0, v0, z0 = uv[a, 0], uv[a, 1], z[a]
                du, dv, dz = uv[b, 0] - u0, uv[b, 1] - v0, z[b] - z0
                length2 = du * du + dv * dv
                inv_length2 = 1.0 / length2 if length2 > 0.0 else 0.0
                t = ((x - u0) * du + (y - v0) * dv) * inv_length2
                t = min(max(t, 0.0), 1.0)
                depth[y, x] = np.float32(z0 + t * dz)
                segment_id[y, x] = np.int32(s)
                segment_t[y, x] = np.float32(t)


@njit(cache=True)
def segment_angles(uv, segments, segment_id, angle):
    """Image angle of the segment under each pixel, ``atan2(-dv, du)`` folded into [0, pi).

    Parameters
    ----------
    uv : (M, 2) float64
        Pixel coordinates of the points.
    segments : (S, 2) int64
    segment_id : (H, W) int32
        Segment under each pixel, -1 where empty (left untouched).
    angle : (H, W) float32
        Radians, written in place.
    """
    height, width = segment_id.shape
    pi32 = np.float32(np.pi)
    for y in range(height):
        for x in range(width):
            s = segment_id[y, x]
            if s < 0:
                continue
            a, b = segments[s, 0], segments[s, 1]
            value = np.arctan2(uv[a, 1] - uv[b, 1], uv[b, 0] - uv[a, 0])
            if value < 0.0:
                value += np.pi
            folded = np.float32(value)
            # Rounding can land on pi itself, the same direction as 0.
            angle[y, x] = folded if folded < pi32 else np.float32(0.0)
