"""The ``orient`` stage: orientation of a texture in tangent planes, Chai et al.'s
refinement, the min-cut signs (prior, smoothness, strokes) and the inspection renders.

The surfaces are spheres with a real xatlas atlas, textured with stripes whose 3D
direction is known: the stripes are the sphere's intersections with the planes
``p . k = const``, so at a point with normal ``n`` they run along ``n x k``.
"""

import numpy as np
import pytest
from shapes import icosphere

from hairstudio.core.camera import Camera
from hairstudio.core.pipeline import drain
from hairstudio.head import HeadModel
from hairstudio.render import rasterize_uv, texel_normals, texel_positions
from hairstudio.stages.orientation.direction_texture import orientation_on_surface, tangent_frames
from hairstudio.stages.orientation.disambiguate import min_cut, solve_signs
from hairstudio.stages.orientation.orient import (DEBUG_VIEWS, Orient, OrientParams, project_strokes,
                                      render_direction_views)
from hairstudio.stages.surface.remesh import Surface, uv_atlas
from hairstudio.stages.orientation.surface_lookup import texel_size
from hairstudio.stages.surface.synthesize import HairTexture

SIZE = 256


def run(generator):
    """The value a stage generator returns."""
    while True:
        try:
            next(generator)
        except StopIteration as finished:
            return finished.value


@pytest.fixture(scope="module")
def sphere_surface():
    mesh = uv_atlas(icosphere(0.1, 4, centre=(0.0, 0.1, 0.0)), SIZE, max_chart_area=0.01)
    face_id, bary = rasterize_uv(mesh, SIZE)
    return Surface(mesh, face_id, texel_positions(mesh, face_id, bary),
                   texel_normals(mesh, face_id, bary))


def striped_texture(surface, k, wavelength, noise=0.0, seed=0):
    """Stripes across ``k`` (metres), plus Gaussian noise (std in grey levels)."""
    phase = surface.positions.astype(np.float64) @ np.asarray(k, dtype=np.float64) / wavelength
    grey = 128 + 90 * np.cos(2 * np.pi * phase)
    grey += noise * np.random.default_rng(seed).standard_normal(grey.shape)
    color = np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    color[~surface.valid] = 0
    return HairTexture(color=color, covered=surface.valid.copy(), seen=surface.valid.copy())


def stripe_direction(normals, k):
    truth = np.cross(normals, np.asarray(k, dtype=np.float64))
    return truth / np.maximum(np.linalg.norm(truth, axis=-1, keepdims=True), 1e-12)


def undirected_error(a, b):
    cosine = np.abs((a * b).sum(-1)) / np.maximum(
        np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-12)
    return np.degrees(np.arccos(np.clip(cosine, 0, 1)))


@pytest.mark.parametrize("orientations, kernel_radius", [(32, 8.5), (16, 7.5)])  # full's, preview's
def test_stripes_give_their_direction(sphere_surface, orientations, kernel_radius):
    surface = sphere_surface
    texel = texel_size(surface.mesh, SIZE)
    k = np.array([1.0, 0.0, 0.0])
    texture = striped_texture(surface, k, 4 * texel)
    result = run(orientation_on_surface(surface, texture, texel, sample_spacing=texel,
                                        orientations=orientations, kernel_radius=kernel_radius))
    normals = surface.normals[result.rows, result.cols].astype(np.float64)
    away_from_pole = np.abs(normals @ k) < 0.7
    error = undirected_error(result.direction[away_from_pole], stripe_direction(normals, k)[away_from_pole])
    assert np.median(error) < 3.0
    assert np.percentile(error, 90) < 8.0
    # The result is a tangent direction, also across the atlas's seams.
    assert np.abs((result.direction * normals).sum(1)).max() < 1e-3


