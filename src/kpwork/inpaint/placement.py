"""Marker-shaped masks placed on marker-free images: the training data of an inpainter that
never sees a clean render of a labelled configuration.

A real rig has photographs of the robot with markers (labelled by their detections, masked
where they sit) and, separately, photographs without markers at other configurations. The
inpainter is trained on the second set with masks shaped like the first set's: each blob of
a labelled image's real mask, rotated and scaled at random, stamped where a marker would
plausibly be. Three places are offered (``PLACEMENTS``):

``centres``
    about a labelled marker centre drawn from the training split's detections (Gaussian
    jitter of ``jitter_px``): the part of the image where markers are, whatever the pose;
``foreground``
    a pixel unlike the image's border (:func:`foreground`): robot-like pixels found from the
    marker-free image alone, no labelled image needed;
``uniform``
    any pixel (the control).

Written here: the stamping is a few numpy slices and one OpenCV warp per blob; no library
generates inpainting masks from example shapes.
"""

from __future__ import annotations

import cv2
import numpy as np

from .classical import InpaintError

PLACEMENTS = ("centres", "foreground", "uniform")


def mask_blobs(masks, min_px: int = 4, limit: int | None = None) -> list[np.ndarray]:
    """Each 8-connected region of the (H, W) masks as a tight bool crop (h, w), in image
    order; regions under ``min_px`` pixels are dropped, at most ``limit`` kept."""
    out = []
    for m in masks:
        m = (np.asarray(m) > 0).astype(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        for i in range(1, n):
            x, y, w, h, area = stats[i]
            if area < min_px:
                continue
            out.append(lab[y : y + h, x : x + w] == i)
            if limit is not None and len(out) >= limit:
                return out
    return out


def jitter_blob(
    blob: np.ndarray, rng: np.random.Generator, max_rot_deg: float = 180.0, scale=(0.8, 1.25)
) -> np.ndarray:
    """``blob`` (h, w) bool rotated by a uniform angle in +-``max_rot_deg`` and scaled by a
    uniform factor in ``scale`` about its centre (nearest neighbour): a tight (h', w') bool
    crop, never empty."""
    blob = np.asarray(blob, bool)
    h, w = blob.shape
    a = rng.uniform(-max_rot_deg, max_rot_deg)
    s = rng.uniform(*scale)
    side = int(np.ceil(np.hypot(h, w) * s)) + 2
    A = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), a, s)
    # a whole-pixel shift into the canvas: without rotation and scale the blob is copied exactly
    A[:, 2] += np.round((side - 1) / 2 - np.array([(w - 1) / 2, (h - 1) / 2]))
    out = cv2.warpAffine(
        blob.astype(np.uint8), A, (side, side), flags=cv2.INTER_NEAREST, borderValue=0
    )
    ys, xs = np.nonzero(out)
    if not len(xs):  # a one-pixel blob scaled down
        return np.ones((1, 1), bool)
    return out[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1] > 0


def stamp(mask: np.ndarray, blob: np.ndarray, centre_xy) -> np.ndarray:
    """``mask`` (H, W) bool with ``blob`` (h, w) OR-ed in, its centre at ``centre_xy`` (px),
    clipped at the border (in place; returned)."""
    H, W = mask.shape
    h, w = blob.shape
    x0 = int(round(centre_xy[0] - (w - 1) / 2))
    y0 = int(round(centre_xy[1] - (h - 1) / 2))
    ax, ay = max(0, -x0), max(0, -y0)
    bx, by = min(w, W - x0), min(h, H - y0)
    if bx > ax and by > ay:
        mask[y0 + ay : y0 + by, x0 + ax : x0 + bx] |= blob[ay:by, ax:bx]
    return mask


def foreground(img: np.ndarray, thresh: float = 20.0, border_px: int = 4) -> np.ndarray:
    """(H, W) bool: pixels of ``img`` (H, W, 3) uint8 whose colour lies more than ``thresh``
    grey levels (Euclidean RGB) from the median of the image's ``border_px`` border, eroded
    by one pixel. The border shows the background in a view that frames the robot; with a
    cluttered background this marks clutter too (then ``centres`` places better)."""
    img = np.asarray(img, np.float32)
    b = border_px
    ring = np.concatenate(
        [img[:b].reshape(-1, 3), img[-b:].reshape(-1, 3), img[:, :b].reshape(-1, 3)]
        + [img[:, -b:].reshape(-1, 3)]
    )
    d = np.linalg.norm(img - np.median(ring, 0), axis=-1)
    fg = (d > thresh).astype(np.uint8)
    return cv2.erode(fg, np.ones((3, 3), np.uint8)) > 0


