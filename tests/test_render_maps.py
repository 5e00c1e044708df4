import numpy as np

from kpwork.render import maps


def test_supersampled_distortion_maps_match_the_exact_undistortion(camera, rng):
    """The 3x remap tables come from a spline of the field solved on the pixel grid; they must
    agree with solving each sub-pixel sample exactly (up to the maps' float32 precision)."""
    s = 3
    pin, hi, _ = maps._distortion_maps(maps._camera_key(camera), s)
    i = rng.integers(0, camera.height * s, 3000)
    j = rng.integers(0, camera.width * s, 3000)
    uv = np.stack([(j + 0.5) / s - 0.5, (i + 0.5) / s - 0.5], -1)
    ex = camera.undistort(uv)
    # the maps are s * (undistorted - canvas origin + 0.5) - 0.5: an affine map of the exact
    # value, so the differences must be one constant per axis
    d = np.stack([hi[0][i, j], hi[1][i, j]], -1) - s * ex
    assert np.ptp(d[:, 0]) < 1e-3 and np.ptp(d[:, 1]) < 1e-3