def test_refinement_helps_on_noise(sphere_surface):
    surface = sphere_surface
    texel = texel_size(surface.mesh, SIZE)
    k = np.array([0.0, 1.0, 0.0])
    texture = striped_texture(surface, k, 6 * texel, noise=200.0)
    result = run(orientation_on_surface(surface, texture, texel, sample_spacing=texel, passes=3))
    normals = surface.normals[result.rows, result.cols].astype(np.float64)
    ok = np.abs(normals @ k) < 0.7
    truth = stripe_direction(normals, k)[ok]
    first_direction, first_confidence = result.passes[0]
    first = undirected_error(first_direction[ok], truth)
    refined = undirected_error(result.direction[ok], truth)
    assert refined.mean() < first.mean() - 3.0
    assert result.confidence[ok].mean() > first_confidence[ok].mean() + 0.05
    # Where the first pass was unsure, the refined result is much better.
    unsure = first_confidence[ok] < np.median(first_confidence[ok])
    assert refined[unsure].mean() < first[unsure].mean() - 5.0


def test_tangent_frames_are_orthonormal():
    normals = np.array([[0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0], [0.6, 0.8, 0]])
    t, b = tangent_frames(normals)
    for u, v in ((t, b), (t, normals), (b, normals)):
        assert np.allclose((u * v).sum(1), 0, atol=1e-9)
    assert np.allclose(np.linalg.norm(t, axis=1), 1) and np.allclose(np.linalg.norm(b, axis=1), 1)


# --- the binary solve -------------------------------------------------------------------

def plane_patches(gap: bool = True, cells: int = 30, spacing: float = 0.001):
    """Samples on z = 0, two 3 cm patches (separated by a gap), undirected +-x."""
    x, y = np.meshgrid(np.arange(cells * 2) * spacing, np.arange(cells) * spacing)
    positions = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    if gap:
        positions[positions[:, 0] >= cells * spacing, 0] += 0.01
    signs = np.where(np.random.default_rng(1).random(len(positions)) < 0.5, -1.0, 1.0)
    direction = signs[:, None] * np.array([1.0, 0.0, 0.0])
    normals = np.tile([0.0, 0.0, 1.0], (len(positions), 1))
    return positions, normals, direction, np.ones(len(positions)), np.zeros(len(positions), int)


def solve(positions, normals, direction, confidence, chart, prior, strokes=None, **kwargs):
    strokes = np.zeros_like(positions) if strokes is None else strokes
    labelling = solve_signs(positions, normals, direction, confidence, chart, prior, strokes,
                            **kwargs)
    return direction * labelling.sign[:, None], labelling


def test_prior_orients_a_random_sign_field():
    positions, normals, direction, confidence, chart = plane_patches()
    prior = np.tile([1.0, 0.2, 0.0], (len(positions), 1))
    signed, labelling = solve(positions, normals, direction, confidence, chart, prior)
    assert (signed[:, 0] > 0).all()
    assert labelling.stats["frustrated_edges"] == 0


