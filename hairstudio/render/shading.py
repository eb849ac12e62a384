"""Numba kernels that shade rasterized meshes (Lambert) and strands (Kajiya-Kay).

Both work in linear light on per-pixel fragment buffers from :mod:`hairstudio.render.raster`
and write an ``(H, W, 3) float32`` image in place.  The hair kernel runs rows in parallel
(each pixel is written by one thread only).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True)
def shade_lambert(face_id, bary, faces, vertex_normals, view_direction, light, color, ambient,
                  out):
    """Two-sided Lambert + ambient shading with interpolated vertex normals.

    Parameters
    ----------
    face_id : (H, W) int32
        Face under each pixel, -1 where empty (left untouched).
    bary : (H, W, 3) float32
        Barycentric weights of the face's corners.
    faces : (F, 3) int64
    vertex_normals : (V, 3) float64, unit
    view_direction : (3,) float64
        The camera's unit view direction; normals are turned to face the camera.
    light : (3,) float64
        Unit vector toward the light.
    color : (3,) float32
        Linear albedo.
    ambient : float
    out : (H, W, 3) float32
        Written in place.
    """
    height, width = face_id.shape
    for y in range(height):
        for x in range(width):
            f = face_id[y, x]
            if f < 0:
                continue
            nx = ny = nz = 0.0
            for k in range(3):
                w = bary[y, x, k]
                v = faces[f, k]
                nx += w * vertex_normals[v, 0]
                ny += w * vertex_normals[v, 1]
                nz += w * vertex_normals[v, 2]
            length = np.sqrt(nx * nx + ny * ny + nz * nz)
            if length < 1e-12:
                continue
            toward = nx * view_direction[0] + ny * view_direction[1] + nz * view_direction[2]
            sign = -1.0 / length if toward > 0.0 else 1.0 / length
            lambert = max(sign * (nx * light[0] + ny * light[1] + nz * light[2]), 0.0)
            shade = ambient + (1.0 - ambient) * lambert
            for c in range(3):
                out[y, x, c] = color[c] * shade


@njit(cache=True)
def _unit_delta(points, a, b):
    dx = np.float64(points[b, 0]) - points[a, 0]
    dy = np.float64(points[b, 1]) - points[a, 1]
    dz = np.float64(points[b, 2]) - points[a, 2]
    length = max(np.sqrt(dx * dx + dy * dy + dz * dz), 1e-12)
    return dx / length, dy / length, dz / length


@njit(cache=True)
def _sin_power(tx, ty, tz, nx, ny, nz, offset, half, exponent):
    # sin(angle between the tangent shifted along the normal and H) ** exponent.
    sx, sy, sz = tx + offset * nx, ty + offset * ny, tz + offset * nz
    length = max(np.sqrt(sx * sx + sy * sy + sz * sz), 1e-12)
    cosine = (sx * half[0] + sy * half[1] + sz * half[2]) / length
    return max(1.0 - cosine * cosine, 0.0) ** (0.5 * exponent)


@njit(parallel=True, cache=True, nogil=True)
def shade_kajiya_kay(points, offsets, segments, segment_id, segment_t, depth, front_depth, pixels,
                     light, view, vertex_color, strand_shift, lobes, shadow_depth, out):
    """Kajiya-Kay hair shading of the pixels covered by strands.

    Per pixel: the tangent is interpolated between the vertex tangents of its segment;
    diffuse ``sin(T, L)``; a white primary lobe and a secondary lobe of the strand's hue
    ``sin(T', H) ** p`` with ``T'`` the tangent shifted along the view-facing normal; roots
    darker (the first 30% of a strand brightens from 0.75 to 1); pixels behind the local
    front of the hair darkened up to 45% at ``shadow_depth`` metres.

    Parameters
    ----------
    points : (M, 3) float32, metres
    offsets : (N + 1,) int64
        Strand offsets.
    segments : (S, 2) int64
    segment_id : (H, W) int32
    segment_t : (H, W) float32
    depth : (H, W) float32
        Strand depth, metres.
    front_depth : (H, W) float32
        Local minimum of the strand depth (a min filter), metres.
    pixels : (H, W) bool
        Pixels to shade.
    light, view : (3,) float64
        Unit vectors toward the light and toward the camera.
    vertex_color : (M, 3) float32
        Linear colour of each vertex (the strand's jitter included), interpolated along
        each segment.
    strand_shift : (N,) float64
        Extra tangent shift of each strand's specular lobes.
    lobes : (6,) float64
        ``(primary shift, primary exponent, primary strength, secondary shift, secondary
        exponent, secondary strength)``.
    shadow_depth : float
        Metres.
    out : (H, W, 3) float32
        Written in place at ``pixels``.
    """
    height, width = pixels.shape
    hx, hy, hz = light[0] + view[0], light[1] + view[1], light[2] + view[2]
    h_length = max(np.sqrt(hx * hx + hy * hy + hz * hz), 1e-12)
    half = np.array([hx / h_length, hy / h_length, hz / h_length])
    for y in prange(height):
        for x in range(width):
            if not pixels[y, x]:
                continue
            s = segment_id[y, x]
            t = np.float64(segment_t[y, x])
            a, b = segments[s, 0], segments[s, 1]
            strand = np.searchsorted(offsets, a, side="right") - 1
            first, end = offsets[strand], offsets[strand + 1]
            dx, dy, dz = _unit_delta(points, a, b)
            # Vertex tangents average the segments on either side of the vertex.
            ax, ay, az = dx, dy, dz
            if a > first:
                px, py, pz = _unit_delta(points, a - 1, a)
                ax, ay, az = ax + px, ay + py, az + pz
            bx, by, bz = dx, dy, dz
            if b + 1 < end:
                qx, qy, qz = _unit_delta(points, b, b + 1)
                bx, by, bz = bx + qx, by + qy, bz + qz
            tx = (1.0 - t) * ax + t * bx
            ty = (1.0 - t) * ay + t * by
            tz = (1.0 - t) * az + t * bz
            length = max(np.sqrt(tx * tx + ty * ty + tz * tz), 1e-12)
            tx, ty, tz = tx / length, ty / length, tz / length

            along_view = tx * view[0] + ty * view[1] + tz * view[2]
            nx, ny, nz = view[0] - along_view * tx, view[1] - along_view * ty, view[2] - along_view * tz
            length = max(np.sqrt(nx * nx + ny * ny + nz * nz), 1e-12)
            nx, ny, nz = nx / length, ny / length, nz / length

            along_light = tx * light[0] + ty * light[1] + tz * light[2]
            diffuse = np.sqrt(max(1.0 - along_light * along_light, 0.0))
            shift = strand_shift[strand]
            primary = lobes[2] * _sin_power(tx, ty, tz, nx, ny, nz, lobes[0] + shift, half, lobes[1])
            secondary = lobes[5] * _sin_power(tx, ty, tz, nx, ny, nz, lobes[3] + shift, half,
                                              lobes[4])

            along = (a - first + t) / max(end - first - 1, 1)
            root_shade = 0.75 + 0.25 * min(along / 0.3, 1.0)
            behind = (depth[y, x] - front_depth[y, x]) / shadow_depth
            occlusion = 1.0 - 0.45 * min(max(behind, 0.0), 1.0)
            shade = (0.25 + 0.75 * diffuse) * root_shade * occlusion
            # The secondary highlight has the strand's hue at full brightness.
            r = (1.0 - t) * vertex_color[a, 0] + t * vertex_color[b, 0]
            g = (1.0 - t) * vertex_color[a, 1] + t * vertex_color[b, 1]
            bl = (1.0 - t) * vertex_color[a, 2] + t * vertex_color[b, 2]
            peak = max(r, g, bl, 1e-6)
            out[y, x, 0] = r * shade + primary * occlusion + secondary * occlusion * r / peak
            out[y, x, 1] = g * shade + primary * occlusion + secondary * occlusion * g / peak
            out[y, x, 2] = bl * shade + primary * occlusion + secondary * occlusion * bl / peak


@njit(parallel=True, cache=True, nogil=True)
def jittered_vertex_colours(table, colours, offsets, jitter, out):
    """Each vertex's linear colour times its strand's jitter, strands in parallel.

    ``out[p] = float32(table[colours[p]] * jitter[strand of p])``: the float64 product of
    numpy's ``srgb_to_linear(colours) * np.repeat(jitter, counts, axis=0)``, rounded to
    float32, without the two (M, 3) float64 temporaries.

    Parameters
    ----------
    table : (256,) float32
        Linear value of each 8-bit sRGB value.
    colours : (M, 3) uint8
        sRGB colour of each vertex.
    offsets : (N + 1,) int64
        Strand offsets.
    jitter : (N, 3) float64
        Each strand's factor per channel.
    out : (M, 3) float32
        Written in place.
    """
    for k in prange(offsets.shape[0] - 1):
        for p in range(offsets[k], offsets[k + 1]):
            for c in range(3):
                out[p, c] = np.float32(np.float64(table[colours[p, c]]) * jitter[k, c])
