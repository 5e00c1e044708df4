"""tools/fill_fidelity.py: the blend between a fill and its clean render."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    "fill_fidelity", Path(__file__).parents[1] / "tools" / "fill_fidelity.py")
ff = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ff)


def test_blend_ends_and_psnr_shift():
    rng = np.random.default_rng(0)
    clean = rng.integers(0, 256, (2, 40, 50, 3)).astype(np.uint8)
    fill = clean.copy()
    masks = np.zeros((2, 40, 50), bool)
    masks[:, 10:30, 15:35] = True
    fill[masks] = rng.integers(0, 256, (int(masks.sum()), 3)).astype(np.uint8)
    assert np.array_equal(ff.blend(fill, clean, 1.0), fill)
    assert np.array_equal(ff.blend(fill, clean, 0.0), clean)
    half = ff.blend(fill, clean, 0.5)
    assert np.array_equal(half[~masks], clean[~masks])  # only the masks move
    # halving the residual raises the PSNR by 20 log10 2 = 6.02 dB (up to the rounding)
    gain = ff.mask_psnr(half, clean, masks) - ff.mask_psnr(fill, clean, masks)
    assert gain == pytest.approx(20 * np.log10(2), abs=0.05)


def test_blend_rejects_alpha_outside_unit_interval():
    img = np.zeros((4, 4, 3), np.uint8)
    with pytest.raises(ValueError, match="1.5"):
        ff.blend(img, img, 1.5)
