"""Scores of a fill against the clean render: PSNR, SSIM and L1 inside the mask and in a ring
around it, and where the fill sits (:func:`fill_offset`)."""

from __future__ import annotations

import math

import cv2
import numpy as np


# ---------------------------------------------------------------------- quality metrics
def region_metrics(
    pred: np.ndarray, gt: np.ndarray, mask: np.ndarray, ring_px: int = 4, small_factor: int = 4
) -> dict[str, float]:
    """PSNR (dB), SSIM and mean L1 (grey levels) of ``pred`` against ``gt`` inside the mask and
    in a ring of ``ring_px`` just outside it (where seams show), and ``psnr_mask_small_db``:
    the mask's PSNR after both images are area-downscaled by ``small_factor`` (the pixels
    whose cell is mostly masked), which is what notebook 04's detector reads at its default
    ``coarse_scale`` 0.25.

    SSIM is scikit-image's (Gaussian window, sigma 1.5), averaged over the region's pixels.
    """
    from skimage.metrics import structural_similarity

    m = np.asarray(mask) > 0
    k = np.ones((2 * ring_px + 1, 2 * ring_px + 1), np.uint8)
    ring = (cv2.dilate(m.astype(np.uint8), k) > 0) & ~m
    _, ssim_map = structural_similarity(
        gt,
        pred,
        channel_axis=2,
        data_range=255,
        gaussian_weights=True,
        sigma=1.5,
        use_sample_covariance=False,
        full=True,
    )
    ssim_map = ssim_map.mean(axis=2)
    d = pred.astype(np.float64) - gt.astype(np.float64)
    out = {}
    for name, region in (("mask", m), ("ring", ring)):
        if not region.any():
            out.update(
                {
                    f"psnr_{name}_db": float("nan"),
                    f"ssim_{name}": float("nan"),
                    f"l1_{name}": float("nan"),
                }
            )
            continue
        mse = float((d[region] ** 2).mean())
        out[f"psnr_{name}_db"] = 10 * math.log10(255.0**2 / max(mse, 1e-10))
        out[f"ssim_{name}"] = float(ssim_map[region].mean())
        out[f"l1_{name}"] = float(np.abs(d[region]).mean())
    small_m = area_downscale(m, small_factor) > 0.5  # the cells that are mostly masked
    if not small_m.any():
        out["psnr_mask_small_db"] = float("nan")
    else:
        ds = area_downscale(d, small_factor)
        mse = float((ds[small_m].astype(np.float64) ** 2).mean())
        out["psnr_mask_small_db"] = 10 * math.log10(255.0**2 / max(mse, 1e-10))
    return out


def area_downscale(a: np.ndarray, factor: int) -> np.ndarray:
    """``a`` (H, W[, C]) as float32, averaged over ``factor`` x ``factor`` cells (OpenCV's
    INTER_AREA), whole cells only (a remainder at the bottom or right is dropped)."""
    f = int(factor)
    h, w = (a.shape[0] // f) * f, (a.shape[1] // f) * f
    return cv2.resize(
        np.asarray(a[:h, :w], np.float32), (w // f, h // f), interpolation=cv2.INTER_AREA
    )


def fill_window(
    pred: np.ndarray, gt: np.ndarray, mask: np.ndarray, erode_px: int = 2, pad: int = 4
):
    """What :func:`fill_offset` needs of one image: (pred, gt, inner), float32 crops of both
    images around the mask eroded by ``erode_px`` (with ``pad`` pixels for the shifts) and
    that eroded mask in the crop; None when no mask is left after the erosion."""
    m = np.asarray(mask) > 0
    k = 2 * erode_px + 1
    inner = cv2.erode(m.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    if not inner.any():
        return None
    ys, xs = np.nonzero(inner)
    y0, y1 = max(ys.min() - pad, 0), min(ys.max() + pad + 1, m.shape[0])
    x0, x1 = max(xs.min() - pad, 0), min(xs.max() + pad + 1, m.shape[1])
    return (
        pred[y0:y1, x0:x1].astype(np.float32),
        gt[y0:y1, x0:x1].astype(np.float32),
        inner[y0:y1, x0:x1],
    )


def fill_offset(
    windows, iters: int = 20, tol_px: float = 1e-3, max_px: float = 3.0
) -> tuple[float, float]:
    """(dx, dy) in pixels: the displacement d for which a method's fill inside the masks is
    most like the clean render moved by d, pred(x) = gt(x - d) (positive: the fill shows
    the clean content moved right / down), over the :func:`fill_window` s of some images
    together (None entries skipped); NaN when there is none, when the gradients span no
    plane, or when d leaves ``max_px``.

    Gauss-Newton on the squared residual pred - gt(x - d) over the three channels, ``gt``
    moved by bicubic warps, the gradient the mean of both images' (second-order exact).
    Why not the minimum of an L1 surface over bilinearly shifted ``gt`` (this function
    until 2026-12-17): a fractional shift blurs ``gt``, most at half a pixel, and a blurred
    fill matched a blurred truth best, so every smooth fill read about half a pixel off in
    some direction (a Gaussian blur of the clean Panda test renders, sigma 2, read
    (-0.35, -0.38) px). A least-squares fit has no such pull: a symmetric blur's residual is
    even where the gradient is odd, and an interpolating kernel moves content by exactly d.
    Written here, not taken from a library: cv2.findTransformECC and skimage's
    phase_cross_correlation register one pair of images (the masked variant of the latter
    to whole pixels only), where this fit pools the masks of many images."""
    wins = [w for w in windows if w is not None]
    if not wins:
        return float("nan"), float("nan")
    d = np.zeros(2)
    for _ in range(iters):
        A, b = np.zeros((2, 2)), np.zeros(2)
        for p, g, sel in wins:
            M = np.float32([[1, 0, d[0]], [0, 1, d[1]]])  # moved(x) = g(x - d)
            moved = cv2.warpAffine(
                g, M, g.shape[1::-1], flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE
            )
            gy, gx = np.gradient(0.5 * (p + moved), axis=(0, 1))
            J = np.stack([gx[sel].ravel(), gy[sel].ravel()], 1)  # (n, 2)
            A += J.T @ J
            b += J.T @ (p - moved)[sel].ravel()
        if not np.linalg.det(A) > 1e-9 * max(A[0, 0] * A[1, 1], 1e-300):
            return float("nan"), float("nan")
        step = -np.linalg.solve(A, b)  # r = pred - moved = -J . (d_true - d)
        d += step
        if np.abs(d).max() > max_px:
            return float("nan"), float("nan")
        if np.abs(step).max() < tol_px:
            break
    return float(d[0]), float(d[1])
