"""Training augmentation (geometric and photometric, fill jitter, distractors) and the hole-mode
context crops."""

from __future__ import annotations

import cv2
import numpy as np


# ---------------------------------------------------------------------- augmentation
def augment(
    img: np.ndarray,
    uv: np.ndarray,
    rng: np.random.Generator,
    geometric: bool = True,
    max_rot_deg: float = 4.0,
    max_scale: float = 0.06,
    max_shift_px: float = 6.0,
    noise_std: float = 3.0,
):
    """Photometric (brightness, contrast, per-channel gain, blur, noise) and small geometric
    (rotation, scale, shift about the image centre) augmentation; returns (image, keypoints)
    with the keypoints moved by the same affine map."""
    H, W = img.shape[:2]
    uv = np.asarray(uv, float).copy()
    if geometric:
        a = rng.uniform(-max_rot_deg, max_rot_deg)
        s = 1 + rng.uniform(-max_scale, max_scale)
        M = cv2.getRotationMatrix2D(((W - 1) / 2, (H - 1) / 2), a, s)
        M[:, 2] += rng.uniform(-max_shift_px, max_shift_px, 2)
        img = cv2.warpAffine(
            img, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        uv = uv @ M[:, :2].T + M[:, 2]
    x = img.astype(np.float32)
    x = x * rng.uniform(0.75, 1.25) * rng.uniform(0.9, 1.1, 3) + rng.uniform(-20, 20)
    if rng.random() < 0.3:
        x = cv2.GaussianBlur(x, (3, 3), rng.uniform(0.3, 1.0))
    x += rng.normal(0, noise_std, x.shape).astype(np.float32)
    return np.clip(x, 0, 255).astype(np.uint8), uv


def jitter_fill(
    img: np.ndarray,
    weight: np.ndarray,
    rng: np.random.Generator,
    max_blur_px: float = 1.5,
    max_sharpen: float = 1.5,
) -> np.ndarray:
    """Blur or sharpen ``img`` where ``weight`` (H, W) in [0, 1] is high: a draw t in [-1, 1]
    blurs by a Gaussian of sigma -t * max_blur_px (t < 0) or adds t * max_sharpen times the
    detail of a sigma-1 blur (unsharp masking, t > 0); the result is blended by ``weight``.

    A fill is a guess at the hidden surface, and a learned one is smoother than the render it
    guesses (its L1 loss averages the possible surfaces): a detector trained on fills learns
    their sharpness around every keypoint. Jittering it, blurrier and sharper, keeps it from
    keying on the amount."""
    t = rng.uniform(-1.0, 1.0)
    x = img.astype(np.float32)
    if t < 0:
        y = cv2.GaussianBlur(x, (0, 0), -t * max_blur_px)
    else:
        y = x + t * max_sharpen * (x - cv2.GaussianBlur(x, (0, 0), 1.0))
    w = np.asarray(weight, np.float32)[..., None]
    return np.clip(x + w * (y - x), 0, 255).astype(np.uint8)


def add_distractors(
    img: np.ndarray,
    uv: np.ndarray,
    vis: np.ndarray,
    rng: np.random.Generator,
    n: int,
    side_px: float,
    min_dist_px: float,
) -> np.ndarray:
    """Inpaint ``n`` marker-sized quadrilaterals away at random places near the keypoints but
    at least ``min_dist_px`` from every keypoint (OpenCV TELEA).

    A detector trained on inpainted images can learn that "an inpainted blob is a keypoint";
    with blobs elsewhere too, only the robot's shape tells keypoints apart. Returns a copy.
    """
    pts = np.asarray(uv, float)[np.asarray(vis, bool)]
    if n <= 0 or len(pts) == 0:
        return img
    H, W = img.shape[:2]
    mask = np.zeros((H, W), np.uint8)
    sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    for _ in range(n):
        for _ in range(20):
            s = side_px * rng.uniform(0.8, 1.2) * 0.75  # half side of a 1.5x-scaled marker
            c = pts[rng.integers(len(pts))] + rng.uniform(1.5, 4.0) * 2 * s * np.array(
                [np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)]
            )
            if np.min(np.linalg.norm(pts - c, axis=1)) >= min_dist_px:
                break
        else:
            continue
        t = rng.uniform(0, np.pi / 2)
        R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        cv2.fillPoly(mask, [np.round((c + s * sq @ R.T) * 16).astype(np.int32)], 255, shift=4)
    if not mask.any():
        return img
    return cv2.inpaint(img, mask, 3, cv2.INPAINT_TELEA)


# ---------------------------------------------------------------------- context crops
def hole_crop(
    img: np.ndarray,
    centre: np.ndarray,
    holes: np.ndarray,
    radii: np.ndarray,
    crop_px: int,
    scale: float,
):
    """The refine input of hole mode: a ``crop_px`` window of ``img`` centred on ``centre``
    (replicated past the border), resized by ``scale``, with discs of ``radii`` (pixels) at
    ``holes`` (J, 2) blanked. Returns ((4, s, s) float32: RGB in [-1, 1] and 0 in the holes,
    then the hole mask), the window's top-left corner in image pixels).

    Cell i of the result has its centre at original pixel o + (i + 0.5) / scale - 0.5. The
    discs are drawn on the cell grid with the cell's own extent added to the radius, so that
    no pixel of a covered footprint leaks into a cell through the resize.
    """
    win, o = _padded_window(img, centre, crop_px)
    s = int(round(crop_px * scale))
    if s != crop_px:
        win = cv2.resize(win, (s, s), interpolation=cv2.INTER_AREA)
    x = win.astype(np.float32).transpose(2, 0, 1) / 127.5 - 1.0
    cells = (np.asarray(holes, float) - o + 0.5) * scale - 0.5  # (J, 2)
    r = np.asarray(radii, float) * scale + 0.75  # + half a cell's diagonal
    g = np.arange(s, dtype=np.float32)
    d2 = (g[None, None, :] - cells[:, 0, None, None]) ** 2 + (
        g[None, :, None] - cells[:, 1, None, None]
    ) ** 2  # (J, s, s)
    m = (d2 <= (r**2)[:, None, None]).any(0) if len(cells) else np.zeros((s, s), bool)
    x[:, m] = 0.0
    return np.concatenate([x, m[None].astype(np.float32)]), o


def _padded_window(img: np.ndarray, centre: np.ndarray, size: int):
    """A (size, size) window of ``img`` centred on ``centre`` (replicated at the border) and
    its top-left corner in image pixels."""
    o = np.round(np.asarray(centre) - (size - 1) / 2).astype(int)
    H, W = img.shape[:2]
    x0, y0 = o
    pad_l, pad_t = max(0, -x0), max(0, -y0)
    pad_r, pad_b = max(0, x0 + size - W), max(0, y0 + size - H)
    win = img[max(y0, 0) : min(y0 + size, H), max(x0, 0) : min(x0 + size, W)]
    if pad_l or pad_t or pad_r or pad_b:
        win = cv2.copyMakeBorder(win, pad_t, pad_b, pad_l, pad_r, cv2.BORDER_REPLICATE)
    return win, o
