"""Shape stages: the visual hull and its carving, smoothing, deformation to masks, clipping.

Small images (200x200 at 500 px/m, 2 mm pixels) and coarse grids keep the file fast; the
reference head is built once per process.
"""

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.pipeline import drain
from hairstudio.core.volume import Volume
from hairstudio.head import HeadModel
from hairstudio.render import render_mesh_depth, render_mesh_mask
from hairstudio.stages.shape.clip import ClipParams, clip_shape
from hairstudio.stages.shape.deform import DeformParams, deform_to_masks
from hairstudio.stages.shape.smooth import smooth_occupancy
from shapes import box_mesh, icosphere

from hairstudio.stages.shape.visual_hull import carve, visual_hull

VIEWS = ("front", "back", "left", "right")
SCALE = 500.0   # pixels per metre
SIZE = 200      # pixels

# A box of "hair" over the top of the reference head (x ±0.075, crown y 0.12, z ±0.1).
HAIR_LOWER = np.array([-0.09, 0.0, -0.11])
HAIR_UPPER = np.array([0.09, 0.16, 0.10])


# --- helpers ---------------------------------------------------------------------------



def standard_cameras(scale: float = SCALE, size: int = SIZE) -> dict:
    return {name: Camera.standard(name, scale, (0.0, 0.0, 0.0), size, size) for name in VIEWS}


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def mean_mask_iou(mesh: TriangleMesh, masks: dict, cameras: dict) -> float:
    return float(np.mean([mask_iou(render_mesh_mask(mesh, cameras[n]), masks[n]) for n in masks]))


def in_box(points, lower, upper) -> np.ndarray:
    return np.all((points >= lower) & (points <= upper), axis=1)


def face_centroids(mesh: TriangleMesh) -> np.ndarray:
    return mesh.vertices[mesh.faces].mean(axis=1)


def box_occupancy(spacing: float, lower_index, upper_index, shape) -> Volume:
    """An occupancy volume with ones on voxels lower_index <= (i, j, k) < upper_index."""
    values = np.zeros(shape, dtype=np.float32)
    values[tuple(slice(a, b) for a, b in zip(lower_index, upper_index))] = 1.0
    return Volume(values, np.zeros(3), spacing)


# --- fixtures --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


@pytest.fixture(scope="module")
def cameras():
    return standard_cameras()


@pytest.fixture(scope="module")
def box_masks(cameras):
    hair = box_mesh(HAIR_LOWER, HAIR_UPPER)
    return {name: render_mesh_mask(hair, camera) for name, camera in cameras.items()}


@pytest.fixture(scope="module")
def hull(box_masks, cameras, head):
    return visual_hull(box_masks, cameras, head, voxel_count=48)


@pytest.fixture(scope="module")
def hull_mesh(hull):
    return smooth_occupancy(hull, 40, 0.03)


# --- helpers are what they claim -------------------------------------------------------

def test_helper_meshes_are_closed_and_outward():
    box = box_mesh(HAIR_LOWER, HAIR_UPPER)
    assert box.is_watertight()
    assert box.volume() == pytest.approx(np.prod(HAIR_UPPER - HAIR_LOWER), rel=1e-12)
    # Every face normal points away from the box centre.
    outward = face_centroids(box) - 0.5 * (HAIR_LOWER + HAIR_UPPER)
    assert (np.einsum("ij,ij->i", box.face_normals(), outward) > 0).all()

    sphere = icosphere(0.07)
    assert sphere.n_faces == 1280 and sphere.is_watertight()
    assert np.allclose(np.linalg.norm(sphere.vertices, axis=1), 0.07)
    assert sphere.volume() == pytest.approx(4 / 3 * np.pi * 0.07 ** 3, rel=0.02)


# --- visual hull -----------------------------------------------------------------------

def test_visual_hull_of_a_box_is_the_box_minus_the_head(hull, head):
    assert hull.values.dtype == np.float32
    assert set(np.unique(hull.values).tolist()) <= {0.0, 1.0}
    # voxel_count voxels along the longest side of the carved extent (give or take margins).
    assert 0.2 / 60 < hull.spacing < 0.45 / 40
    # The grid holds the whole box.
    assert (hull.origin <= HAIR_LOWER).all() and (hull.upper >= HAIR_UPPER).all()

    points = hull.grid_points()
    expected = in_box(points, HAIR_LOWER, HAIR_UPPER)
    expected[expected] = head.signed_distance(points[expected]) > 0.0
    occupied = hull.values.reshape(-1) > 0.5
    iou = (expected & occupied).sum() / (expected | occupied).sum()
    # Measured: 0.9987 (12 extra voxels of 8891, none missing).
    assert iou > 0.95, f"voxel IoU {iou:.4f}"
    # Hidden by the head in every view, the head's interior is carved away by the head test;
    # the few voxels outside the box (measured: 12) are centres a fraction of a millimetre off
    # the head's surface that the 2 mm pixels cannot tell from it.
    outside_box = occupied & ~in_box(points, HAIR_LOWER, HAIR_UPPER)
    assert outside_box.sum() < 0.005 * occupied.sum()
    assert head.signed_distance(points[outside_box]).max() < 1e-3


