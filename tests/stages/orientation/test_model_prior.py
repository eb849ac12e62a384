"""The root-to-tip prior from the retrieved model's strands (``OrientParams.prior``).

A sphere stands in for G, textured with stripes along its meridians (undirected, as
the photos give them); the truth is hair tied at the top, as in a high bun: it runs *up*
the sides into the tie. The growth prior says "down" there, the retrieved model's
strands (meridians drawn root to tip, bottom to top) say "up".
"""

import numpy as np
import pytest
from shapes import icosphere

from hairstudio.core.camera import Camera
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.pipeline import drain
from hairstudio.core.strands import Strands
from hairstudio.head import HeadModel
from hairstudio.render import rasterize_uv, texel_normals, texel_positions
from hairstudio.stages.orientation.model_prior import (carry_points, model_prior_field,
                                                       strand_segments)
from hairstudio.stages.orientation.orient import Orient, OrientParams
from hairstudio.stages.orientation.surface_lookup import texel_size
from hairstudio.stages.shape.retrieve import HairModel
from hairstudio.stages.surface.remesh import Surface, uv_atlas
from hairstudio.stages.surface.synthesize import HairTexture

SIZE = 192
CENTRE = np.array([0.0, 0.1, 0.0])
RADIUS = 0.1
UP = np.array([0.0, 1.0, 0.0])


@pytest.fixture(scope="module")
def sphere():
    mesh = uv_atlas(icosphere(RADIUS, 4, centre=tuple(CENTRE)), SIZE, max_chart_area=0.01)
    face_id, bary = rasterize_uv(mesh, SIZE)
    surface = Surface(mesh, face_id, texel_positions(mesh, face_id, bary),
                      texel_normals(mesh, face_id, bary))
    texel = texel_size(mesh, SIZE)
    relative = surface.positions.astype(np.float64) - CENTRE
    longitude = np.arctan2(relative[..., 2], relative[..., 0])
    grey = 128 + 90 * np.cos(np.round(2 * np.pi * RADIUS / (6 * texel)) * longitude)
    color = np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    texture = HairTexture(color=color, covered=surface.valid.copy(), seen=surface.valid.copy())
    return surface, texture, texel


def tied_at_the_top(shift=(0.0, 0.0, 0.0), count: int = 72) -> Strands:
    """Meridians just outside the sphere, root below the equator, tip near the top pole."""
    latitude = np.radians(np.arange(-50.0, 86.0, 3.0))
    lines = []
    for longitude in np.linspace(0.0, 2 * np.pi, count, endpoint=False):
        ring = np.stack([np.cos(latitude) * np.cos(longitude), np.sin(latitude),
                         np.cos(latitude) * np.sin(longitude)], axis=1)
        lines.append(CENTRE + 1.01 * RADIUS * ring + np.asarray(shift))
    return Strands.from_list(lines)


def directions(sphere, params, **shape):
    surface, texture, _ = sphere
    camera = Camera.standard("front", 2000.0, tuple(CENTRE), 500, 500)
    inputs = {"surface": surface, "texture": texture, "capture": None, "masks": None,
              "cameras": {"front": camera}, "head": HeadModel.reference(), **shape}
    return drain(Orient().run(inputs, params))


def share_up(sphere, result) -> float:
    """Share of the texels on the sphere's sides (away from the poles) that point up."""
    surface = sphere[0]
    side = surface.valid & (np.abs(surface.normals[..., 1]) < 0.5) & (result.confidence > 0)
    return float((result.direction[side] @ UP > 0.5).mean())


def test_model_strands_recover_hair_tied_at_the_top(sphere):
    texel = sphere[2]
    base = dict(pixel_spacing=texel, sample_spacing=texel)
    model = HairModel("tied", None, tied_at_the_top())
    growth = directions(sphere, OrientParams(prior="growth", **base), model=model)
    assert share_up(sphere, growth) < 0.05        # the growth prior: down, the wrong way
    assert growth.stats["model_prior_share"] == 0
    result = directions(sphere, OrientParams(**base), model=model)
    assert share_up(sphere, result) > 0.95        # the model's strands: up into the tie
    assert result.stats["prior"] == "model" and result.stats["model_prior_share"] > 0.8
    # A model without strands (the visual hull) falls back on the growth prior.
    hull = directions(sphere, OrientParams(**base), model=HairModel("visual-hull", None))
    assert share_up(sphere, hull) < 0.05
    # The user's stroke (down, on the front) is still a hard constraint against the model.
    stroke = (("front", ((250.0, 180.0), (250.0, 320.0))),)
    stroked = directions(sphere, OrientParams(strokes=stroke, **base), model=model)
    down = stroked.direction[stroked.stroke_texels] @ UP
    assert stroked.stroke_texels.sum() > 20 and (down < -0.5).all()


def test_the_deformation_carries_the_model_onto_the_surface(sphere):
    # The model sits 30 cm to the side (beyond the prior's reach); G_MC sat there too, and
    # the deformation moved it onto the sphere: the carried strands decide again.
    texel = sphere[2]
    shift = np.array([0.3, 0.0, 0.0])
    model = HairModel("tied", None, tied_at_the_top(shift))
    params = OrientParams(pixel_spacing=texel, sample_spacing=texel)
    sphere_mesh = icosphere(RADIUS * 1.05, 3, centre=tuple(CENTRE))
    smoothed = TriangleMesh(sphere_mesh.vertices + shift, sphere_mesh.faces)
    uncarried = directions(sphere, params, model=model)
    assert share_up(sphere, uncarried) < 0.05
    carried = directions(sphere, params, model=model, smoothed=smoothed, deformed=sphere_mesh)
    assert share_up(sphere, carried) > 0.95


def test_carry_and_fallback_numbers():
    mesh = icosphere(0.1, 2)
    moved = TriangleMesh(mesh.vertices * 1.2 + [0.0, 0.01, 0.0], mesh.faces)
    points = np.random.default_rng(0).normal(size=(50, 3)) * 0.05
    # A pure translation is carried exactly; a scaling about the centre nearly so.
    shifted = TriangleMesh(mesh.vertices + [0.02, 0.0, 0.0], mesh.faces)
    assert np.allclose(carry_points(points, mesh, shifted), points + [0.02, 0.0, 0.0])
    on_surface = mesh.vertices[:20] * 0.999
    assert np.abs(carry_points(on_surface, mesh, moved) - (on_surface * 1.2 + [0, 0.01, 0])).max() < 2e-3
    midpoints, tangents = strand_segments(Strands.from_list([[[0, 0, 0], [0, 0.01, 0], [0, 0.02, 0]]]))
    assert np.allclose(tangents, UP) and np.allclose(midpoints[:, 1], [0.005, 0.015])
    positions = np.array([[0.0, 0.01, 0.0], [0.2, 0.0, 0.0]])
    fallback = np.tile([0.0, -1.0, 0.0], (2, 1))
    prior, share = model_prior_field(positions, midpoints, tangents, fallback, radius=0.01)
    assert share[0] > 0.8 and prior[0] @ UP > 0.6   # on the strand: the strand's way
    assert share[1] == 0 and np.allclose(prior[1], fallback[1])   # far: the fallback
