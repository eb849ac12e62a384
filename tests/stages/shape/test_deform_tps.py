"""``deform`` as in the paper (Sec. 4.1.3): contour correspondences, thin-plate-spline warps,
Eq. 2, the push out of the head, and the visible masks it is measured with.

Images are small (200x200 at 500 px/m, 2 mm pixels) and meshes coarse to keep the file fast;
the reference head is built once per process.
"""

import cv2
import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.pipeline import drain
from hairstudio.head import HeadModel
from hairstudio.io.cameras_file import read_cameras
from hairstudio.render import render_mesh_mask
from hairstudio.resources import sample_dir
from hairstudio.stages.shape.contours import (
    ContourWarp,
    align_closed_contours,
    contour_correspondences,
    match_closed_contours,
    outer_contour,
    resample_closed_contour,
    signed_area,
)
from hairstudio.stages.shape.deform import (
    Deform,
    DeformParams,
    deform_to_masks,
    encloses,
    mesh_mask_with_head,
    push_out_of_head,
    visible_mesh_mask,
)
from hairstudio.stages.shape.smooth import smooth_occupancy
from shapes import icosphere
from hairstudio.stages.shape.visual_hull import visual_hull

VIEWS = ("front", "back", "left", "right")
SCALE = 500.0   # pixels per metre
SIZE = 200      # pixels


# --- helpers ---------------------------------------------------------------------------

def ellipsoid(radii, subdivisions: int = 4, centre=(0.0, 0.0, 0.0)) -> TriangleMesh:
    unit = icosphere(1.0, subdivisions)
    return TriangleMesh(unit.vertices * np.asarray(radii, dtype=np.float64)
                        + np.asarray(centre, dtype=np.float64), unit.faces)


def standard_cameras(scale: float = SCALE, size: int = SIZE) -> dict:
    return {name: Camera.standard(name, scale, (0.0, 0.0, 0.0), size, size) for name in VIEWS}


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def visible_ious(mesh, masks, cameras, head_mesh=None) -> dict:
    return {name: iou(visible_mesh_mask(mesh, cameras[name], head_mesh), masks[name]) for name in masks}


def circle(radius: float, count: int = 720, centre=(100.0, 100.0), phase: float = 0.0) -> np.ndarray:
    angle = phase + np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    return np.asarray(centre) + radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)