def test_visual_hull_never_occupies_the_head(hull, head):
    occupied = hull.grid_points()[hull.values.reshape(-1) > 0.5]
    distance = head.signed_distance(occupied)
    # The hull tests the head with a 2 mm distance grid; allow 0.1 mm of interpolation error
    # (measured worst: -0.007 mm).
    assert distance.min() > -1e-4, f"voxel {distance.min() * 1000:.3f} mm inside the head"


def test_carve_keeps_hair_hidden_behind_the_head_and_drops_points_before_the_face(cameras, head):
    head_depths = {name: render_mesh_depth(head.mesh, camera) for name, camera in cameras.items()}
    # Hair is seen everywhere except where the front photo shows the head (the face hides it).
    masks = {name: np.ones((SIZE, SIZE), dtype=bool) for name in VIEWS}
    masks["front"] = ~np.isfinite(head_depths["front"])

    x, y = 0.001, 0.051     # off pixel-centre ties; on the forehead in the front view
    front, back = cameras["front"], cameras["back"]
    u, v = np.rint(front.project([[x, y, 0.0]])[0]).astype(int)
    assert not masks["front"][v, u] and np.isfinite(head_depths["front"][v, u])
    face_z = -float(head_depths["front"][v, u])            # front depth is -z
    bu, bv = np.rint(back.project([[x, y, 0.0]])[0]).astype(int)
    back_z = float(head_depths["back"][bv, bu])             # back depth is +z

    behind_head = [x, y, back_z - 0.005]       # 5 mm behind the back of the head
    inside_head = [x, y, 0.5 * (face_z + back_z)]
    before_face = [x, y, face_z + 0.005]       # 5 mm in front of the forehead
    beside_head = [0.12, y, 0.0]               # the front view sees it off the head, in the mask
    points = np.array([behind_head, inside_head, before_face, beside_head])
    distance = head.signed_distance(points)
    assert distance[[0, 2, 3]].min() > 0.003 and distance[1] < -0.03   # the set-up is right

    allowed = carve(points, masks, cameras, head_depths)
    assert allowed.tolist() == [True, True, False, True]

    # Every view must allow a point: take the hidden point out of the left mask.
    lu, lv = np.rint(cameras["left"].project([behind_head])[0]).astype(int)
    masks["left"] = masks["left"].copy()
    masks["left"][lv, lu] = False
    assert carve(points, masks, cameras, head_depths).tolist() == [False, True, False, True]
    # A point projecting outside an image is never hair.
    assert not carve(np.array([[1.0, y, 0.0]]), masks, cameras, head_depths)[0]


# --- smooth ----------------------------------------------------------------------------

# 25 x 20 x 15 voxels of 4 mm: a 10 x 8 x 6 cm box.
BOX_SPACING = 0.004
BOX_FROM, BOX_TO, BOX_SHAPE = (3, 4, 5), (28, 24, 20), (31, 28, 25)


def test_smooth_box_occupancy_is_closed_outward_and_keeps_its_volume():
    occupancy = box_occupancy(BOX_SPACING, BOX_FROM, BOX_TO, BOX_SHAPE)
    mesh = smooth_occupancy(occupancy, 40, 0.03)
    assert mesh.is_watertight()
    assert mesh.volume() > 0
    # The 0.5 level of a box of voxels lies half a voxel outside its outer voxel centres.
    lower = BOX_SPACING * (np.array(BOX_FROM) - 0.5)
    upper = BOX_SPACING * (np.array(BOX_TO) - 0.5)
    box_volume = float(np.prod(upper - lower))
    # Measured: 0.976 of the box.
    assert mesh.volume() == pytest.approx(box_volume, rel=0.15)
    assert mesh.volume() < box_volume           # blurring rounds edges off, adds nothing
    low, high = mesh.bounds()
    # Face centres stay put (the box's faces are flat); one output voxel (2.6 mm) of slack.
    cell = 0.104 / 40
    assert np.allclose(low, lower, atol=cell) and np.allclose(high, upper, atol=cell)
    # Outward: faces in the middle of the box's +x side face +x.
    centroids = face_centroids(mesh)
    middle = 0.5 * (lower + upper)
    on_plus_x = ((np.abs(centroids[:, 0] - upper[0]) < 0.002) & (np.abs(centroids[:, 1] - middle[1]) < 0.02)
                 & (np.abs(centroids[:, 2] - middle[2]) < 0.015))
    assert on_plus_x.sum() > 50
    assert (mesh.face_normals()[on_plus_x, 0] > 0.99).all()


