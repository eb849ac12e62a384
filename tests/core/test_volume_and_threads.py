"""Volume sampling (the numba trilinear path against SciPy's) and the thread helpers."""

import threading

import numba
import numpy as np
import pytest
from scipy import ndimage

from hairstudio.core.parallel import each_view_in_parallel, in_parallel
from hairstudio.core.volume import Volume


def scipy_sample(volume, points, fill):
    """What Volume.sample gave before its numba path: map_coordinates per channel."""
    coords = volume.to_index(points).T
    values = volume.values
    channels = [values] if values.ndim == 3 else [values[..., c] for c in range(values.shape[3])]
    out = [ndimage.map_coordinates(v, coords, order=1, mode="constant", cval=fill,
                                   output=np.float64, prefilter=False) for v in channels]
    return out[0] if values.ndim == 3 else np.stack(out, axis=1)


@pytest.mark.parametrize("shape", [(30, 40, 50), (20, 30, 40, 3), (1, 6, 7), (2, 2, 2)])
def test_trilinear_sampling_is_scipys(shape):
    rng = np.random.default_rng(1)
    volume = Volume(rng.random(shape).astype(np.float32), np.array([0.1, -0.2, 0.3]), 0.004)
    extent = (np.array(shape[:3]) - 1) * volume.spacing
    # Inside, outside, and exactly on the first and the last voxel centres.
    points = volume.origin + rng.uniform(-0.2, 1.2, (20000, 3)) * extent
    points[:50] = volume.origin
    points[50:100] = volume.upper
    got = volume.sample(points, fill=-3.0)
    expected = scipy_sample(volume, points, -3.0)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got == -3.0, expected == -3.0)  # the same points outside
    assert (got == -3.0).any() and (got != -3.0).any()


def test_gradient_direction_kernel_is_the_numpy_differences_bit_for_bit():
    # A distance-like volume (|x - c|, its gradient vanishing at c), with points inside,
    # outside the grid and at the centre, where the direction away from ``centre`` is used.
    axis = np.arange(24) * 0.005
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    middle = np.array([0.06, 0.05, 0.055])
    values = np.linalg.norm(grid - middle, axis=-1).astype(np.float32)
    volume = Volume(values, np.zeros(3), 0.005)
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.02, 0.14, (5000, 3))
    points[:10] = middle
    centre = np.array([0.0, 0.05, 0.0])
    got = volume.gradient_direction(points, centre)
    # The numpy differences the kernel replaced, on the same trilinear samples.
    step = volume.spacing
    gradient = np.stack([volume.sample(points + step * e, fill=1.0)
                         - volume.sample(points - step * e, fill=1.0)
                         for e in np.eye(3)], axis=1) / (2.0 * step)
    length = np.linalg.norm(gradient, axis=1, keepdims=True)
    away = points - centre
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-12)
    expected = np.where(length > 0.1, gradient / np.maximum(length, 1e-12), away)
    assert (length[:, 0] <= 0.1).any() and (length[:, 0] > 0.1).any()
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-9)


def test_integer_and_bool_volumes_sample_as_float():
    occupancy = np.zeros((5, 5, 5), bool)
    occupancy[2, 2, 2] = True
    volume = Volume(occupancy, np.zeros(3), 1.0)
    np.testing.assert_allclose(volume.sample([[2.0, 2.0, 2.0], [2.5, 2.0, 2.0], [9.0, 0, 0]]),
                               [1.0, 0.5, 0.0])


def test_in_parallel_keeps_the_order_and_shares_out_the_numba_threads():
    seen = []

    def task(k):
        seen.append((threading.current_thread().name, numba.get_num_threads()))
        return k * k

    threads = numba.get_num_threads()
    assert in_parallel([lambda k=k: task(k) for k in range(5)]) == [0, 1, 4, 9, 16]
    assert each_view_in_parallel(lambda name: name.upper(), ["front", "back"]) == ["FRONT", "BACK"]
    assert numba.get_num_threads() == threads  # this thread's setting is its own
    if threads > 1:
        assert all(count == max(1, threads // min(5, threads)) for _, count in seen)
        assert all(name != threading.current_thread().name for name, _ in seen)


def test_in_parallel_raises_a_tasks_error():
    def fails():
        raise ValueError("no")

    with pytest.raises(ValueError, match="no"):
        in_parallel([lambda: 1, fails])