def distance_to_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(N,) distance of each point to a closed polygon, pixels."""
    start, end = polygon, np.roll(polygon, -1, axis=0)
    edge = end - start
    t = np.clip(np.einsum("pmk,mk->pm", points[:, None, :] - start[None], edge)
                / np.maximum((edge ** 2).sum(axis=1), 1e-12), 0.0, 1.0)
    nearest = start[None] + t[..., None] * edge[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


def disc_mask(radius_u: float, radius_v: float, centre=(99.5, 99.5), size: int = SIZE) -> np.ndarray:
    v, u = np.mgrid[0:size, 0:size]
    return ((u - centre[0]) / radius_u) ** 2 + ((v - centre[1]) / radius_v) ** 2 <= 1.0


# --- fixtures --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


@pytest.fixture(scope="module")
def cameras():
    return standard_cameras()


# --- contours and correspondences ------------------------------------------------------

def test_resampling_is_even_by_arc_length():
    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    points = resample_closed_contour(square, 8)
    assert np.allclose(points, [[0, 0], [2, 0], [4, 0], [4, 2], [4, 4], [2, 4], [0, 4], [0, 2]])
    # A traced contour with uneven vertex spacing comes out evenly spaced.
    uneven = circle(30.0, 360)[np.r_[0:180:1, 180:360:6]]
    spacing = np.linalg.norm(np.diff(resample_closed_contour(uneven, 100), axis=0), axis=1)
    assert spacing.std() < 0.02 * spacing.mean()


def test_arc_length_alignment_of_a_shifted_scaled_circle():
    source = circle(30.0)
    # Another start, the other orientation, scaled and shifted: the same angles must pair up.
    target = circle(42.0, 1000, centre=(107.0, 95.0), phase=1.234)[::-1]
    source_points, target_points = align_closed_contours(source, target, 120)
    assert source_points.shape == target_points.shape == (120, 2)
    expected = (source_points - 100.0) * (42.0 / 30.0) + [107.0, 95.0]
    # The shift is searched on an 8x finer target: off by at most 1/16 of the 2.2 px spacing.
    assert np.abs(target_points - expected).max() < 0.2
    assert signed_area(source_points) * signed_area(target_points) > 0


def test_matched_correspondences_of_a_scaled_circle_are_radial():
    source_points, target_points = match_closed_contours(circle(30.0), circle(40.0, phase=0.5)[::-1], 100)
    source_angle = np.arctan2(*(source_points - 100.0).T[::-1])
    target_angle = np.arctan2(*(target_points - 100.0).T[::-1])
    assert np.abs(np.angle(np.exp(1j * (target_angle - source_angle)))).max() < np.radians(2.0)
    assert np.allclose(np.linalg.norm(target_points - 100.0, axis=1), 40.0, atol=0.05)


def test_matched_correspondences_skip_a_wisp_that_slides_arc_length_ones():
    # The mask's contour has a thin wisp (60 px out and back) at the bottom; the mesh's not.
    source = circle(40.0)
    mask = disc_mask(40.0, 40.0)
    mask[139:200, 98:101] = True
    target = outer_contour(mask)
    _, arc_targets = align_closed_contours(source, target, 120)
    source_points, matched_targets = match_closed_contours(source, target, 120)
    arc_error = distance_to_polygon(arc_targets, source).max()
    on_circle = np.abs(np.linalg.norm(matched_targets - 99.5, axis=1) - 40.0) < 2.0
    # Arc length slides every point; the matching keeps all but the wisp's base on the circle.
    assert arc_error > 5.0
    assert on_circle.mean() > 0.97
    away = np.abs(source_points[:, 0] - 99.5) > 10
    assert np.linalg.norm(matched_targets - source_points, axis=1)[away].max() < 1.5


def test_outer_contour_takes_the_largest_component_and_ignores_holes():
    mask = disc_mask(50.0, 50.0)
    mask[disc_mask(20.0, 20.0)] = False       # a hole: the face
    mask[5:15, 5:15] = True                   # a small island: a stray lock
    contour = outer_contour(mask)
    radius = np.linalg.norm(contour - 99.5, axis=1)
    assert radius.min() > 48.0 and radius.max() < 51.0
    assert outer_contour(np.zeros((10, 10), bool)).shape == (0, 2)
    empty = contour_correspondences(np.zeros((10, 10), bool), mask, 50)
    assert empty[0].shape == (0, 2)


@pytest.mark.parametrize("method", ["matched", "arc-length"])
def test_thin_plate_spline_maps_a_scaled_contour_onto_the_target(method):
    smoothing = DeformParams().warp_smoothing
    source_mask = disc_mask(40.0, 40.0)
    for radii in ((50.0, 50.0), (52.0, 46.0)):
        target_mask = disc_mask(*radii)
        source_points, target_points = contour_correspondences(source_mask, target_mask, 150, method)
        warp = ContourWarp(source_points, target_points, smoothing)
        # The whole traced source contour, not only the fitted points, lands on the target's.
        warped = warp(outer_contour(source_mask))
        assert distance_to_polygon(warped, outer_contour(target_mask)).max() < 1.0, radii
    # A uniform scaling is radial either way, and the warp inside is that scaling. (The
    # pixel staircase of the traced contours, unsmoothed, would move it by pixels.)
    warp = ContourWarp(*contour_correspondences(source_mask, disc_mask(50.0, 50.0), 150, method),
                       smoothing)
    inside = np.stack(np.meshgrid(np.linspace(75, 125, 6), np.linspace(75, 125, 6)), -1).reshape(-1, 2)
    assert np.abs(warp(inside) - (99.5 + (inside - 99.5) * 1.25)).max() < 0.5


# --- Eq. 2 -----------------------------------------------------------------------------

def test_deform_fits_a_sphere_to_the_masks_of_an_ellipsoid(cameras):
    target = ellipsoid((0.09, 0.08, 0.075))
    masks = {name: render_mesh_mask(target, camera) for name, camera in cameras.items()}
    start = ellipsoid((0.07, 0.07, 0.07), subdivisions=3)
    before = visible_ious(start, masks, cameras)

    deformed = drain(deform_to_masks(start, masks, cameras, DeformParams()))

    after = visible_ious(deformed, masks, cameras)
    # Measured: 0.68 front/back, 0.82 left/right before; 0.997 and 0.999 after.
    for name in VIEWS:
        assert after[name] >= 0.95 and after[name] > before[name] + 0.05, (name, before, after)
    assert np.array_equal(deformed.faces, start.faces)
    assert deformed.is_watertight() and deformed.volume() > 0
    # It took the ellipsoid's radii (a pixel is 2 mm).
    extent = deformed.vertices.max(axis=0) - deformed.vertices.min(axis=0)
    assert np.allclose(extent / 2, (0.09, 0.08, 0.075), atol=0.002), extent / 2
    assert np.allclose(np.linalg.norm(start.vertices, axis=1), 0.07)  # input untouched


def test_deform_leaves_a_matching_shape_in_place(cameras):
    # The masks of a finer mesh of the same ellipsoid: silhouettes a fraction of a pixel
    # apart (the coarse one's facets), IoU 0.995 / 0.998.
    fine = ellipsoid((0.09, 0.08, 0.075), subdivisions=5)
    masks = {name: render_mesh_mask(fine, camera) for name, camera in cameras.items()}
    shape = ellipsoid((0.09, 0.08, 0.075), subdivisions=3)
    deformed = drain(deform_to_masks(shape, masks, cameras, DeformParams()))
    movement = np.linalg.norm(deformed.vertices - shape.vertices, axis=1)
    # Measured: 0.27 mm mean, 0.48 mm largest (a pixel is 2 mm); IoU 0.999 / 1.0 after.
    assert movement.mean() < 0.001 and movement.max() < 0.002
    assert min(visible_ious(deformed, masks, cameras).values()) > 0.995
    # The very masks of the mesh give exactly nothing to do.
    own = {name: render_mesh_mask(shape, camera) for name, camera in cameras.items()}
    still = drain(deform_to_masks(shape, own, cameras, DeformParams()))
    assert np.abs(still.vertices - shape.vertices).max() < 1e-9
    assert deformed.is_watertight() and np.array_equal(deformed.faces, shape.faces)


def test_views_missing_their_mask_leave_a_well_posed_system(cameras):
    # Only the front view has hair: z is held by the Laplacian and the weak anchor alone.
    target = ellipsoid((0.09, 0.08, 0.07))
    masks = {"front": render_mesh_mask(target, cameras["front"]),
             "left": np.zeros((SIZE, SIZE), bool)}
    start = ellipsoid((0.07, 0.07, 0.07), subdivisions=3)
    deformed = drain(deform_to_masks(start, masks, cameras, DeformParams()))
    assert np.isfinite(deformed.vertices).all()
    assert iou(render_mesh_mask(deformed, cameras["front"]), masks["front"]) > 0.97
    assert np.abs(deformed.vertices[:, 2]).max() == pytest.approx(0.07, abs=0.005)


# --- the head ----------------------------------------------------------------------------

def test_visible_mesh_mask_hides_what_is_behind_the_head(cameras, head):
    camera = cameras["front"]
    behind = ellipsoid((0.05, 0.05, 0.02), subdivisions=2, centre=(0.0, 0.03, -0.2))
    in_front = ellipsoid((0.05, 0.05, 0.02), subdivisions=2, centre=(0.0, 0.03, 0.2))
    assert not visible_mesh_mask(behind, camera, head.mesh).any()
    assert np.array_equal(visible_mesh_mask(in_front, camera, head.mesh), render_mesh_mask(in_front, camera))
    assert np.array_equal(visible_mesh_mask(behind, camera, None), render_mesh_mask(behind, camera))


def test_push_out_leaves_every_point_a_millimetre_off_the_head(head):
    # The head alone: its closed neck end lies deep in the body (the body has its own test).
    head = head.without_body()
    rng = np.random.default_rng(1)
    # Points on, inside and just outside the head surface, and some far away.
    surface, _ = head.mesh.sample_surface(3000, rng)
    normals = head.mesh.face_normals()[_]
    points = np.concatenate([surface + rng.uniform(-0.006, 0.002, (3000, 1)) * normals,
                             rng.uniform(-0.3, 0.3, (500, 3)) + [0.0, 0.0, 0.5]])
    pushed = push_out_of_head(points, head, 0.001)
    distance = head.signed_distance(pushed)
    assert distance.min() > 0.001 - 1e-5, distance.min()
    far = head.signed_distance(points) > 0.0015
    assert np.array_equal(pushed[far], points[far])
    # Points go out the short way (measured: 8.2 mm at most for 6 mm deep, in a crease).
    assert np.linalg.norm(pushed - points, axis=1).max() < 0.01


def test_deform_of_a_shape_around_the_head_fits_and_stays_off_the_head(cameras, head):
    centre = head.centre
    # Hair: an ellipsoid around the cranium, seen where it is in front of the head (the front
    # mask has the face cut out, and it runs out at the neck). Start: a sphere that encloses
    # the head's centre, like G_MC with the head filled in, and cuts into the neck and face.
    hair = ellipsoid((0.115, 0.125, 0.135), centre=centre + [0.0, 0.015, -0.015])
    masks = {name: visible_mesh_mask(hair, camera, head.mesh) for name, camera in cameras.items()}
    start = ellipsoid((0.13, 0.13, 0.13), subdivisions=3, centre=centre)
    assert encloses(start, centre) and not encloses(start, centre + [0.0, 0.0, 0.2])
    assert (head.signed_distance(start.vertices) < 0).sum() > 10

    def with_head_ious(mesh):
        return {name: iou(mesh_mask_with_head(mesh, camera, head.mesh),
                          masks[name] | render_mesh_mask(head.mesh, camera))
                for name, camera in cameras.items()}

    before = with_head_ious(start)
    deformed = drain(Deform().run({"smoothed": start, "masks": masks, "cameras": cameras, "head": head},
                                  DeformParams()))
    after = with_head_ious(deformed)
    # The silhouettes of mesh and head against those of mask and head ("auto" takes
    # "with-head" for a mesh around the head's centre). Measured: 0.88 front/back, 0.91
    # left/right before; 0.994 after.
    for name in VIEWS:
        assert after[name] > 0.98 and after[name] > before[name], (name, before, after)
    assert head.signed_distance(deformed.vertices).min() > 0.001 - 1e-5
    assert deformed.is_watertight() and np.array_equal(deformed.faces, start.faces)


def test_deform_stage_takes_the_head():
    assert Deform.inputs == ("smoothed", "masks", "cameras", "head")
    assert Deform.version >= 3


# --- the bundled sample -------------------------------------------------------------------

def test_deform_raises_the_visible_iou_of_the_sample_hull(head):
    # The sample's masks at a quarter of their size (200x200) and a coarse smoothed visual
    # hull of them: the pipeline's G_MC, in small.
    quarter = 0.25
    masks, cameras = {}, {}
    for view in read_cameras(sample_dir() / "cameras.json").views:
        masks[view.name] = cv2.resize(view.hair_mask.astype(np.float32), None, fx=quarter,
                                      fy=quarter, interpolation=cv2.INTER_AREA) > 0.5
        P = view.camera.P * quarter
        P[:, 3] += 0.5 * (quarter - 1.0)  # pixel centres stay on whole numbers
        cameras[view.name] = Camera(view.name, P, view.camera.direction,
                                    masks[view.name].shape[1], masks[view.name].shape[0])
    hull = smooth_occupancy(visual_hull(masks, cameras, head, 40), 40, 0.015)
    before = visible_ious(hull, masks, cameras, head.mesh)

    assert not encloses(hull, head.centre)  # a shell around the head: "visible" silhouettes
    deformed = drain(deform_to_masks(hull, masks, cameras, DeformParams(), head=head))

    after = visible_ious(deformed, masks, cameras, head.mesh)
    # Measured (front, back, left, right): 0.896 / 0.967 / 0.953 / 0.953 before,
    # 0.940 / 0.986 / 0.978 / 0.977 after.
    for name in masks:
        assert after[name] > before[name] + 0.01, (name, before, after)
    assert head.signed_distance(deformed.vertices).min() > 0.001 - 1e-5


def test_the_warp_is_scipys_thin_plate_spline():
    """The numba evaluation is RBFInterpolator's spline (thin plate, degree 1, smoothing)."""
    from scipy.interpolate import RBFInterpolator

    rng = np.random.default_rng(5)
    angle = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    source = np.stack([400 + 200 * np.cos(angle), 400 + 250 * np.sin(angle)], axis=1)
    target = source + rng.normal(0, 4, source.shape)
    smoothing = DeformParams().warp_smoothing
    warp = ContourWarp(source, target, smoothing)
    pixels = rng.uniform(0, 800, (5000, 2))
    pixels[:120] = source  # on the centres themselves (r = 0)
    centre = source.mean(axis=0)
    scale = np.sqrt(((source - centre) ** 2).sum(axis=1).mean())
    reference = RBFInterpolator((source - centre) / scale, target - source,
                                kernel="thin_plate_spline", smoothing=smoothing)
    np.testing.assert_allclose(warp.displacement(pixels), reference((pixels - centre) / scale),
                               rtol=0, atol=1e-8)


