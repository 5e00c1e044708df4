"""experiments/fill_fidelity.py: the blend between a fill and its clean render."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    "fill_fidelity", Path(__file__).parents[1] / "experiments" / "fill_fidelity.py"
)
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


def test_bands_add_up_to_the_residual():
    rng = np.random.default_rng(1)
    clean = rng.integers(60, 190, (30, 40, 3)).astype(np.uint8)
    fill = np.clip(clean.astype(int) + rng.integers(-50, 51, clean.shape), 0, 255).astype(np.uint8)
    low, high = ff.blend(fill, clean, 1.0, "low", 2.0), ff.blend(fill, clean, 1.0, "high", 2.0)
    total = low.astype(int) + high.astype(int) - clean.astype(int)
    assert np.abs(total - fill.astype(int)).max() <= 1  # two roundings
    # the low band is smooth: its residual varies less from pixel to pixel than the fill's
    assert (
        np.abs(np.diff(low.astype(int) - clean, axis=1)).mean()
        < 0.3 * np.abs(np.diff(fill.astype(int) - clean, axis=1)).mean()
    )
    assert ff.mask_psnr(clean, clean, np.ones(clean.shape[:2], bool)) == float("inf")


def test_blend_rejects_alpha_outside_unit_interval():
    img = np.zeros((4, 4, 3), np.uint8)
    with pytest.raises(ValueError, match="1.5"):
        ff.blend(img, img, 1.5)
    with pytest.raises(ValueError, match="mid"):
        ff.blend(img, img, 0.5, "mid")


_spec2 = importlib.util.spec_from_file_location(
    "inpaint_trial", Path(__file__).parents[1] / "experiments" / "inpaint_trial.py"
)
it = importlib.util.module_from_spec(_spec2)
_spec2.loader.exec_module(it)


def test_low_band_rms_splits_a_checkerboard_from_an_offset():
    clean = np.full((48, 64, 3), 100, np.uint8)
    mask = np.zeros((48, 64), bool)
    mask[8:40, 16:48] = True
    yy, xx = np.mgrid[:48, :64]
    fill = clean.copy()
    fill[mask] = 120  # a uniform offset of 20: all of it is low band, inside the mask
    total, low, n = it.low_band_rms(fill, clean, mask)
    assert n == 8 * 8 and total == pytest.approx(3 * n * 400.0)
    assert 0.5 * total < low < total  # the blur spreads a little of it past the mask
    cells = (yy // 4 + xx // 4) % 2 == 0  # a checkerboard of whole 4-pixel cells
    fill = clean.copy()
    fill[mask & cells], fill[mask & ~cells] = 120, 80
    total, low, n = it.low_band_rms(fill, clean, mask)
    assert total == pytest.approx(3 * n * 400.0)  # it survives the downscale...
    assert low < 0.2 * total  # ...but not the low-pass
