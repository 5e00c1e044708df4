"""kpwork.photo_fidelity's degradations do what their docstring says, each alone (the
detectors' calibration error on them: tests/test_photo_calibration.py)."""

import numpy as np
import pytest

from kpwork import photo_fidelity as pf

NONE = dict(blur_sigma_px=0.0, vignette=0.0, noise_dn=0.0, jpeg_quality=0, gray=False)


@pytest.fixture
def flat():
    return np.full((61, 81, 3), 200, np.uint8)


def test_no_degradation_is_the_identity(flat, rng):
    np.testing.assert_array_equal(pf.degrade(flat, pf.Degradation(**NONE), rng), flat)


def test_vignetting_darkens_the_corners_by_its_factor_and_spares_the_centre(flat, rng):
    out = pf.degrade(flat, pf.Degradation(**{**NONE, "vignette": 0.35}), rng).astype(float)
    assert out[30, 40].tolist() == [200, 200, 200]  # r = 0
    for y, x in [(0, 0), (0, 80), (60, 0), (60, 80)]:  # r = 1
        np.testing.assert_allclose(out[y, x], 200 * (1 - 0.35), atol=0.5)
    assert (np.diff(out[30, 40:, 0]) <= 0).all()  # darker outwards


def test_noise_has_the_asked_spread_and_blur_keeps_the_mean(rng):
    img = np.full((200, 200, 3), 128, np.uint8)
    noisy = pf.degrade(img, pf.Degradation(**{**NONE, "noise_dn": 5.0}), rng).astype(float)
    assert abs(noisy.std() - 5.0) < 0.1 and abs(noisy.mean() - 128) < 0.1
    edge = np.zeros((64, 64, 3), np.uint8)
    edge[:, 32:] = 255
    blurred = pf.degrade(edge, pf.Degradation(**{**NONE, "blur_sigma_px": 2.0}), rng)
    assert 0 < blurred[32, 31, 0] < 255 and abs(blurred.mean() - edge.mean()) < 1.0


def test_grey_output_is_one_channel(flat, rng):
    g = pf.degrade(flat, pf.Degradation(**{**NONE, "gray": True}), rng)
    assert g.shape == flat.shape[:2] and g.dtype == np.uint8
