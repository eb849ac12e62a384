"""The hair-flow field that turns the synthesis's tangent frames (synthesis/flow.py), on a
plane seen by an orthographic camera where the strands' direction is known."""

from types import SimpleNamespace

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.capture import Capture, View
from hairstudio.stages.surface.synthesis.flow import flow_tensors, image_orientation, turned_frames
from hairstudio.stages.surface.synthesis.frames import tangent_frames
from hairstudio.stages.surface.synthesis.sources import frame_map, turn_frames, view_geometry
from shapes import box_mesh
from test_synthesis import SCALE, SIZE, plane_mesh


def stripes(angle_degrees: float, period: float = 6.0) -> np.ndarray:
    """(SIZE, SIZE, 3) uint8 stripes running at ``angle`` from the image's +u axis (v down)."""
    v, u = np.mgrid[0:SIZE, 0:SIZE].astype(np.float64)
    angle = np.radians(angle_degrees)
    across = -np.sin(angle) * u + np.cos(angle) * v
    grey = 127.5 + 100 * np.sin(2 * np.pi * across / period)
    return np.repeat(grey[..., None], 3, axis=2).astype(np.uint8)


def undirected_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Degrees between lines along unit vectors a and b, in [0, 90]."""
    return np.degrees(np.arccos(np.clip(np.abs((a * b).sum(-1)), 0, 1)))


@pytest.mark.parametrize("angle", [0.0, 30.0, 90.0, 135.0])
def test_image_orientation_runs_along_the_stripes(angle):
    direction, coherence = image_orientation(stripes(angle))
    inner = (slice(20, -20), slice(20, -20))
    expected = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
    assert undirected_angle(direction[inner], expected).max() < 2.0
    assert coherence[inner].min() > 0.9


def test_turned_frames_are_the_papers_turned_to_the_flow():
    normals = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.9, np.sqrt(0.19)]])
    paper = tangent_frames(normals)
    rng = np.random.default_rng(0)
    flows = rng.normal(size=(3, 3))
    flows -= (flows * normals).sum(1, keepdims=True) * normals
    flows /= np.linalg.norm(flows, axis=1, keepdims=True)
    rows, cols = np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2])
    tensors = flows[:, rows] * flows[:, cols]
    frames = turned_frames(normals, tensors)
    for frame, normal, flow, old in zip(frames, normals, flows, paper):
        assert np.allclose(frame @ frame.T, np.eye(3), atol=1e-9)
        assert np.allclose(np.linalg.det(frame), 1.0)
        assert np.allclose(frame[2], normal)
        assert undirected_angle(frame[1], flow) < 1e-6      # b follows the flow
        assert frame[1] @ old[1] >= 0                       # on the side of the paper's b
    # no direction in the tensor: the paper's frame
    assert np.allclose(turned_frames(normals, np.zeros((3, 6))), paper)
    # the flow along the paper's b: the paper's frame
    down = paper[:, 1]
    assert np.allclose(turned_frames(normals, down[:, rows] * down[:, cols]), paper)


@pytest.mark.parametrize("angle", [20.0, 70.0])
def test_flow_follows_the_photos_strands_and_turns_the_frame_maps(angle):
    mesh = plane_mesh(0.0)
    camera = Camera.standard("front", SCALE, (0.0, 0.0, 0.0), SIZE, SIZE)
    photo = stripes(angle)
    mask = np.ones((SIZE, SIZE), bool)
    mask[:, SIZE // 2:] = False                     # the right half is not hair: no data
    capture = Capture((View("front", camera, photo, mask),))
    box = box_mesh((-0.01, -0.01, -0.5), (0.01, 0.01, -0.48))
    head = SimpleNamespace(mesh=box, occluder=box)
    geometry = {"front": view_geometry(mesh, head, camera)}
    normals = mesh.vertex_normals()
    tensors = flow_tensors(mesh.vertices, normals, mesh.faces, capture, {"front": mask},
                           {"front": camera}, geometry, smoothness=4.0, prior_weight=0.05)
    frames = turned_frames(normals, tensors)
    # The stripes' 3D direction: image (cos, sin) with v down is world (cos, -sin, 0).
    strands = np.array([np.cos(np.radians(angle)), -np.sin(np.radians(angle)), 0.0])
    u = camera.project(mesh.vertices)[:, 0]
    seen = u < SIZE / 2 - 8
    assert undirected_angle(frames[seen, 1], strands).max() < 5.0
    # Far from any data the flow falls back to the paper's down-the-slope axis.
    far = u > SIZE / 2 + 40
    assert far.any()
    assert undirected_angle(frames[far, 1], tangent_frames(normals[far])[:, 1]).mean() < 25.0
    # The frame map is turned the same way: its bitangent is the strands' image direction.
    turned = turn_frames(geometry["front"], mesh, camera, tensors)
    plain, _, _ = frame_map(mesh, camera)
    assert np.allclose(plain, geometry["front"].frames)
    # The numba pass makes the frames frame_map makes from the interpolated tensors.
    expected_map, _, _ = frame_map(mesh, camera, tensors)
    assert np.allclose(turned.frames, expected_map, atol=1e-3)
    assert not np.allclose(turned.frames, plain, atol=1e-3)
    inner = turned.frames[30:90, 22:50]
    b_image = inner[..., 2:4].reshape(-1, 2)
    b_image /= np.linalg.norm(b_image, axis=1, keepdims=True)
    expected = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
    assert undirected_angle(b_image, expected).max() < 5.0


def test_turned_frames_keep_the_true_field_exact_and_turn_the_patches():
    """With the layout's frames and the frame maps turned by the same flow, the true field
    (back-projection, no rotation) still reads every target patch exactly from the photo,
    and propagation through the turned frames is exact; a frame turned on one side only
    reads a rotated patch."""
    from hairstudio.stages.surface.synthesis import patchmatch
    from hairstudio.stages.surface.synthesis.patches import patch_layout
    from hairstudio.stages.surface.synthesis.sources import source_stack
    from test_synthesis import PATCH, scene, targets_of

    case = scene(0.0)
    strands = np.array([np.cos(0.7), np.sin(0.7), 0.0])
    rows, cols = np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2])
    tensor = strands[rows] * strands[cols]
    grid = plane_mesh(0.0, half=0.055, step=0.006)
    normals = grid.vertex_normals()
    turned = turned_frames(normals, np.tile(tensor, (len(normals), 1)))
    pixel = 2 * 0.006 / PATCH

    def costs(layout_frames, mesh_tensors):
        layout = patch_layout(grid.vertices, normals, grid.faces, case.texel_xyz,
                              case.texel_normal, pixel, PATCH, layout_frames)
        box = box_mesh((-0.01, -0.01, -0.5), (0.01, 0.01, -0.48))
        geometry = view_geometry(case.mesh, SimpleNamespace(mesh=box, occluder=box), case.camera)
        if mesh_tensors:
            geometry = turn_frames(geometry, case.mesh, case.camera,
                                   np.tile(tensor, (case.mesh.n_vertices, 1)))
        sources = source_stack(case.capture, {"front": np.ones((SIZE, SIZE), bool)},
                               {"front": case.camera}, {"front": geometry}, case.texel_xyz,
                               case.texel_normal, 1.0 / SCALE)
        targets, weights, totals = targets_of(layout, sources.texel_photo[0])
        nnf = case.camera.project(layout.vertices)[None].astype(np.float64)
        zero, one = np.zeros((1, layout.n_vertices)), np.ones((1, layout.n_vertices))
        cost = np.zeros((1, layout.n_vertices))
        patchmatch.patch_costs(sources.images, sources.frame_maps, sources.valid, sources.sizes,
                               pixel, layout.offsets, targets, weights, totals, nnf, zero, one,
                               np.zeros((1, layout.n_vertices), bool), cost)
        inner = np.abs(layout.vertices[:, :2]).max(axis=1) < 0.035
        return cost[0][inner], layout, sources

    paper, _, _ = costs(None, False)
    exact, layout, sources = costs(turned, True)
    one_sided, _, _ = costs(None, True)
    assert np.median(exact) < 1.2 * np.median(paper)
    assert np.median(one_sided) > 3 * np.median(exact)
    # Propagation through the turned frames lands where the point projects.
    k, j = 40, 41
    dx, dy, dn = patchmatch.frame_offset(layout.vertices[j], layout.vertices, layout.frames, k)
    g_k = case.camera.project(layout.vertices[k][None])[0]
    g_j = patchmatch.propagated_pixel(sources.frame_maps, sources.sizes, 0, g_k[0], g_k[1], 0.0,
                                      1.0, dx, dy, dn)
    assert np.allclose(g_j, case.camera.project(layout.vertices[j][None])[0], atol=1e-3)