def _reference_assignment(source, target, max_step, step_weight):
    """The match's Viterbi as first written (steps of one target sample at a time)."""
    count, length = len(source), len(target)
    expected = length / count
    cost = np.full((count, length), np.inf)
    previous = np.zeros((count, length), np.int64)
    cost[0, 0] = ((source[0] - target[0]) ** 2).sum()
    for k in range(1, count):
        for j in range(length):
            best, best_from = np.inf, 0
            for step in range(min(max_step, j) + 1):
                value = cost[k - 1, j - step]
                if value < np.inf:
                    value += step_weight * (step - expected) ** 2
                    if value < best:
                        best, best_from = value, j - step
            if best < np.inf:
                cost[k, j] = best + ((source[k] - target[j]) ** 2).sum()
                previous[k, j] = best_from
    best, best_end = np.inf, length - 1
    for j in range(max(length - max_step, 0), length):
        value = cost[count - 1, j] + step_weight * (length - j - expected) ** 2
        if value < best:
            best, best_end = value, j
    assignment = np.empty(count, np.int64)
    assignment[count - 1] = best_end
    for k in range(count - 1, 0, -1):
        assignment[k - 1] = previous[k, assignment[k]]
    return assignment


@pytest.mark.parametrize("ties", [False, True])
def test_monotone_assignment_is_the_first_written_viterbi(ties):
    # The kernel loops over steps outside and target samples inside (contiguous reads); it
    # must pick the same assignment, ties (integer points) and unreachable cells included.
    from hairstudio.stages.shape.contours import _monotone_assignment

    rng = np.random.default_rng(11)
    for _ in range(40):
        count = int(rng.integers(2, 14))
        length = int(rng.integers(count, 5 * count))
        source = rng.integers(0, 6, (count, 2)).astype(float) if ties else rng.uniform(0, 20, (count, 2))
        target = rng.integers(0, 6, (length, 2)).astype(float) if ties else rng.uniform(0, 20, (length, 2))
        max_step = int(rng.integers(1, length + 2))
        step_weight = float(rng.choice([0.0, 0.1, 2.0]))
        assert np.array_equal(_monotone_assignment(source, target, max_step, step_weight),
                              _reference_assignment(source, target, max_step, step_weight))