def test_smoothness_removes_isolated_flips():
    positions, normals, direction, confidence, chart = plane_patches()
    prior = np.tile([1.0, 0.0, 0.0], (len(positions), 1))
    rng = np.random.default_rng(2)
    wrong = rng.choice(len(positions), len(positions) // 8, replace=False)
    prior[wrong] *= -1.0   # scattered samples whose prior says the opposite
    signed, _ = solve(positions, normals, direction, confidence, chart, prior, prior_weight=0.5)
    assert (signed[:, 0] > 0).all()


def test_a_stroke_flips_its_region_and_is_a_hard_constraint():
    positions, normals, direction, confidence, chart = plane_patches()
    prior = np.tile([1.0, 0.0, 0.0], (len(positions), 1))
    strokes = np.zeros_like(positions)
    left = positions[:, 0] < 0.03
    line = left & (np.abs(positions[:, 1] - 0.015) < 0.0015) & (positions[:, 0] < 0.02)
    strokes[line] = [-1.0, 0.0, 0.0]
    signed, labelling = solve(positions, normals, direction, confidence, chart, prior, strokes)
    assert (signed[left, 0] < 0).all()          # the whole stroked patch flipped
    assert (signed[~left, 0] > 0).all()         # the other follows the prior
    assert labelling.stats["constrained_clusters"] > 0
    # However strong the prior, the stroke's own samples obey it.
    signed, _ = solve(positions, normals, direction, confidence, chart, prior, strokes,
                      prior_weight=100.0, smoothness=0.01)
    assert (signed[line, 0] < 0).all()
    assert (signed[~left, 0] > 0).all()


def test_min_cut_is_exact_on_a_small_energy():
    # Two nodes: 0 prefers label 1 (cost 5 for label 0), 1 prefers label 0 (cost 1 for 1);
    # a coupling of 3: the minimum is both at label 1 (energy 1), not apart (energy 3).
    labels = min_cut(2, np.array([0, 1]), np.array([5, 0]), np.array([[0, 1]]), np.array([3]))
    assert labels.tolist() == [True, True]
    labels = min_cut(2, np.array([0, 1]), np.array([5, 0]), np.array([[0, 1]]), np.array([0]))
    assert labels.tolist() == [True, False]


# --- the stage, strokes through G, renders ----------------------------------------------

@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


def front_camera():
    return Camera.standard("front", 2000.0, (0.0, 0.1, 0.0), 500, 500)


def test_stroke_projects_through_the_surface(sphere_surface, head):
    camera = front_camera()
    # Upward in the image (v decreasing) through the sphere's front.
    strokes = (("front", ((250.0, 300.0), (250.0, 200.0))),)
    projected = project_strokes(strokes, sphere_surface, head, {"front": camera}, 1)
    hit = np.abs(projected).sum(-1) > 0
    assert hit.sum() > 20
    directions = projected[hit]
    assert (directions @ camera.up > 0.8).all()
    assert np.abs((directions * sphere_surface.normals[hit]).sum(-1)).max() < 1e-3
    assert (sphere_surface.normals[hit] @ camera.direction < 0).all()  # the front, seen side


def meridian_texture(surface, texel):
    """Stripes along the sphere's meridians (through its poles on the y axis): "down"."""
    centre = np.array([0.0, 0.1, 0.0])
    relative = surface.positions.astype(np.float64) - centre
    longitude = np.arctan2(relative[..., 2], relative[..., 0])
    count = np.round(2 * np.pi * 0.1 / (6 * texel))
    grey = 128 + 90 * np.cos(count * longitude)
    color = np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    return HairTexture(color=color, covered=surface.valid.copy(), seen=surface.valid.copy())


def test_stage_follows_a_stroke_against_the_prior(sphere_surface, head):
    surface = sphere_surface
    texel = texel_size(surface.mesh, SIZE)
    texture = meridian_texture(surface, texel)
    cameras = {"front": front_camera()}
    inputs = {"surface": surface, "texture": texture, "capture": None, "masks": None,
              "cameras": cameras, "head": head}
    params = OrientParams(pixel_spacing=texel, sample_spacing=texel)
    plain = run(Orient().run(inputs, params))
    side = surface.valid & (np.abs(surface.normals[..., 1]) < 0.5)
    assert (plain.direction[side] @ np.array([0, -1.0, 0]) > 0.5).mean() > 0.95  # down
    assert plain.stats["constrained_clusters"] == 0
    stroke = (("front", ((250.0, 320.0), (250.0, 180.0))),)   # upward on the front
    stroked = run(Orient().run(inputs, OrientParams(pixel_spacing=texel, sample_spacing=texel,
                                                    strokes=stroke)))
    assert stroked.stats["constrained_clusters"] > 0
    assert stroked.stroke_texels.sum() > 20
    up = stroked.direction[stroked.stroke_texels] @ np.array([0, 1.0, 0])
    assert (up > 0.5).all()
    # Elsewhere (the back) the prior still holds.
    back = side & (surface.normals[..., 2] < -0.5)
    assert (stroked.direction[back] @ np.array([0, -1.0, 0]) > 0.5).mean() > 0.95
    views = render_direction_views(surface, stroked, size=128)
    assert set(views) == set(DEBUG_VIEWS)
    for image in views.values():
        assert image.shape == (128, 128, 3) and image.dtype == np.uint8 and image.any()


def test_debug_writes_the_five_renders(sphere_surface, head, tmp_path):
    from hairstudio.reconstruction import Reconstruction, write_debug

    texel = texel_size(sphere_surface.mesh, SIZE)
    inputs = {"surface": sphere_surface, "texture": meridian_texture(sphere_surface, texel),
              "capture": None, "masks": None, "cameras": {"front": front_camera()}, "head": head}
    directions = run(Orient().run(inputs, OrientParams(pixel_spacing=texel, sample_spacing=texel)))
    written = write_debug(tmp_path, Reconstruction({"remesh": sphere_surface, "orient": directions}, {}))
    assert sorted(p.name for p in written) == sorted(f"directions_{v}.png" for v in DEBUG_VIEWS)
    assert all(p.stat().st_size > 0 for p in written)


def test_the_shared_walks_read_what_a_walk_in_place_reads(sphere_surface):
    """The Gabor pass reads the taps off a chart from the walk table the passes share;
    each sample's 2K-1 taps must read exactly what ``sample_near`` (the walk done where
    the tap is read) gives, also across the atlas's seams."""
    from hairstudio.stages.orientation import direction_texture as dt
    from hairstudio.stages.orientation.gabor import tangent_bank
    from hairstudio.stages.orientation.surface_lookup import build_lookup, sample_near

    surface = sphere_surface
    texel = texel_size(surface.mesh, SIZE)
    spacing = 2.0 * texel  # taps reach 17 texels: many leave their chart
    lookup = build_lookup(surface.mesh, SIZE)
    rows, cols, _ = dt.sample_texels(surface.face_id, lookup.chart, 1)
    faces = surface.face_id[rows, cols].astype(np.int64)
    texel_chart = np.where(surface.face_id >= 0, lookup.chart[np.maximum(surface.face_id, 0)],
                           -1).astype(np.int32)
    positions = np.ascontiguousarray(surface.positions, dtype=np.float64)
    t, b = dt.tangent_frames(surface.normals[rows, cols])
    steps = spacing * np.stack([np.einsum("nij,nj->ni", lookup.to_texel[faces], t),
                                np.einsum("nij,nj->ni", lookup.to_texel[faces], b)], axis=1)
    tables = (positions, texel_chart, lookup.origin, lookup.to_bary, lookup.texel_origin,
              lookup.to_texel, lookup.adjacency)
    angles, taps, weights = tangent_bank()
    offsets, walks = dt._tap_walks(rows, cols, faces, t, b, steps, *tables, spacing, taps)
    assert len(walks) > 0.05 * len(rows) * (2 * len(taps) - 1)  # seams are crossed
    signal = np.random.default_rng(3).random((SIZE, SIZE)).astype(np.float32)
    phi, spread, peak = dt._tangent_gabor(rows, cols, steps, texel_chart, offsets, walks,
                                          signal, taps, weights, angles)
    picked = np.random.default_rng(4).choice(len(rows), 60, replace=False)
    for s in picked:
        values = []
        r, c, face = rows[s], cols[s], faces[s]
        for k, (i, j) in enumerate(taps):
            offset = spacing * (i * t[s] + j * b[s])
            dx, dy = i * steps[s, 0] + j * steps[s, 1]
            value = sample_near(signal, c + dx, r + dy, *(positions[r, c] + offset), face,
                                texel_chart[r, c], texel_chart, *tables[2:])
            if k > 0:
                value += sample_near(signal, c - dx, r - dy, *(positions[r, c] - offset), face,
                                     texel_chart[r, c], texel_chart, *tables[2:])
            values.append(value)
        responses = np.abs(weights.astype(np.float64) @ np.array(values))
        assert peak[s] == pytest.approx(responses.max(), rel=1e-5, abs=1e-9)