def test_smooth_larger_sigma_rounds_corners_more():
    occupancy = box_occupancy(BOX_SPACING, BOX_FROM, BOX_TO, BOX_SHAPE)
    corner = BOX_SPACING * (np.array(BOX_TO) - 0.5)
    volumes, corner_gaps = [], []
    for sigma_fraction in (0.0, 0.01, 0.03, 0.05, 0.08):
        mesh = smooth_occupancy(occupancy, 40, sigma_fraction)
        assert mesh.is_watertight() and mesh.volume() > 0
        volumes.append(mesh.volume())
        corner_gaps.append(np.linalg.norm(mesh.vertices - corner, axis=1).min())
    # Measured ratios to the box: 0.995, 0.994, 0.986, 0.976, 0.946, 0.879 (sigma 0 .. 0.08).
    assert np.all(np.diff(volumes) < 0), volumes
    assert np.all(np.diff(corner_gaps[1:]) > 0), corner_gaps


# --- deform ----------------------------------------------------------------------------

def test_deform_fits_a_small_sphere_to_the_masks_of_a_larger_one():
    cameras = standard_cameras(size=120)
    target = icosphere(0.08, subdivisions=4)
    masks = {name: render_mesh_mask(target, camera) for name, camera in cameras.items()}
    start = icosphere(0.07, subdivisions=3)
    before = mean_mask_iou(start, masks, cameras)

    deformed = drain(deform_to_masks(start, masks, cameras, DeformParams()))

    after = mean_mask_iou(deformed, masks, cameras)
    # Measured: 0.764 before, 0.968 after.
    assert before < 0.8
    assert after > 0.9 and after > before + 0.15, (before, after)
    assert isinstance(deformed, TriangleMesh)
    assert np.array_equal(deformed.faces, start.faces)
    assert deformed.is_watertight() and deformed.volume() > 0
    assert np.isfinite(deformed.vertices).all()
    # It grew toward radius 0.08 and stayed round (measured radii 0.078 .. 0.086).
    radius = np.linalg.norm(deformed.vertices, axis=1)
    assert abs(radius.mean() - 0.08) < 0.004
    assert radius.min() > 0.072 and radius.max() < 0.09
    # The input mesh is not modified.
    assert np.allclose(np.linalg.norm(start.vertices, axis=1), 0.07)


def test_deform_leaves_a_mesh_that_matches_the_masks_nearly_unchanged():
    cameras = standard_cameras(size=120)
    sphere = icosphere(0.08, subdivisions=3)
    masks = {name: render_mesh_mask(sphere, camera) for name, camera in cameras.items()}
    deformed = drain(deform_to_masks(sphere, masks, cameras, DeformParams()))
    # A pixel is 2 mm. Measured: 2.4 mm mean and 5.5 mm largest movement, IoU 1.0 -> 0.986:
    # the vertices near a silhouette (|normal . view| < 0.35, up to 2.5 px inside it) are
    # snapped to the contour too, which pushes them out.
    movement = np.linalg.norm(deformed.vertices - sphere.vertices, axis=1)
    assert movement.mean() < 0.003 and movement.max() < 0.007
    assert mean_mask_iou(deformed, masks, cameras) > 0.98
    assert deformed.is_watertight()


# --- clip ------------------------------------------------------------------------------

def test_clip_removes_the_faces_on_the_head(hull_mesh, head, box_masks, cameras):
    params = ClipParams()
    assert hull_mesh.is_watertight()
    outer = clip_shape(hull_mesh, head, box_masks, cameras, params)
    assert 0 < outer.n_faces < hull_mesh.n_faces

    # No kept face lies on the head (0.5 mm slack: the clip reads a 2 mm distance grid;
    # measured nearest: 5.8 mm).
    kept_distance = head.signed_distance(face_centroids(outer))
    assert kept_distance.min() > params.head_margin - 5e-4

    # The removed faces are those on the head: of the hull's faces within 4 mm of it, the
    # clip keeps none; of its outward faces 2 cm or more off it, it keeps all.
    centroids = face_centroids(hull_mesh)
    distance = head.signed_distance(centroids)
    outward = centroids - head.centre
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    facing = np.einsum("ij,ij->i", hull_mesh.face_normals(), outward)
    kept_keys = {tuple(c) for c in np.round(face_centroids(outer), 9)}
    kept = np.array([tuple(c) in kept_keys for c in np.round(centroids, 9)])
    assert kept.sum() == outer.n_faces
    on_head = distance < 0.004
    far_outward = (distance > 0.02) & (facing > 0.3)
    assert on_head.sum() > 1000 and far_outward.sum() > 1000
    assert not kept[on_head].any()
    # The outer faces are kept but for those the hair-face clip takes: where the blurred
    # shape bulges below the box's masks in front of the forehead.
    assert kept[far_outward].mean() > 0.95
    # Measured: 6490 of 10056 faces kept, 72% of the area.
    assert 0.5 < outer.face_areas().sum() / hull_mesh.face_areas().sum() < 0.9
    # The kept faces are exactly the hull's faces (same vertices), not new geometry.
    assert np.allclose(np.sort(outer.vertices, axis=0),
                       np.sort(np.unique(hull_mesh.vertices[hull_mesh.faces[kept]].reshape(-1, 3),
                                         axis=0), axis=0))
