"""One interface for every method (``inpaint``), its input checks and OpenCV's two baselines."""

from __future__ import annotations

import cv2
import numpy as np

METHODS = ("telea", "ns", "learned")
# How the learned inpainter tiles an image into network windows; part of an inpainted
# dataset's identity (kpwork.stages.inpainting), so a change here re-inpaints instead of reusing
# images the former tiling made. 1: squares grown to the largest; 2: each region's rectangle.
WINDOWS_VERSION = 2


class InpaintError(ValueError):
    """Bad input to an inpainter (sizes differ, mask too large, unknown method)."""


def check_inputs(image: np.ndarray, mask: np.ndarray, max_mask_frac: float = 0.5):
    """Validate an (H, W, 3) uint8 image and an (H, W) mask; returns the mask as bool.

    Raises InpaintError when the sizes differ, the dtypes are wrong, or the mask covers more
    than ``max_mask_frac`` of the image (there would be too little left to inpaint from).
    """
    image, mask = np.asarray(image), np.asarray(mask)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InpaintError(f"image must be (H, W, 3) uint8, got {image.shape} {image.dtype}")
    if mask.shape != image.shape[:2]:
        raise InpaintError(f"mask {mask.shape} and image {image.shape[:2]} differ in size")
    m = mask > 0
    frac = float(m.mean())
    if frac > max_mask_frac:
        raise InpaintError(
            f"mask covers {frac:.0%} of the image (more than {max_mask_frac:.0%}); "
            "there is too little image left to inpaint from"
        )
    return m


def inpaint(
    image: np.ndarray,
    mask: np.ndarray,
    method: str = "telea",
    model=None,
    radius_px: float = 3.0,
    marker_map: np.ndarray | None = None,
) -> np.ndarray:
    """Fill the masked pixels of ``image``.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB.
    mask : (H, W), nonzero = fill.
    method : "telea" or "ns" (``cv2.inpaint``), or "learned" (needs ``model``, a
        :class:`LearnedInpainter`).
    radius_px : neighbourhood of the OpenCV methods.
    marker_map : what the detected markers say, for a learned model that reads it
        (``NetConfig.map_channels``): :func:`kpwork.markers.marker_map` for ``marker_ids``,
        :func:`exemplar_map` for ``exemplar``.

    Returns
    -------
    (H, W, 3) uint8; outside the mask identical to ``image``. An empty mask returns a copy.
    """
    m = check_inputs(image, mask)
    if not m.any():
        return image.copy()
    if method in ("telea", "ns"):
        flag = cv2.INPAINT_TELEA if method == "telea" else cv2.INPAINT_NS
        out = cv2.inpaint(image, m.astype(np.uint8) * 255, radius_px, flag)
    elif method == "learned":
        if model is None:
            raise InpaintError("method 'learned' needs a trained model (LearnedInpainter)")
        out = model.inpaint(image, m, marker_map)
    else:
        raise InpaintError(f"unknown inpainting method {method!r}; one of {METHODS}")
    out = out.copy()
    out[~m] = image[~m]
    return out
