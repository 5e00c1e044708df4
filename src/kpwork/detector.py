"""Keypoint detector: a two-stage heatmap network in plain torch, sized for a CPU.

Stage 1 (``CoarseNet``) sees the whole image at ``coarse_scale`` (1/4 by default) and puts
one heatmap per keypoint at stride 2 of its input: it finds *where* each keypoint is, within a
few pixels, and whether it is there (the heatmap's peak is the score). Stage 2 (``RefineNet``)
sees a ``crop_px`` window of the full-resolution image around each coarse estimate and puts a
full-resolution heatmap per keypoint; the coordinate is the soft-argmax of that keypoint's
heatmap in a window around its peak (integral regression, trained with an L1 loss on the
coordinate), so the estimate is sub-pixel. Both stages are small fully convolutional nets (no
pretrained weights exist here): the cost follows the number of keypoints, not the image size.

Coordinates everywhere are pixels of the original image, (0, 0) the centre of the top-left
pixel.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

from . import torchkit as knn


class DetectorError(ValueError):
    """Bad input to the detector (image size, missing checkpoint, empty training set)."""


@dataclass(frozen=True)
class DetectorConfig:
    n_keypoints: int = 4
    image_hw: tuple = (480, 640)
    coarse_scale: float = 0.25
    coarse_width: int = 24
    refine_width: int = 16
    crop_px: int = 48
    sigma_coarse: float = 1.0  # heatmap target sigma, in coarse output cells
    sigma_refine: float = 1.5  # ... in refine cells (pixels at refine_scale 1)
    # context refinement ("hole" mode): the refine net sees its crop with a disc blanked out
    # around every keypoint estimate, large enough to hide the marker's footprint (the
    # inpainting mask) wherever the true point lies within rho of the estimate. Outside the
    # footprint a marker image, an inpainted one and a clean one are the same pixels, so the
    # net can only learn the robot around the point, never the marker or its inpainted fill.
    hole: bool = False
    hole_radius_px: tuple = ()  # per keypoint: the largest footprint half-extent in training
    hole_rho_px: tuple = (24.0, 8.0, 3.0)  # assumed estimate error per refinement pass
    refine_scale: float = 1.0  # the refine crop is resized by this before the net
    refine_head: str = "heatmap"  # hole mode: "heatmap" or "regress" (offset from the centre)
    # hole mode's optional wide stage between the coarse net and the refinement: a regression
    # net on a large, downscaled hole crop that pulls the coarse estimate into the
    # refinement's reach (the coarse net, trained on marked images, is biased on clean ones)
    wide_crop_px: int = 0  # 0: no wide stage
    wide_scale: float = 0.25
    wide_rho_px: tuple = ()
    # stride-2 kernel of the coarse and refine nets, whose pyramids upsample (see
    # kpwork.torchkit.down_conv): 4 keeps each level's features where the finer levels see them;
    # 3, the checkpoints before 2026-12-17, displaced the coarse net's 1/16 level by 7 of
    # its input pixels against its 1/2 level. The context nets only flatten: they keep 3.
    down_kernel: int = 4


def _block(i: int, o: int, s: int = 1, down_kernel: int = 3) -> nn.Sequential:
    conv = (nn.Conv2d(i, o, 3, 1, 1, bias=False) if s == 1
            else knn.down_conv(i, o, down_kernel, bias=False))
    return nn.Sequential(conv, nn.BatchNorm2d(o), nn.ReLU(inplace=True))


class CoarseNet(nn.Module):
    """(B, 3, h, w) -> (B, K, h/2, w/2) heatmap logits; h, w multiples of 16."""

    def __init__(self, k: int, c: int = 24, down_kernel: int = 4) -> None:
        super().__init__()
        dk = down_kernel
        self.s1 = nn.Sequential(_block(3, c, 2, dk), _block(c, c))  # h/2
        self.s2 = nn.Sequential(_block(c, 2 * c, 2, dk), _block(2 * c, 2 * c))  # h/4
        self.s3 = nn.Sequential(_block(2 * c, 4 * c, 2, dk), _block(4 * c, 4 * c))  # h/8
        self.s4 = nn.Sequential(_block(4 * c, 4 * c, 2, dk), _block(4 * c, 4 * c),
                                _block(4 * c, 4 * c))  # h/16: context for keypoint identity
        # feature-pyramid laterals to c channels, fused at h/2
        self.l4, self.l3 = nn.Conv2d(4 * c, c, 1), nn.Conv2d(4 * c, c, 1)
        self.l2, self.l1 = nn.Conv2d(2 * c, c, 1), nn.Conv2d(c, c, 1)
        self.fuse = _block(c, c)
        self.head = nn.Conv2d(c, k, 1)
        nn.init.constant_(self.head.bias, -4.0)  # start near "no keypoint anywhere"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = self.s1(x)
        b = self.s2(a)
        c = self.s3(b)
        d = self.s4(c)
        up = F.interpolate
        z = self.l3(c) + up(self.l4(d), size=c.shape[-2:], mode="bilinear")
        z = self.l2(b) + up(z, size=b.shape[-2:], mode="bilinear")
        z = self.l1(a) + up(z, size=a.shape[-2:], mode="bilinear")  # (B, c, h/2, w/2)
        return self.head(self.fuse(z))


class RefineNet(nn.Module):
    """(B, C, S, S) crops -> (B, K, S, S) heatmap logits; S multiple of 8. C is 3 (RGB) or 4
    (RGB with holes, and the hole mask)."""

    def __init__(self, k: int, c: int = 16, in_ch: int = 3, down_kernel: int = 4) -> None:
        super().__init__()
        dk = down_kernel
        self.e0 = nn.Sequential(_block(in_ch, c), _block(c, c))
        self.e1 = nn.Sequential(_block(c, 2 * c, 2, dk), _block(2 * c, 2 * c))
        self.e2 = nn.Sequential(_block(2 * c, 4 * c, 2, dk), _block(4 * c, 4 * c))
        self.e3 = nn.Sequential(_block(4 * c, 4 * c, 2, dk), _block(4 * c, 4 * c))
        self.d2 = _block(8 * c, 2 * c)
        self.d1 = _block(4 * c, c)
        self.d0 = _block(2 * c, c)
        self.head = nn.Conv2d(c, k, 1)
        nn.init.constant_(self.head.bias, -4.0)  # as the coarse head: start near "nowhere"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        up = F.interpolate
        a = self.e0(x)
        b = self.e1(a)
        c = self.e2(b)
        d = self.e3(c)
        z = self.d2(torch.cat([c, up(d, size=c.shape[-2:], mode="bilinear")], 1))
        z = self.d1(torch.cat([b, up(z, size=b.shape[-2:], mode="bilinear")], 1))
        z = self.d0(torch.cat([a, up(z, size=a.shape[-2:], mode="bilinear")], 1))
        return self.head(z)


class ContextNet(nn.Module):
    """(B, 4, S, S) hole crops -> (B, K, 2) offset (x, y) of each keypoint from the crop's
    centre, in cells. A heatmap must put its peak inside the blank disc, far from any
    feature; a regression from the flattened context map reads the geometry around the disc
    as a whole. S a multiple of 32."""

    def __init__(self, k: int, c: int = 16, size: int = 96) -> None:
        super().__init__()
        self.k = k
        self.enc = nn.Sequential(_block(4, c), _block(c, c, 2), _block(c, 2 * c),
                                 _block(2 * c, 2 * c, 2), _block(2 * c, 4 * c),
                                 _block(4 * c, 4 * c, 2), _block(4 * c, 4 * c),
                                 _block(4 * c, 4 * c, 2), _block(4 * c, 4 * c, 2))
        n = 4 * c * (size // 32) ** 2
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(n, 256), nn.ReLU(inplace=True),
                                nn.Linear(256, 2 * k))
        nn.init.zeros_(self.fc[-1].weight)
        nn.init.zeros_(self.fc[-1].bias)  # start at "the estimate is right"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.enc(x)).reshape(-1, self.k, 2)  # -1: traceable at any batch


# ---------------------------------------------------------------------- coordinates
def coarse_cell_to_px(cfg: DetectorConfig, ij: np.ndarray) -> np.ndarray:
    """Coarse output cell coordinates (..., 2) as (x, y) -> original pixels.

    Output cell c covers input pixels 2c, 2c+1 (centre 2c + 0.5); an input pixel u' of the image
    scaled by s has its centre at (u' + 0.5) / s - 0.5 in the original.
    """
    s = cfg.coarse_scale
    return ((2 * ij + 0.5) + 0.5) / s - 0.5


def px_to_coarse_cell(cfg: DetectorConfig, uv: np.ndarray) -> np.ndarray:
    s = cfg.coarse_scale
    return ((uv + 0.5) * s - 0.5 - 0.5) / 2


def _to_tensor(imgs: np.ndarray) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, H, W) float, normalised."""
    return torch.from_numpy(np.ascontiguousarray(imgs)).permute(0, 3, 1, 2).float() \
        .div_(127.5).sub_(1.0)


def soft_argmax(logits: torch.Tensor) -> torch.Tensor:
    """(B, K, H, W) logits -> (B, K, 2) expected (x, y) in cells under softmax(logits)."""
    B, K, H, W = logits.shape
    p = torch.softmax(logits.reshape(B, K, -1), dim=-1).reshape(B, K, H, W)
    xs = torch.arange(W, dtype=p.dtype, device=p.device)
    ys = torch.arange(H, dtype=p.dtype, device=p.device)
    return torch.stack([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], dim=-1)


def local_soft_argmax(logits: torch.Tensor, r: int = 3) -> torch.Tensor:
    """(B, H, W) logits -> (B, 2) expected (x, y) under the softmax of the (2r+1)^2 window
    around each map's argmax (clamped inside the map).

    A softmax over a whole map lets the many background cells pull the estimate towards the
    map's centre; in a window around the peak it is a sub-pixel centroid of the peak alone.
    The window's position is not differentiable, its contents are.
    """
    B, H, W = logits.shape
    idx = logits.reshape(B, -1).argmax(dim=1)
    cy = (idx // W).clamp(r, H - 1 - r)
    cx = (idx % W).clamp(r, W - 1 - r)
    offs = torch.arange(-r, r + 1, device=logits.device)
    ys, xs = cy[:, None] + offs, cx[:, None] + offs  # (B, 2r+1)
    win = logits[torch.arange(B, device=logits.device)[:, None, None], ys[:, :, None],
                 xs[:, None, :]]  # (B, 2r+1, 2r+1)
    p = torch.softmax(win.reshape(B, -1), dim=1).reshape(win.shape)
    return torch.stack([(p.sum(1) * xs).sum(1), (p.sum(2) * ys).sum(1)], dim=1)


def local_peak(logits: np.ndarray, r: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Per channel of (K, H, W) logits: the argmax refined by the sigmoid-weighted centroid of
    its (2r+1)^2 neighbourhood; returns ((K, 2) x, y in cells, (K,) peak probability)."""
    K, H, W = logits.shape
    out = np.zeros((K, 2))
    score = np.zeros(K)
    for k in range(K):
        i = int(np.argmax(logits[k]))
        y, x = divmod(i, W)
        y0, y1, x0, x1 = max(y - r, 0), min(y + r + 1, H), max(x - r, 0), min(x + r + 1, W)
        p = 1 / (1 + np.exp(-logits[k, y0:y1, x0:x1]))
        yy, xx = np.mgrid[y0:y1, x0:x1]
        out[k] = [(p * xx).sum() / p.sum(), (p * yy).sum() / p.sum()]
        score[k] = 1 / (1 + np.exp(-logits[k, y, x]))
    return out, score


def peak_centroid(logits: torch.Tensor, cells: torch.Tensor, r: int = 2):
    """Differentiable twin of :func:`local_peak`'s sub-cell estimate, for training.

    logits (B, K, H, W); cells (B, K, 2) x, y. Returns ((B, K, 2) the sigmoid-weighted
    centroid of the (2r+1)^2 window around the cell nearest ``cells``, (B, K) bool: the
    window lies inside the map). Where the net peaks at that cell (a trained net, near its
    truth) this is what the detector reports, so a loss on it trains the sub-cell position
    itself; the focal loss alone leaves it to the heatmap's shape.
    """
    B, K, H, W = logits.shape
    c = torch.round(cells).long()
    inside = ((c[..., 0] >= r) & (c[..., 0] <= W - 1 - r) & (c[..., 1] >= r)
              & (c[..., 1] <= H - 1 - r))
    cx, cy = c[..., 0].clamp(r, W - 1 - r), c[..., 1].clamp(r, H - 1 - r)
    o = torch.arange(-r, r + 1, device=logits.device)
    ys = (cy[..., None] + o)[..., :, None].expand(B, K, 2 * r + 1, 2 * r + 1)
    xs = (cx[..., None] + o)[..., None, :].expand(B, K, 2 * r + 1, 2 * r + 1)
    bi = torch.arange(B, device=logits.device)[:, None, None, None].expand_as(ys)
    ki = torch.arange(K, device=logits.device)[None, :, None, None].expand_as(ys)
    p = torch.sigmoid(logits[bi, ki, ys, xs])
    n = p.sum((-1, -2))
    return torch.stack([(p * xs).sum((-1, -2)) / n, (p * ys).sum((-1, -2)) / n], -1), inside


def _gaussians(shape_hw: tuple[int, int], centres: np.ndarray, vis: np.ndarray,
               sigma: float) -> np.ndarray:
    """(K, H, W) float32 Gaussian targets at (K, 2) cell centres, exactly 1 at the nearest
    cell (a sub-pixel centre puts no sample at 1, and the focal loss needs one positive); zero
    for invisible ones."""
    H, W = shape_hw
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    out = np.zeros((len(centres), H, W), np.float32)
    for k, (c, v) in enumerate(zip(centres, vis, strict=True)):
        if v:
            out[k] = np.exp(-((xx - c[0]) ** 2 + (yy - c[1]) ** 2) / (2 * sigma ** 2))
            i, j = int(round(c[1])), int(round(c[0]))
            if 0 <= i < H and 0 <= j < W:
                out[k, i, j] = 1.0  # the positive of the focal loss: the nearest cell
    return out


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss against Gaussian targets (peaks are 1)."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target > 0.99
    n_pos = pos.sum().clamp(min=1)
    lp = -(torch.log(p) * (1 - p) ** 2)[pos].sum()
    ln = -(torch.log(1 - p) * p ** 2 * (1 - target) ** 4)[~pos].sum()
    return (lp + ln) / n_pos


# ---------------------------------------------------------------------- augmentation
def augment(img: np.ndarray, uv: np.ndarray, rng: np.random.Generator, geometric: bool = True,
            max_rot_deg: float = 4.0, max_scale: float = 0.06, max_shift_px: float = 6.0,
            noise_std: float = 3.0):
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
        img = cv2.warpAffine(img, M, (W, H), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
        uv = uv @ M[:, :2].T + M[:, 2]
    x = img.astype(np.float32)
    x = x * rng.uniform(0.75, 1.25) * rng.uniform(0.9, 1.1, 3) + rng.uniform(-20, 20)
    if rng.random() < 0.3:
        x = cv2.GaussianBlur(x, (3, 3), rng.uniform(0.3, 1.0))
    x += rng.normal(0, noise_std, x.shape).astype(np.float32)
    return np.clip(x, 0, 255).astype(np.uint8), uv


def jitter_fill(img: np.ndarray, weight: np.ndarray, rng: np.random.Generator,
                max_blur_px: float = 1.5, max_sharpen: float = 1.5) -> np.ndarray:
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


def add_distractors(img: np.ndarray, uv: np.ndarray, vis: np.ndarray, rng: np.random.Generator,
                    n: int, side_px: float, min_dist_px: float) -> np.ndarray:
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
            c = pts[rng.integers(len(pts))] + rng.uniform(1.5, 4.0) * 2 * s * \
                np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)])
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
def hole_crop(img: np.ndarray, centre: np.ndarray, holes: np.ndarray, radii: np.ndarray,
              crop_px: int, scale: float):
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
    d2 = (g[None, None, :] - cells[:, 0, None, None]) ** 2 + \
         (g[None, :, None] - cells[:, 1, None, None]) ** 2  # (J, s, s)
    m = (d2 <= (r ** 2)[:, None, None]).any(0) if len(cells) else np.zeros((s, s), bool)
    x[:, m] = 0.0
    return np.concatenate([x, m[None].astype(np.float32)]), o


# ---------------------------------------------------------------------- the detector
class Detector:
    """The two trained stages; :meth:`predict` maps an RGB image to (K, 3) x, y, score."""

    def __init__(self, cfg: DetectorConfig, coarse: CoarseNet, refine: nn.Module,
                 meta: dict | None = None, device: str = "auto",
                 wide: ContextNet | None = None) -> None:
        self.cfg = cfg
        self.device = knn.device(device)
        self.coarse = coarse.to(self.device).eval()
        self.refine = refine.to(self.device).eval()
        self.wide = wide.to(self.device).eval() if wide is not None else None
        self.meta = meta or {}
        self.timing: dict = {}  # seconds the training took (kpwork.torchkit.load_timing)
        self._infer = knn.InferenceCache()  # BatchNorm folded, traced (kpwork.torchkit)

    @classmethod
    def new(cls, cfg: DetectorConfig) -> Detector:
        if cfg.hole and len(cfg.hole_radius_px) != cfg.n_keypoints:
            raise DetectorError(f"hole mode needs one hole_radius_px per keypoint "
                                f"({cfg.n_keypoints}), got {cfg.hole_radius_px}")
        if cfg.hole and cfg.refine_head == "regress":
            refine = ContextNet(cfg.n_keypoints, cfg.refine_width,
                                int(round(cfg.crop_px * cfg.refine_scale)))
        elif cfg.refine_head == "heatmap":
            refine = RefineNet(cfg.n_keypoints, cfg.refine_width, 4 if cfg.hole else 3,
                               cfg.down_kernel)
        else:
            raise DetectorError(f"refine_head {cfg.refine_head!r}: 'heatmap', or 'regress' "
                                "with hole mode")
        wide = None
        if cfg.wide_crop_px:
            if not cfg.hole or not cfg.wide_rho_px:
                raise DetectorError("a wide stage (wide_crop_px > 0) needs hole mode and "
                                    f"wide_rho_px, got hole={cfg.hole}, {cfg.wide_rho_px}")
            wide = ContextNet(cfg.n_keypoints, cfg.refine_width,
                              int(round(cfg.wide_crop_px * cfg.wide_scale)))
        return cls(cfg, CoarseNet(cfg.n_keypoints, cfg.coarse_width, cfg.down_kernel), refine,
                   wide=wide)

    def hole_stages(self):
        """Hole mode's context stages in order: (name, net, crop_px, scale, rho passes, head)."""
        c = self.cfg
        out = []
        if self.wide is not None:
            out.append(("wide", self.wide, c.wide_crop_px, c.wide_scale, tuple(c.wide_rho_px),
                        "regress"))
        out.append(("refine", self.refine, c.crop_px, c.refine_scale, tuple(c.hole_rho_px),
                    c.refine_head))
        return out

    def with_passes(self, wide_rho_px=None, hole_rho_px=None) -> Detector:
        """The same trained nets with another pass schedule (hole mode): ``()`` skips a
        stage, ``None`` keeps it. Training drew rho over each schedule's range, so passes
        within that range need no retraining."""
        if not self.cfg.hole:
            raise DetectorError("pass schedules belong to hole mode; this detector is plain")
        c = self.cfg
        cfg = replace(c, wide_rho_px=c.wide_rho_px if wide_rho_px is None else tuple(wide_rho_px),
                      hole_rho_px=c.hole_rho_px if hole_rho_px is None else tuple(hole_rho_px))
        d = Detector(cfg, self.coarse, self.refine, self.meta, str(self.device), self.wide)
        d.timing = self.timing
        d._infer = self._infer  # the nets are shared, so are their inference copies
        return d

    def hole_radii(self, rho: float) -> np.ndarray:
        """(K,) hole radius per keypoint for an estimate error up to ``rho`` pixels (the
        footprint may also grow by the training augmentation's scale, 6 %)."""
        return 1.08 * np.asarray(self.cfg.hole_radius_px, float) + rho + 1.0

    def _check(self, img: np.ndarray) -> None:
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise DetectorError(f"image must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
        if tuple(img.shape[:2]) != tuple(self.cfg.image_hw):
            raise DetectorError(f"image is {img.shape[1]}x{img.shape[0]}, the detector was "
                                f"trained on {self.cfg.image_hw[1]}x{self.cfg.image_hw[0]}")

    def downscale(self, img: np.ndarray) -> np.ndarray:
        H, W = self.cfg.image_hw
        s = self.cfg.coarse_scale
        return cv2.resize(img, (int(round(W * s)), int(round(H * s))),
                          interpolation=cv2.INTER_AREA)

    def crop_origin(self, uv: np.ndarray) -> np.ndarray:
        """(K, 2) integer top-left corners of the refine crops centred on ``uv`` (inside the
        image)."""
        H, W = self.cfg.image_hw
        S = self.cfg.crop_px
        o = np.round(np.asarray(uv) - (S - 1) / 2).astype(int)
        o[:, 0] = np.clip(o[:, 0], 0, W - S)
        o[:, 1] = np.clip(o[:, 1], 0, H - S)
        return o

    @torch.no_grad()
    def predict_batch(self, images) -> np.ndarray:
        """(B, K, 3): x, y (original pixels) and score in [0, 1] for each keypoint."""
        imgs = [np.asarray(i) for i in images]
        for i in imgs:
            self._check(i)
        K, S = self.cfg.n_keypoints, self.cfg.crop_px
        small = np.stack([self.downscale(i) for i in imgs])
        x = _to_tensor(small).to(self.device)
        logits = self._infer(self.coarse, x).cpu().numpy()  # (B, K, h, w)
        out = np.zeros((len(imgs), K, 3))
        if self.cfg.hole:
            for b in range(len(imgs)):
                cells, out[b, :, 2] = local_peak(logits[b])
                out[b, :, :2] = coarse_cell_to_px(self.cfg, cells)
            for _, net, crop, sc, rhos, head in self.hole_stages():
                out = self._refine_holes(imgs, out, net, crop, sc, rhos, head)
            return out
        crops, origins = [], []
        for b, img in enumerate(imgs):
            cells, score = local_peak(logits[b])
            uv0 = coarse_cell_to_px(self.cfg, cells)
            o = self.crop_origin(uv0)
            origins.append(o)
            crops += [img[y:y + S, x:x + S] for x, y in o]
            out[b, :, 2] = score
        x = _to_tensor(np.stack(crops)).to(self.device)
        r = self._infer(self.refine, x)  # (B*K, K, S, S)
        k_idx = torch.arange(len(crops)) % K
        own = r[torch.arange(len(crops)), k_idx]  # (B*K, S, S): keypoint k's map in crop k
        xy = local_soft_argmax(own).cpu().numpy()  # (B*K, 2)
        out[:, :, :2] = xy.reshape(len(imgs), K, 2) + np.concatenate(origins).reshape(-1, K, 2)
        return out

    @torch.no_grad()
    def _refine_holes(self, imgs: list[np.ndarray], out: np.ndarray, net: nn.Module,
                      crop_px: int, sc: float, rhos, head: str) -> np.ndarray:
        """Hole-mode passes of ``net`` over ``out`` (B, K, 3) estimates, in place: each pass
        crops around every estimate with every confident estimate blanked out."""
        K = self.cfg.n_keypoints
        for rho in rhos:
            radii = self.hole_radii(rho)
            xs, origins = [], []
            for b, img in enumerate(imgs):
                keep = out[b, :, 2] >= 0.3
                for k in range(K):
                    sel = keep.copy()
                    sel[k] = True
                    x, o = hole_crop(img, out[b, k, :2], out[b, sel, :2], radii[sel],
                                     crop_px, sc)
                    xs.append(x)
                    origins.append(o)
            r = self._infer(net, torch.from_numpy(np.stack(xs)).to(self.device))
            own = r[torch.arange(len(xs)), torch.arange(len(xs)) % K]
            if head == "regress":  # offsets from the crop's centre cell
                xy = own.cpu().numpy() + xs[0].shape[-1] / 2 - 0.5
            else:
                xy = local_soft_argmax(own).cpu().numpy()
            uv = (xy + 0.5) / sc - 0.5 + np.array(origins)
            out[:, :, :2] = uv.reshape(len(imgs), K, 2)
        return out

    def predict(self, image: np.ndarray) -> np.ndarray:
        """(K, 3) x, y (original pixels), score for one (H, W, 3) uint8 RGB image."""
        return self.predict_batch([image])[0]

    def predict_all(self, images, batch: int = 16) -> np.ndarray:
        """:meth:`predict_batch` over any number of images, ``batch`` at a time."""
        return np.concatenate([self.predict_batch(images[i:i + batch])
                               for i in range(0, len(images), batch)])

    def frame_ms(self, images, n: int) -> np.ndarray:
        """(n,) wall time in ms of :meth:`predict` on ``n`` single frames (cycling through
        ``images``): the batch-1 latency, pre- and post-processing included."""
        times = []
        for i in range(n):
            t0 = time.perf_counter()
            self.predict(images[i % len(images)])
            times.append(1e3 * (time.perf_counter() - t0))
        return np.array(times)

    def save(self, path: str | Path) -> None:
        knn.save_checkpoint(path, {"config": asdict(self.cfg), "coarse": self.coarse.state_dict(),
                                   "refine": self.refine.state_dict(), "meta": self.meta,
                                   "wide": self.wide.state_dict() if self.wide else None},
                            timing=self.timing)

    @classmethod
    def load(cls, path: str | Path, device: str = "auto", robot: str | None = None) -> Detector:
        """The detector saved at ``path``; with ``robot``, one trained for that robot.

        DetectorError names ``path`` when the file is missing, unreadable, another kind of
        checkpoint, a detector of another robot (when its meta records one) or its weights do
        not fit its config.
        """
        ck = knn.load_checkpoint(path, DetectorError, "detector checkpoint", kind="detector")
        knn.check_robot(path, ck.get("meta"), robot, DetectorError)
        try:
            c = {"down_kernel": 3, **ck["config"]}  # checkpoints older than the field
            c["image_hw"] = tuple(c["image_hw"])
            cfg = DetectorConfig(**c)
            d = cls.new(cfg)
            d.coarse.load_state_dict(ck["coarse"])
            d.refine.load_state_dict(ck["refine"])
            if d.wide is not None:
                d.wide.load_state_dict(ck["wide"])
        except (KeyError, TypeError, ValueError, RuntimeError) as e:
            raise DetectorError(f"detector checkpoint {path} does not fit its own config: "
                                f"{type(e).__name__}: {e}") from e
        out = cls(cfg, d.coarse, d.refine, ck.get("meta"), device, d.wide)
        out.timing = knn.load_timing(path)
        return out


PASSES = ("checkpoint", "no_wide", "coarse_only")


def apply_passes(det: Detector, passes: str = "checkpoint") -> Detector:
    """``det`` with the pass schedule ``passes``: ``"checkpoint"`` keeps the one it was saved
    with, ``"no_wide"`` skips a hole-mode detector's wide stage, ``"coarse_only"`` skips every
    context stage (the coarse net's estimate is the answer). The trained nets are shared."""
    if passes not in PASSES:
        raise DetectorError(f"detector passes {passes!r}: one of {PASSES}")
    if passes == "no_wide" and det.wide is not None:
        return det.with_passes((), None)
    if passes == "coarse_only":
        if not det.cfg.hole:
            raise DetectorError("detector passes 'coarse_only' need a hole-mode detector "
                                "(a plain one always refines its crops)")
        return det.with_passes((), ())
    return det


def load_with_passes(path: str | Path, passes: str = "checkpoint",
                     device: str = "auto", robot: str | None = None) -> Detector:
    """:meth:`Detector.load` (of ``robot``'s detector, when given) with the pass schedule
    ``passes`` (:func:`apply_passes`)."""
    return apply_passes(Detector.load(path, device, robot), passes)


def training_fingerprint(images: np.ndarray, uv: np.ndarray, vis: np.ndarray) -> str:
    """SHA-256 of a training set (images, labels, visibility): a checkpoint records it, so a
    rerun reuses a model only when trained on the very same pictures and labels."""
    h = hashlib.sha256()
    for a in (images, np.asarray(uv, np.float64), np.asarray(vis, bool)):
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).data)
    return h.hexdigest()


def load_trained(path: str | Path, cfg: DetectorConfig, tcfg: TrainConfig, images: np.ndarray,
                 uv: np.ndarray, vis: np.ndarray, device: str = "auto",
                 robot: str | None = None) -> Detector:
    """The checkpoint at ``path`` when :func:`train` made it with ``cfg`` and ``tcfg`` on
    exactly these training images and labels (a notebook rerun that only re-measures), for
    ``robot`` when given; else DetectorError naming each value that differs."""
    det = Detector.load(path, device, robot)
    want = {"net." + k: v for k, v in asdict(cfg).items()}
    want.update({"train." + k: v for k, v in asdict(tcfg).items()})
    want["train_data"] = training_fingerprint(images, uv, vis)
    have = {"net." + k: v for k, v in asdict(det.cfg).items()}
    have.update({"train." + k: v for k, v in det.meta.get("train", {}).items()})
    have["train_data"] = det.meta.get("train_data")
    diff = knn.trained_otherwise(want, have)
    if diff:
        raise DetectorError(f"{path} was trained otherwise; (checkpoint, asked): {diff}")
    return det


# ---------------------------------------------------------------------- training
@dataclass(frozen=True)
class TrainConfig:
    coarse_steps: int = 1500
    refine_steps: int = 1500
    wide_steps: int = 0  # hole mode's wide stage (when the detector has one)
    batch_coarse: int = 16
    batch_refine: int = 64
    lr: float = 2e-3
    coord_weight: float = 0.2
    shift_px: float = 8.0  # refine crops are centred this far (uniform) from the truth
    seed: int = 0
    threads: int = 2  # torch threads while training: part of what the figures depend on
    val_every: int = 250
    distractors: int = 0  # inpainted marker-sized blobs away from the keypoints, per sample
    distractor_side_px: float = 30.0  # their side in original pixels
    # per coarse sample, the chance that the pixels inside the inpainting mask (``masks`` of
    # :func:`train`) are blurred or sharpened by a random amount (:func:`jitter_fill`)
    fill_jitter: float = 0.0
    fill_blur_px: float = 1.5  # its largest blur sigma, in coarse-input pixels
    fill_sharpen: float = 1.5  # its largest unsharp-masking amount
    # weight of an L1 loss (in output cells) on the coarse net's decoded sub-cell position
    # (:func:`peak_centroid`) beside its focal loss; 0: the focal loss alone
    coarse_coord_weight: float = 0.0


def train(images: np.ndarray, uv: np.ndarray, vis: np.ndarray, val_images: np.ndarray,
          val_uv: np.ndarray, val_vis: np.ndarray, cfg: DetectorConfig = DetectorConfig(),
          tcfg: TrainConfig = TrainConfig(), progress: bool = True,
          checkpoint: str | Path | None = None, device: str = "auto",
          masks: np.ndarray | None = None, time_limit_s: float = math.inf,
          robot: str | None = None):
    """Train both stages, each for exactly its steps (``tcfg``), on ``tcfg.threads`` threads
    with torch's deterministic algorithms: the same inputs give the same checkpoint bytes.
    Past ``time_limit_s`` seconds (all stages together) it raises
    :class:`kpwork.torchkit.TrainingTimeLimit` and saves nothing.

    images : (N, H, W, 3) uint8 training images; uv : (N, K, 2) keypoints (original pixels);
    vis : (N, K) bool, False where the label has no position. The val_* arrays likewise.
    masks : (N, H, W) the images' inpainting masks (nonzero: filled), for ``fill_jitter``.
    robot : the robot the images show, recorded in the checkpoint's meta so that a loader
    asking for another robot's detector is refused (:meth:`Detector.load`); None records none.
    Returns (Detector, history: list of dicts with stage, step, loss, val_err_px...); the
    seconds it took are in the detector's ``timing``.
    """
    if len(images) == 0:
        raise DetectorError("no training images")
    with knn.reproducible(tcfg.seed, tcfg.threads):
        return _train(images, uv, vis, val_images, val_uv, val_vis, cfg, tcfg, progress,
                      checkpoint, masks, time_limit_s, robot)


def _train(images, uv, vis, val_images, val_uv, val_vis, cfg, tcfg, progress, checkpoint,
           masks, time_limit_s, robot=None):
    rng = np.random.default_rng(tcfg.seed)
    det = Detector.new(cfg)
    dev = det.device
    history: list[dict] = []
    t0 = time.perf_counter()
    small = np.stack([det.downscale(i) for i in images])  # (N, h, w, 3)
    small_val = np.stack([det.downscale(i) for i in val_images]) if len(val_images) else small[:0]
    h, w = small.shape[1:3]
    if tcfg.fill_jitter > 0:
        if masks is None or len(masks) != len(images):
            raise DetectorError(f"fill_jitter {tcfg.fill_jitter} needs one mask per training "
                                f"image, got {None if masks is None else len(masks)}")
        if np.shape(masks)[1:3] != images.shape[1:3]:
            raise DetectorError(f"masks are {np.shape(masks)[1:3]}, the training images "
                                f"{images.shape[1:3]}")
        # the masks at the coarse scale, area-averaged: a soft blend weight per pixel
        small_w = np.stack([cv2.resize((np.asarray(m) > 0).astype(np.float32), (w, h),
                                       interpolation=cv2.INTER_AREA) for m in masks])
    wide_steps = tcfg.wide_steps if det.wide is not None else 0
    if det.wide is not None and wide_steps < 1:
        raise DetectorError("the detector has a wide stage: wide_steps must be >= 1")
    limit = (t0, time_limit_s, tcfg.coarse_steps + wide_steps + tcfg.refine_steps)

    # stage 1: coarse heatmaps on the downscaled image
    net = det.coarse.train()
    opt, sched = knn.optimiser(net.parameters(), tcfg.lr, tcfg.coarse_steps)
    s = cfg.coarse_scale
    for step in tqdm(range(tcfg.coarse_steps), desc="coarse", disable=not progress):
        idx = rng.integers(0, len(small), tcfg.batch_coarse)
        xs, ts, cs = [], [], []
        for i in idx:
            kp_s = (uv[i] + 0.5) * s - 0.5
            src = small[i]
            if tcfg.fill_jitter > 0 and rng.random() < tcfg.fill_jitter:
                src = jitter_fill(src, small_w[i], rng, tcfg.fill_blur_px, tcfg.fill_sharpen)
            src = add_distractors(src, kp_s, vis[i], rng, tcfg.distractors,
                                  tcfg.distractor_side_px * s, tcfg.distractor_side_px * s)
            img, kp = augment(src, kp_s, rng, max_shift_px=6 * s * 4)
            xs.append(img)
            cells = ((kp + 0.5) - 0.5 * 2) / 2  # scaled pixels -> output cells
            ts.append(_gaussians((h // 2, w // 2), cells, vis[i], cfg.sigma_coarse))
            cs.append(cells)
        logits = net(_to_tensor(np.stack(xs)).to(dev))
        loss = focal_loss(logits, torch.from_numpy(np.stack(ts)).to(dev))
        if tcfg.coarse_coord_weight > 0:
            tgt = torch.from_numpy(np.stack(cs)).float().to(dev)
            cen, inside = peak_centroid(logits, tgt)
            use = inside & torch.from_numpy(vis[idx]).to(dev)
            if bool(use.any()):
                loss = loss + tcfg.coarse_coord_weight * (cen - tgt).abs().sum(-1)[use].mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        rec = {"stage": "coarse", "step": step, "loss": loss.item()}
        if (step + 1) % tcfg.val_every == 0 or step == tcfg.coarse_steps - 1:
            rec["val_err_px"] = _val_coarse(det, small_val, val_uv, val_vis)
            net.train()
        history.append(rec)
        _check_limit(history, limit)
    det.coarse.eval()

    # stage 2: refinement on full-resolution crops around (shifted) true keypoints
    if cfg.hole:
        for name, net, crop, sc, rhos, _head in det.hole_stages():
            steps = wide_steps if name == "wide" else tcfg.refine_steps
            _train_refine_holes(det, name, net, crop, sc, rhos, steps, images, uv, vis,
                                val_images, val_uv, val_vis, tcfg, rng, history, limit,
                                progress)
    else:
        _train_refine(det, images, uv, vis, val_images, val_uv, val_vis, tcfg, rng, history,
                      limit, progress)
    det.refine.eval()
    planned = {"coarse": tcfg.coarse_steps, "wide": wide_steps, "refine": tcfg.refine_steps}
    det.meta = {"train": asdict(tcfg), "lr_schedule": knn.SCHEDULE,
                "steps_planned": sum(planned.values()), "steps_done": len(history),
                **{f"{k}_steps_planned": v for k, v in planned.items()},
                **{f"{k}_steps_done": sum(h["stage"] == k for h in history) for k in planned},
                "n_train": int(len(images)), "train_data": training_fingerprint(images, uv, vis),
                "history": history}
    if robot is not None:  # only when named: a checkpoint keeps its bytes otherwise
        det.meta["robot"] = str(robot)
    det.timing = {"train_s": time.perf_counter() - t0}
    if checkpoint is not None:
        det.save(checkpoint)
    return det, history


def _check_limit(history: list[dict], limit: tuple) -> None:
    """The detector training's wall-clock guard after each step (:func:`kpwork.torchkit.
    check_time_limit`); ``limit`` is (t0, limit_s, steps planned over all stages)."""
    t0, limit_s, planned = limit
    knn.check_time_limit(f"detector training ({history[-1]['stage']} stage)", t0, limit_s,
                         len(history), planned, "time_limit_s")


def _refine_step(det, net, opt, sched, x, tgt, kk, cs, tcfg, scale: float = 1.0):
    """One refinement step: focal loss on the heatmaps plus L1 on keypoint kk's soft-argmax
    (cs: the true positions in cells); returns (loss, coordinate error in original px)."""
    dev = det.device
    logits = net(x.to(dev))  # (B, K, S, S), or (B, K, 2) for a regression head
    own = logits[torch.arange(len(kk)), torch.as_tensor(kk)]  # (B, S, S)
    regress = logits.ndim == 3  # offsets from the crop's centre cell
    xy = own + (x.shape[-1] / 2 - 0.5) if regress else local_soft_argmax(own)
    coord = (xy - torch.as_tensor(np.array(cs), dtype=xy.dtype, device=dev)).abs().mean() / scale
    loss = coord if regress else focal_loss(logits, tgt.to(dev)) + tcfg.coord_weight * coord
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    sched.step()
    return loss.item(), coord.item()


def _train_refine_holes(det, name, net, S, sc, rhos, steps, images, uv, vis, val_images, val_uv,
                        val_vis, tcfg, rng, history, limit, progress):
    """Hole-mode refinement: each sample is a crop centred on an estimate drawn uniformly in
    a disc of radius rho around the true point (rho log-uniform over the pass schedule's
    range), every visible keypoint blanked by a disc of ``hole_radii(rho)`` around its own
    such estimate - the same picture the detector makes at test time, whatever the images'
    markers looked like."""
    cfg = det.cfg
    net.train()
    opt, sched = knn.optimiser(net.parameters(), tcfg.lr, steps)
    rho_lo, rho_hi = min(rhos), max(rhos)
    n_cells = int(round(S * sc))
    pairs = np.argwhere(vis)
    if len(pairs) == 0:
        raise DetectorError("no visible keypoint in the training set")
    pad = int(np.ceil(rho_hi)) + 4
    for step in tqdm(range(steps), desc=name, disable=not progress):
        sel = pairs[rng.integers(0, len(pairs), tcfg.batch_refine)]
        xs, ts, kk, cs = [], [], [], []
        for i, k in sel:
            rho = float(np.exp(rng.uniform(np.log(rho_lo), np.log(rho_hi))))
            win, o = _padded_window(images[i], uv[i, k], S + 2 * pad)
            img, kp = augment(win, uv[i] - o, rng, max_shift_px=0.0)
            a = rng.uniform(0, 2 * np.pi, len(kp))
            est = kp + (rho * np.sqrt(rng.uniform(0, 1, len(kp))))[:, None] * \
                np.stack([np.cos(a), np.sin(a)], 1)
            x, oc = hole_crop(img, est[k], est[vis[i]], det.hole_radii(rho)[vis[i]], S, sc)
            local = (kp - oc + 0.5) * sc - 0.5  # cells
            inside = (local >= 0).all(1) & (local <= n_cells - 1).all(1) & vis[i]
            own = np.zeros(len(kp), bool)
            own[k] = True
            xs.append(x)
            ts.append(_gaussians((n_cells, n_cells), local, inside & own, cfg.sigma_refine))
            kk.append(k)
            cs.append(local[k])
        loss, coord = _refine_step(det, net, opt, sched, torch.from_numpy(np.stack(xs)),
                                   torch.from_numpy(np.stack(ts)), kk, cs, tcfg, sc)
        rec = {"stage": name, "step": step, "loss": loss, "coord_err_px": coord}
        if name == "refine" and ((step + 1) % tcfg.val_every == 0 or step == steps - 1):
            net.eval()
            rec["val_err_px"] = _val_full(det, val_images, val_uv, val_vis)
            net.train()
        history.append(rec)
        _check_limit(history, limit)
    net.eval()


def _train_refine(det, images, uv, vis, val_images, val_uv, val_vis, tcfg, rng, history,
                  limit, progress):
    cfg = det.cfg
    net = det.refine.train()
    opt, sched = knn.optimiser(net.parameters(), tcfg.lr, tcfg.refine_steps)
    S = cfg.crop_px
    pairs = np.argwhere(vis)  # (M, 2) image, keypoint
    if len(pairs) == 0:
        raise DetectorError("no visible keypoint in the training set")
    pad = S  # crops are cut from a padded window so that augmentation has context
    for step in tqdm(range(tcfg.refine_steps), desc="refine", disable=not progress):
        sel = pairs[rng.integers(0, len(pairs), tcfg.batch_refine)]
        xs, ts, kk, cs = [], [], [], []
        for i, k in sel:
            c = uv[i, k] + rng.uniform(-tcfg.shift_px, tcfg.shift_px, 2)
            win, o = _padded_window(images[i], c, S + 2 * pad)
            win = add_distractors(win, uv[i] - o, vis[i], rng, tcfg.distractors,
                                  tcfg.distractor_side_px, tcfg.distractor_side_px)
            img, kp = augment(win, uv[i] - o, rng, max_shift_px=0.0)
            x0 = pad + int(rng.integers(-2, 3))
            y0 = pad + int(rng.integers(-2, 3))
            crop = img[y0:y0 + S, x0:x0 + S]
            local = kp - [x0, y0]
            xs.append(crop)
            inside = (local >= 0).all(1) & (local <= S - 1).all(1) & vis[i]
            ts.append(_gaussians((S, S), local, inside, cfg.sigma_refine))
            kk.append(k)
            cs.append(local[k])
        loss, coord = _refine_step(det, net, opt, sched, _to_tensor(np.stack(xs)),
                                   torch.from_numpy(np.stack(ts)), kk, cs, tcfg)
        rec = {"stage": "refine", "step": step, "loss": loss, "coord_err_px": coord}
        if (step + 1) % tcfg.val_every == 0 or step == tcfg.refine_steps - 1:
            det.refine.eval()
            rec["val_err_px"] = _val_full(det, val_images, val_uv, val_vis)
            net.train()
        history.append(rec)
        _check_limit(history, limit)


def _padded_window(img: np.ndarray, centre: np.ndarray, size: int):
    """A (size, size) window of ``img`` centred on ``centre`` (replicated at the border) and
    its top-left corner in image pixels."""
    o = np.round(np.asarray(centre) - (size - 1) / 2).astype(int)
    H, W = img.shape[:2]
    x0, y0 = o
    pad_l, pad_t = max(0, -x0), max(0, -y0)
    pad_r, pad_b = max(0, x0 + size - W), max(0, y0 + size - H)
    win = img[max(y0, 0):min(y0 + size, H), max(x0, 0):min(x0 + size, W)]
    if pad_l or pad_t or pad_r or pad_b:
        win = cv2.copyMakeBorder(win, pad_t, pad_b, pad_l, pad_r, cv2.BORDER_REPLICATE)
    return win, o


@torch.no_grad()
def _val_coarse(det: Detector, small, uv, vis) -> float:
    if len(small) == 0:
        return float("nan")
    det.coarse.eval()
    logits = det.coarse(_to_tensor(small).to(det.device)).cpu().numpy()
    errs = []
    for b in range(len(small)):
        cells, _ = local_peak(logits[b])
        e = np.linalg.norm(coarse_cell_to_px(det.cfg, cells) - uv[b], axis=1)
        errs += list(e[vis[b]])
    return float(np.mean(errs))


@torch.no_grad()
def _val_full(det: Detector, images, uv, vis) -> float:
    if len(images) == 0:
        return float("nan")
    pred = det.predict_all(images)
    return float(np.linalg.norm(pred[..., :2] - uv, axis=-1)[vis].mean())
