import cv2
import numpy as np
import pytest

from hairstudio.stages.orientation.gabor import orientation_field


def strand_image(angle_degrees, size=96, spacing=5, seed=0):
    """Thin parallel lines at a screen angle (counter-clockwise, image up = -v)."""
    rng = np.random.default_rng(seed)
    image = np.zeros((size, size), np.uint8)
    angle = np.deg2rad(angle_degrees)
    along = np.array([np.cos(angle), -np.sin(angle)])
    across = np.array([np.sin(angle), np.cos(angle)])
    for offset in np.arange(-2 * size, 2 * size, spacing):
        centre = np.array([size / 2, size / 2]) + across * offset
        start, end = centre - along * 2 * size, centre + along * 2 * size
        cv2.line(image, tuple(np.int32(np.round(start * 16))), tuple(np.int32(np.round(end * 16))),
                 int(rng.integers(120, 255)), 1, cv2.LINE_AA, 4)
    return image


@pytest.mark.parametrize("orientations", [32, 16])
@pytest.mark.parametrize("degrees", [0, 20, 45, 72, 90, 135, 170])
def test_orientation_of_straight_strands_within_two_degrees(degrees, orientations):
    """Also with 16 orientations (``preview``'s photos): the peak is refined between the
    bins (20, 72 and 170 degrees lie between them), a little less well (170: 2.2 degrees
    against 1.1)."""
    angle, confidence = orientation_field(strand_image(degrees), orientations=orientations)
    centre = angle[30:66, 30:66]
    error = np.abs((centre - np.deg2rad(degrees) + np.pi / 2) % np.pi - np.pi / 2)
    assert np.rad2deg(np.median(error)) < (2.0 if orientations == 32 else 2.5)
    assert ((angle >= 0) & (angle < np.pi)).all()
    assert confidence[30:66, 30:66].mean() > 0.1


def test_noise_has_lower_confidence_than_strands():
    noise = np.random.default_rng(0).integers(0, 255, (96, 96)).astype(np.uint8)
    _, noise_confidence = orientation_field(noise)
    _, strand_confidence = orientation_field(strand_image(30))
    # Confidence is normalised per image; compare the spread relative to the top.
    assert np.median(strand_confidence) > 1.5 * np.median(noise_confidence)


@pytest.mark.parametrize("shape", [(61, 47), (12, 30), (5, 7), (200, 180)])
def test_the_fft_bank_is_opencv_filter2d(shape):
    """One FFT of the signal for the whole bank gives cv2.filter2D's correlation with its
    reflected border, to float32 rounding (also for images smaller than a kernel)."""
    import cv2

    from hairstudio.stages.orientation.gabor import _kernels, bank_responses

    _, kernels = _kernels(32)
    signal = np.random.default_rng(5).standard_normal(shape).astype(np.float32)
    expected = np.stack([np.abs(cv2.filter2D(signal, cv2.CV_32F, k)) for k in kernels])
    responses = bank_responses(signal, kernels)
    assert responses.shape == expected.shape and responses.dtype == np.float32
    assert np.abs(responses - expected).max() < 1e-5 * np.abs(expected).max()