class MaskPlacer:
    """Marker-shaped masks on marker-free images.

    blobs : the real masks' regions (:func:`mask_blobs` of the labelled training split).
    centres : (N, 2) px, the labelled training split's detected marker centres (``centres``
        places about them; ``foreground`` falls back to them on an image without foreground).
    mode : one of :data:`PLACEMENTS`.
    jitter_px : standard deviation of the Gaussian offset from a drawn centre.
    max_rot_deg, scale : the blob's random rotation and scale (:func:`jitter_blob`).
    """

    def __init__(
        self,
        blobs: list[np.ndarray],
        centres: np.ndarray,
        mode: str = "centres",
        jitter_px: float = 20.0,
        max_rot_deg: float = 180.0,
        scale=(0.8, 1.25),
    ) -> None:
        if mode not in PLACEMENTS:
            raise InpaintError(f"placement {mode!r}: one of {PLACEMENTS}")
        if not blobs:
            raise InpaintError("MaskPlacer needs at least one real mask region (blobs)")
        centres = np.asarray(centres, float).reshape(-1, 2)
        if not len(centres) or not np.isfinite(centres).all():
            raise InpaintError(
                f"MaskPlacer needs finite (N, 2) marker centres, got {centres.shape}"
            )
        if jitter_px < 0 or not 0 < scale[0] <= scale[1]:
            raise InpaintError(f"jitter_px {jitter_px} must be >= 0, scale {scale} increasing > 0")
        self.blobs, self.centres, self.mode = list(blobs), centres, mode
        self.jitter, self.rot, self.scale = float(jitter_px), float(max_rot_deg), tuple(scale)

    def centre(self, rng: np.random.Generator, img: np.ndarray) -> np.ndarray:
        """(2,) px: where the next mask goes on ``img`` (H, W, 3), inside the image."""
        H, W = img.shape[:2]
        if self.mode == "uniform":
            return np.array([rng.uniform(0, W - 1), rng.uniform(0, H - 1)])
        if self.mode == "foreground":
            ys, xs = np.nonzero(foreground(img))
            if len(xs):
                i = rng.integers(0, len(xs))
                return np.array([xs[i], ys[i]], float)
        c = self.centres[rng.integers(0, len(self.centres))] + rng.normal(0, self.jitter, 2)
        return np.clip(c, 0, [W - 1, H - 1])

    def place(self, rng: np.random.Generator, img: np.ndarray, n: int = 1):
        """(mask (H, W) bool, centres (n, 2) px): ``n`` jittered real blobs stamped on
        ``img``'s frame; the draws from ``rng`` are, per blob: which blob, its jitter, its
        centre."""
        m = np.zeros(img.shape[:2], bool)
        cs = []
        for _ in range(n):
            b = jitter_blob(self.blobs[rng.integers(0, len(self.blobs))], rng, self.rot, self.scale)
            c = self.centre(rng, img)
            stamp(m, b, c)
            cs.append(c)
        return m, np.array(cs).reshape(-1, 2)


def placed_patches(
    images: list[np.ndarray],
    placer: MaskPlacer,
    size: int,
    rng: np.random.Generator,
    per_image: int = 4,
):
    """Training patches of marker-free ``images``: per image ``per_image`` masks placed by
    ``placer`` and the (size, size) crop about each (shifted inside the image), with the
    crop of that mask: ((N, size, size, 3) uint8, (N, size, size) bool), N = len(images) x
    per_image. The clean image is the truth under every mask."""
    out, mout = [], []
    for img in images:
        H, W = img.shape[:2]
        if H < size or W < size:
            raise InpaintError(f"image {img.shape[:2]} smaller than the patch side {size}")
        for _ in range(per_image):
            m, c = placer.place(rng, img)
            x0 = int(np.clip(round(c[0, 0] - size / 2), 0, W - size))
            y0 = int(np.clip(round(c[0, 1] - size / 2), 0, H - size))
            out.append(img[y0 : y0 + size, x0 : x0 + size])
            mout.append(m[y0 : y0 + size, x0 : x0 + size])
    return np.stack(out), np.stack(mout)
