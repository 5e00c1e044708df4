"""Inpainting the markers away: OpenCV baselines and a small learned inpainter (LaMa-like).

One interface for every method: ``inpaint(image, mask, method, model)`` returns an image of the
same size where only the masked pixels may change.

The learned inpainter follows LaMa's idea (fast Fourier convolutions give every layer an
image-wide receptive field) at a size a 2-core CPU trains in minutes: it works on crops around
each masked region and pastes the result back, so its cost scales with the masks, not the
image. No pretrained weights exist here, so it is trained from scratch on the workbook's own
marker-free renders, which is what seed 000 did to adapt big-lama to its robot.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

from . import torchkit as knn

METHODS = ("telea", "ns", "learned")
# How the learned inpainter tiles an image into network windows; part of an inpainted
# dataset's identity (kpwork.inpaint_stage), so a change here re-inpaints instead of reusing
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
        raise InpaintError(f"mask covers {frac:.0%} of the image (more than {max_mask_frac:.0%}); "
                           "there is too little image left to inpaint from")
    return m


def inpaint(image: np.ndarray, mask: np.ndarray, method: str = "telea", model=None,
            radius_px: float = 3.0, marker_map: np.ndarray | None = None) -> np.ndarray:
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


# ---------------------------------------------------------------------- quality metrics
def region_metrics(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray,
                   ring_px: int = 4, small_factor: int = 4) -> dict[str, float]:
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
    _, ssim_map = structural_similarity(gt, pred, channel_axis=2, data_range=255,
                                        gaussian_weights=True, sigma=1.5,
                                        use_sample_covariance=False, full=True)
    ssim_map = ssim_map.mean(axis=2)
    d = pred.astype(np.float64) - gt.astype(np.float64)
    out = {}
    for name, region in (("mask", m), ("ring", ring)):
        if not region.any():
            out.update({f"psnr_{name}_db": float("nan"), f"ssim_{name}": float("nan"),
                        f"l1_{name}": float("nan")})
            continue
        mse = float((d[region] ** 2).mean())
        out[f"psnr_{name}_db"] = 10 * math.log10(255.0 ** 2 / max(mse, 1e-10))
        out[f"ssim_{name}"] = float(ssim_map[region].mean())
        out[f"l1_{name}"] = float(np.abs(d[region]).mean())
    small_m = area_downscale(m, small_factor) > 0.5  # the cells that are mostly masked
    if not small_m.any():
        out["psnr_mask_small_db"] = float("nan")
    else:
        ds = area_downscale(d, small_factor)
        mse = float((ds[small_m].astype(np.float64) ** 2).mean())
        out["psnr_mask_small_db"] = 10 * math.log10(255.0 ** 2 / max(mse, 1e-10))
    return out


def area_downscale(a: np.ndarray, factor: int) -> np.ndarray:
    """``a`` (H, W[, C]) as float32, averaged over ``factor`` x ``factor`` cells (OpenCV's
    INTER_AREA), whole cells only (a remainder at the bottom or right is dropped)."""
    f = int(factor)
    h, w = (a.shape[0] // f) * f, (a.shape[1] // f) * f
    return cv2.resize(np.asarray(a[:h, :w], np.float32), (w // f, h // f),
                      interpolation=cv2.INTER_AREA)


def fill_window(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray, erode_px: int = 2,
                pad: int = 4):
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
    return (pred[y0:y1, x0:x1].astype(np.float32), gt[y0:y1, x0:x1].astype(np.float32),
            inner[y0:y1, x0:x1])


def fill_offset(windows, iters: int = 20, tol_px: float = 1e-3,
                max_px: float = 3.0) -> tuple[float, float]:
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
            moved = cv2.warpAffine(g, M, g.shape[1::-1], flags=cv2.INTER_CUBIC,
                                   borderMode=cv2.BORDER_REPLICATE)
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


# ---------------------------------------------------------------------- the network
EXEMPLAR_CHANNELS = 4  # an exemplar map's RGB - 0.5 and its presence (NetConfig.exemplar)


def exemplar_map(fill: np.ndarray, covered: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 4) float32 map of an exemplar fill (:meth:`kpwork.exemplar.ExemplarBank.fill`,
    (H, W, 3) uint8) for a net with ``NetConfig.exemplar``: RGB / 255 - 0.5 and 1, or 0
    wherever ``covered`` (H, W) bool is False (a masked pixel no exemplar filled); the net
    reads it inside the mask only."""
    fill = np.asarray(fill)
    if fill.ndim != 3 or fill.shape[2] != 3:
        raise InpaintError(f"an exemplar fill is (H, W, 3), got {fill.shape}")
    out = np.ones((*fill.shape[:2], EXEMPLAR_CHANNELS), np.float32)
    out[..., :3] = fill.astype(np.float32) / 255.0 - 0.5
    if covered is not None:
        out[~np.asarray(covered, bool)] = 0.0
    return out


class FourierUnit(nn.Module):
    """Pointwise convolution in the frequency domain: every output pixel sees the whole crop."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(2 * c, 2 * c, 1, bias=False)
        self.bn = nn.BatchNorm2d(2 * c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        f = torch.fft.rfft2(x, norm="ortho")  # (B, C, H, W//2+1) complex
        f = torch.cat([f.real, f.imag], dim=1)  # (B, 2C, H, W//2+1)
        f = F.gelu(self.bn(self.conv(f)))
        re, im = f.chunk(2, dim=1)
        return torch.fft.irfft2(torch.complex(re, im), s=(H, W), norm="ortho")  # (B, C, H, W)

    def fold_bn(self) -> None:
        """Inference only (:func:`kpwork.torchkit.fuse_conv_bn`): the BatchNorm into the conv."""
        self.conv, self.bn = knn.scale_conv(self.conv, self.bn, True), nn.Identity()


class FFC(nn.Module):
    """Fast Fourier convolution (Chi et al. 2020, as in LaMa): a local branch (3x3 convs) and a
    global branch (spectral transform), exchanging information both ways."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.cl = c // 2
        self.cg = c - self.cl
        self.ll = nn.Conv2d(self.cl, self.cl, 3, padding=1, bias=False)
        self.gl = nn.Conv2d(self.cg, self.cl, 3, padding=1, bias=False)
        self.lg = nn.Conv2d(self.cl, self.cg, 3, padding=1, bias=False)
        self.pre = nn.Sequential(nn.Conv2d(self.cg, self.cg // 2, 1, bias=False),
                                 nn.BatchNorm2d(self.cg // 2), nn.GELU())
        self.fu = FourierUnit(self.cg // 2)
        self.post = nn.Conv2d(self.cg // 2, self.cg, 1, bias=False)
        self.bn_l, self.bn_g = nn.BatchNorm2d(self.cl), nn.BatchNorm2d(self.cg)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        xl, xg = x[:, :self.cl], x[:, self.cl:]
        p = self.pre(xg)
        yl = self.ll(xl) + self.gl(xg)
        yg = self.lg(xl) + self.post(p + self.fu(p))
        return F.gelu(torch.cat([self.bn_l(yl), self.bn_g(yg)], dim=1))

    def fold_bn(self) -> None:
        """Inference only (:func:`kpwork.torchkit.fuse_conv_bn`): each output BatchNorm into the
        convolutions summed before it (its shift into one of them)."""
        self.ll, self.gl = (knn.scale_conv(self.ll, self.bn_l, True),
                            knn.scale_conv(self.gl, self.bn_l, False))
        self.lg, self.post = (knn.scale_conv(self.lg, self.bn_g, True),
                              knn.scale_conv(self.post, self.bn_g, False))
        self.bn_l, self.bn_g = nn.Identity(), nn.Identity()


class FFCResBlock(nn.Module):
    def __init__(self, c: int) -> None:
        super().__init__()
        self.a, self.b = FFC(c), FFC(c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.b(self.a(x))


@dataclass(frozen=True)
class NetConfig:
    width: int = 24  # channels at full resolution; x2 and x4 below
    blocks: int = 4  # FFC residual blocks at 1/4 resolution
    crop_px: int = 96  # training crop; inference crops are at least this
    # stride-2 kernel of the encoder: 4 centres an output cell between its input pixels,
    # where the decoder's bilinear upsampling (align_corners=False) puts it back; 3, the
    # checkpoints before 2026-12-17, centres it on a pixel, so that each level's features
    # came back displaced by half a pixel of that level against the skip connection
    # (kpwork.torchkit.down_conv). The half-pixel offset the fills still showed after that was the
    # old fill_offset's own bias (see fill_offset).
    down_kernel: int = 4
    # resolution the net works at, as a fraction of the image's (1, 1/2 or 1/4): windows and
    # training patches are area-downscaled by it and the fill bilinearly upscaled back.
    # Notebook 04's detector reads images at a quarter of their size, where a fill needs its
    # low frequencies right. At 1/2 a training step took 0.34 s against 0.84 s here (the
    # batches' loading and masks do not shrink with it).
    scale: float = 1.0
    # below full scale, the mask channel carries each net pixel's masked share of its cell
    # instead of 1: the binary grown mask puts its centroid 0.48 px RMS from the marker's
    # centre (the keypoint) at 1/4, and the fill paints the joint about half-way towards
    # it (README, "The fill paints the joint where its mask is"). In one trial the
    # detector trained on its fill erred as much as without it (0.801 against 0.807 px),
    # so it is off by default; the checkpoints made before it load without it.
    soft_mask: bool = False
    # the marker ids whose detections the net reads beside the mask (markers.marker_map: each
    # masked pixel's coordinates in its marker's plane and a one-hot of the id, 2 + len
    # channels); empty: the mask alone, as the checkpoints made before it. In one trial the
    # detector trained on its fill erred as much as without it (0.804 against 0.776 px;
    # README, "The markers' pose does not improve the fill"), so it is off by default.
    marker_ids: tuple = ()
    # the net reads, beside the mask, an exemplar fill (kpwork.exemplar: the clean renders of
    # the training configurations whose markers' surroundings look most alike, warped into
    # place; inpaint_stage.exemplar_map) and learns to correct it: 4 channels, the exemplar's
    # RGB - 0.5 and 1 inside the mask (0 where a sample has none). Off: the checkpoints
    # made before it.
    exemplar: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "marker_ids", tuple(int(i) for i in self.marker_ids))
        if self.exemplar and self.marker_ids:
            raise InpaintError("NetConfig: exemplar and marker_ids are two kinds of map; "
                               f"set one (marker_ids {self.marker_ids})")
        if self.scale not in (1.0, 0.5, 0.25):
            raise InpaintError(f"NetConfig.scale must be 1, 0.5 or 0.25, got {self.scale!r}")
        if self.crop_px * self.scale % 4:
            raise InpaintError(f"NetConfig.crop_px {self.crop_px} x scale {self.scale} must be a "
                               "multiple of 4 (the net halves it twice)")

    @property
    def map_channels(self) -> int:
        """Channels of the map the net reads beside the mask (0: none): the marker map's
        or the exemplar's."""
        if self.exemplar:
            return EXEMPLAR_CHANNELS
        return 2 + len(self.marker_ids) if self.marker_ids else 0

    @property
    def multiple(self) -> int:
        """Window sides in image pixels must be multiples of this."""
        return int(round(4 / self.scale))


class InpaintNet(nn.Module):
    """Masked image (B, 4 + map_channels, H, W) in, RGB (B, 3, H, W) in [0, 1] out; H, W
    multiples of 4.

    Encoder to 1/4 resolution, FFC residual blocks there, decoder with skip connections.
    Convolutions pad with zeros, not LaMa's reflection: the crops carry context around every
    mask, and the reflection pad cost 17 % of the inference time on this CPU.
    """

    def __init__(self, cfg: NetConfig = NetConfig()) -> None:
        super().__init__()
        c = cfg.width

        def conv(i, o, k=3, s=1):
            return nn.Sequential(nn.Conv2d(i, o, k, s, k // 2),
                                 nn.BatchNorm2d(o), nn.GELU())

        self.e0 = conv(4 + cfg.map_channels, c, 5)  # (B, c, H, W)
        def down(i, o):
            return nn.Sequential(knn.down_conv(i, o, cfg.down_kernel),
                                 nn.BatchNorm2d(o), nn.GELU())

        self.e1 = down(c, 2 * c)  # (B, 2c, H/2, W/2)
        self.e2 = down(2 * c, 4 * c)  # (B, 4c, H/4, W/4)
        self.body = nn.Sequential(*[FFCResBlock(4 * c) for _ in range(cfg.blocks)])
        self.d1 = conv(4 * c + 2 * c, 2 * c)  # after x2 upsampling, with skip e1
        self.d0 = conv(2 * c + c, c)  # after x2 upsampling, with skip e0
        self.out = nn.Conv2d(c, 3, 3, padding=1)
        self.exemplar = cfg.exemplar
        if cfg.exemplar:  # a correction of the exemplar, zero at the start: the net begins
            self.delta = nn.Conv2d(c, 3, 3, padding=1)  # where the exemplar is
            nn.init.zeros_(self.delta.weight)
            nn.init.zeros_(self.delta.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e0 = self.e0(x)
        e1 = self.e1(e0)
        z = self.body(self.e2(e1))
        z = self.d1(torch.cat([F.interpolate(z, scale_factor=2, mode="bilinear"), e1], 1))
        z = self.d0(torch.cat([F.interpolate(z, scale_factor=2, mode="bilinear"), e0], 1))
        free = torch.sigmoid(self.out(z))
        if not self.exemplar:
            return free
        # where an exemplar lies (its presence channel, 0 outside the mask) the output is the
        # exemplar plus a learned correction, elsewhere the net's own fill
        ex, pres = x[:, 4:7] + 0.5, x[:, 7:8]
        return pres * (ex + self.delta(z)) + (1 - pres) * free


def downscale_masked(img: np.ndarray, mask: np.ndarray, scale: float, coverage: bool = False):
    """((h, w, 3) uint8, (h, w) bool) downscaled by ``scale`` (sides divisible by 1/scale):
    the image by area, the mask to every cell that any masked pixel touches, so that an
    unmasked cell holds no masked pixel (no marker leaks into the net's context).
    With ``coverage`` also returns each cell's masked share, (h * scale, w * scale) float32
    (nonzero exactly where the grown mask is)."""
    mask = np.asarray(mask, bool)
    if scale == 1.0:
        return (img, mask, mask.astype(np.float32)) if coverage else (img, mask)
    h, w = mask.shape
    size = (int(round(w * scale)), int(round(h * scale)))
    small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    f = int(round(1 / scale))
    cells = mask.reshape(h // f, f, w // f, f)
    m = cells.any(axis=(1, 3))
    if coverage:
        return small, m, cells.mean(axis=(1, 3), dtype=np.float32)
    return small, m


def downscale_map(mmap: np.ndarray, scale: float) -> np.ndarray:
    """(h, w, C) marker map (markers.marker_map) area-averaged to the net's resolution: in a
    cell the plane coordinates average to about their value at its centre (the homography is
    near affine over a few pixels)."""
    if scale == 1.0:
        return np.asarray(mmap, np.float32)
    h, w = mmap.shape[:2]
    f = int(round(1 / scale))
    return np.asarray(mmap, np.float32).reshape(h // f, f, w // f, f, -1).mean(axis=(1, 3))


def _to_input(img: np.ndarray, m: np.ndarray, cov: np.ndarray | None = None,
              mmap: np.ndarray | None = None) -> torch.Tensor:
    """(N, h, w, 3) uint8 and (N, h, w) bool -> (N, 4, h, w) float: masked RGB - 0.5, and the
    mask, or ``cov`` (N, h, w), the masked share of each pixel, where given (NetConfig.soft_mask);
    with ``mmap`` (N, h, w, C), the marker map, also its C channels inside the mask."""
    x = torch.from_numpy(img).float().div_(255.0).permute(0, 3, 1, 2)  # (N, 3, h, w)
    mm = torch.from_numpy(m.astype(np.float32))[:, None]  # (N, 1, h, w)
    ch = mm if cov is None else torch.from_numpy(np.asarray(cov, np.float32))[:, None]
    parts = [(x - 0.5) * (1 - mm), ch]
    if mmap is not None:
        parts.append(torch.from_numpy(np.asarray(mmap, np.float32)).permute(0, 3, 1, 2) * mm)
    return torch.cat(parts, dim=1)


def crop_windows(mask: np.ndarray, min_crop_px: int, context_px: int = 24, multiple: int = 4):
    """Windows (x0, y0, w, h) covering every connected mask region with context.

    Regions whose context boxes overlap are merged. Each window is the region's box grown by
    ``context_px`` on every side, at least ``min_crop_px`` on each side, its sides multiples of
    ``multiple`` for the network (4; 8 for a net at half resolution); a window at the border
    is shifted inside the image (never padded).
    Rectangles, not squares: an elongated region (a marker seen obliquely, two merged
    markers) costs its own area, which is 16 % less network input than squares on the test
    images (and an in-mask PSNR no worse).
    """
    H, W = mask.shape
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    boxes = [list(stats[i, :4]) for i in range(1, n)]  # x, y, w, h
    boxes = [[x, y, x + w, y + h] for x, y, w, h in boxes]
    merged = True
    while merged:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                a, b = boxes[i], boxes[j]
                ga = [a[0] - context_px, a[1] - context_px, a[2] + context_px, a[3] + context_px]
                if ga[0] < b[2] and b[0] < ga[2] and ga[1] < b[3] and b[1] < ga[3]:
                    boxes[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break

    def span(a0: int, a1: int, n_px: int) -> tuple[int, int]:
        size = max(min_crop_px, a1 - a0 + 2 * context_px)
        size = min(int(math.ceil(size / multiple) * multiple), (n_px // multiple) * multiple)
        return int(np.clip(round((a0 + a1) / 2 - size / 2), 0, n_px - size)), size

    wins = []
    for x0, y0, x1, y1 in boxes:
        (wx, w), (wy, h) = span(x0, x1, W), span(y0, y1, H)
        wins.append((wx, wy, w, h))
    return wins


class LearnedInpainter:
    """A trained :class:`InpaintNet` with the crop-and-paste inference around each mask.

    The windows of one image run in parallel, one per thread, each on one intra-op thread:
    a window is too small for two threads to share its convolutions well on this 2-core CPU
    (kpwork's passive OpenMP threads pay a wake-up per operation, see :mod:`kpwork.torchkit`), but
    two windows at once use both cores (1.5x the images per second here). ``workers``
    defaults to torch's thread count, so a process pinned to one thread (the dataset
    workers of :mod:`kpwork.inpaint_stage`) runs its windows in turn.
    """

    def __init__(self, net: InpaintNet, cfg: NetConfig, device: str = "auto",
                 meta: dict | None = None, workers: int | None = None) -> None:
        self.device = knn.device(device)
        self.net = net.to(self.device).eval()
        self.cfg = cfg
        self.meta = meta or {}
        self.timing: dict = {}  # seconds the training took (kpwork.torchkit.load_timing)
        self.workers = workers
        self._infer = knn.InferenceCache()  # BatchNorm folded, traced (kpwork.torchkit)
        self._pool: ThreadPoolExecutor | None = None
        self._pool_size = 0

    def _window(self, image: np.ndarray, m: np.ndarray, win: tuple,
                mmap: np.ndarray | None = None) -> np.ndarray:
        x, y, w, h = win
        img, mm, *cov = downscale_masked(image[y:y + h, x:x + w], m[y:y + h, x:x + w],
                                         self.cfg.scale, coverage=self.cfg.soft_mask)
        cov = cov[0][None] if cov else None
        mw = None if mmap is None else downscale_map(mmap[y:y + h, x:x + w], self.cfg.scale)[None]
        pred = self._infer(self.net, _to_input(img[None], mm[None], cov, mw).to(self.device))
        out = pred[0].permute(1, 2, 0).cpu().numpy() * 255  # (h * scale, w * scale, 3)
        if self.cfg.scale != 1.0 and self.cfg.exemplar:
            # the exemplar at full size plus the net's correction upscaled: the upscale would
            # blur the detail the exemplar brings. Where no exemplar lies, the net's own fill.
            ex_small = (mw[0, ..., :3] + 0.5) * 255
            ex = (mmap[y:y + h, x:x + w, :3] + 0.5) * 255
            pres = mmap[y:y + h, x:x + w, 3:4] > 0.5
            corr = (out - ex_small) * mm[..., None]  # the net's correction, on its mask only
            up = cv2.resize(np.concatenate([corr, out], -1), (w, h),
                            interpolation=cv2.INTER_LINEAR)
            out = np.where(pres, ex + up[..., :3], up[..., 3:])
        elif self.cfg.scale != 1.0:
            out = cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR)
        return out.round().clip(0, 255).astype(np.uint8)

    @torch.no_grad()
    def inpaint(self, image: np.ndarray, mask: np.ndarray,
                marker_map: np.ndarray | None = None) -> np.ndarray:
        """(H, W, 3) uint8 with the masked pixels predicted (use :func:`inpaint` for checks).
        A net that reads a map (``NetConfig.map_channels``) needs ``marker_map``, (H, W, C):
        :func:`kpwork.markers.marker_map` with its ``marker_ids``, or :func:`exemplar_map`
        for ``exemplar``."""
        m = np.asarray(mask) > 0
        C = self.cfg.map_channels
        if C and (marker_map is None or marker_map.shape != (*m.shape, C)):
            got = None if marker_map is None else marker_map.shape
            raise InpaintError(f"this inpainter reads a map of shape {(*m.shape, C)} (marker ids "
                               f"{self.cfg.marker_ids}, exemplar {self.cfg.exemplar}); got {got}")
        mmap = marker_map if C else None
        out = image.copy()
        wins = crop_windows(m, self.cfg.crop_px, multiple=self.cfg.multiple)
        if not wins:
            return out
        workers = self.workers or torch.get_num_threads()
        if self.device.type != "cpu" or workers == 1 or len(wins) == 1:
            preds = [self._window(image, m, w, mmap) for w in wins]
        else:
            if self._pool is None or self._pool_size != workers:
                self._pool = ThreadPoolExecutor(workers, thread_name_prefix="kpwork-inpaint")
                self._pool_size = workers
            order = sorted(range(len(wins)), key=lambda i: -wins[i][2] * wins[i][3])
            with knn.threads(1):  # largest first, so that the threads end together
                done = self._pool.map(lambda i: self._window(image, m, wins[i], mmap), order)
                by_idx = dict(zip(order, done, strict=True))
            preds = [by_idx[i] for i in range(len(wins))]
        for (x, y, w, h), p in zip(wins, preds, strict=True):
            k = m[y:y + h, x:x + w]
            out[y:y + h, x:x + w][k] = p[k]
        return out

    def save(self, path: str | Path) -> None:
        knn.save_checkpoint(path, {"config": asdict(self.cfg),
                                   "state_dict": self.net.state_dict(), "meta": self.meta},
                            timing=self.timing)

    @classmethod
    def load(cls, path: str | Path, device: str = "auto") -> LearnedInpainter:
        """The inpainter saved at ``path``; InpaintError names ``path`` when the file is
        missing, unreadable, another kind of checkpoint or its weights do not fit its config."""
        ck = knn.load_checkpoint(path, InpaintError, "inpainting model", kind="inpainter")
        try:
            cfg = NetConfig(**{"down_kernel": 3, **ck["config"]})  # older ones lack the field
            net = InpaintNet(cfg)
            net.load_state_dict(ck["state_dict"])
        except (KeyError, TypeError, ValueError, RuntimeError) as e:
            raise InpaintError(f"inpainting model {path} does not fit its own config: "
                               f"{type(e).__name__}: {e}") from e
        model = cls(net, cfg, device, ck.get("meta"))
        model.timing = knn.load_timing(path)
        return model


# ---------------------------------------------------------------------- training
def random_mask(rng: np.random.Generator, size: int) -> np.ndarray:
    """A training mask of ``size`` x ``size``: a marker-like quadrilateral (most often), or
    LaMa-style thick strokes, or a box; (size, size) bool."""
    m = np.zeros((size, size), np.uint8)
    kind = rng.random()
    c = size / 2 + rng.uniform(-size / 8, size / 8, 2)
    if kind < 0.6:  # a marker seen in perspective, scaled like the real masks
        s = rng.uniform(0.2, 0.75) * size / 2
        a = rng.uniform(0, np.pi / 2)
        sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        pts = c + s * (sq * rng.uniform(0.7, 1.0, (1, 2))) @ R.T + rng.normal(0, 0.06 * s, (4, 2))
        cv2.fillPoly(m, [np.round(pts * 16).astype(np.int32)], 1, shift=4)
    elif kind < 0.8:  # thick strokes
        for _ in range(rng.integers(1, 4)):
            p = c.copy()
            for _ in range(rng.integers(2, 6)):
                q = np.clip(p + rng.normal(0, size / 5, 2), 0, size - 1)
                cv2.line(m, tuple(np.round(p).astype(int)), tuple(np.round(q).astype(int)), 1,
                         int(rng.integers(4, 14)))
                p = q
    else:  # a box
        w, h = rng.uniform(0.15, 0.6, 2) * size
        x0, y0 = (c - [w / 2, h / 2]).astype(int)
        m[max(y0, 0):y0 + int(h), max(x0, 0):x0 + int(w)] = 1
    return m > 0


def extract_patches(images: list[np.ndarray], centres: list[np.ndarray], size: int,
                    rng: np.random.Generator, jitter_px: float = 12.0, masks=None,
                    origins: bool = False):
    """(N, size, size, 3) uint8 crops of ``images`` around the given (K, 2) pixel centres,
    jittered, shifted inside the image where a centre is near the border. With ``masks`` (one
    (H, W) array per image) also returns the same crops of the masks, (N, size, size) bool;
    with ``origins`` also each crop's (image index, x0, y0)."""
    out, mout, orig = [], [], []
    for n, (img, cs) in enumerate(zip(images, centres, strict=True)):
        H, W = img.shape[:2]
        for c in np.asarray(cs, float).reshape(-1, 2):
            cx, cy = c + rng.uniform(-jitter_px, jitter_px, 2)
            x0 = int(np.clip(round(cx - size / 2), 0, W - size))
            y0 = int(np.clip(round(cy - size / 2), 0, H - size))
            out.append(img[y0:y0 + size, x0:x0 + size])
            orig.append((n, x0, y0))
            if masks is not None:
                mout.append(np.asarray(masks[n])[y0:y0 + size, x0:x0 + size] > 0)
    res = (np.stack(out),) if masks is None else (np.stack(out), np.stack(mout))
    res += (orig,) if origins else ()
    return res if len(res) > 1 else res[0]


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 3000
    batch: int = 24
    lr: float = 2e-3
    grad_weight: float = 0.5
    seed: int = 0
    threads: int = 2  # torch threads while training: part of what the figures depend on
    val_every: int = 250
    real_mask_frac: float = 0.0  # share of samples masked by their own marker mask, if given
    # L1 of the fill's residual after a Gaussian low-pass of low_sigma_px (original pixels):
    # the residual's low frequencies, at the scale of notebook 04's quarter-size input, cost
    # a detector trained on the fills most (experiments/fill_fidelity.py, docs/findings)
    low_weight: float = 0.0
    low_sigma_px: float = 4.0


def _grad_l1(a: torch.Tensor, b: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    dxa, dxb = a[..., :, 1:] - a[..., :, :-1], b[..., :, 1:] - b[..., :, :-1]
    dya, dyb = a[..., 1:, :] - a[..., :-1, :], b[..., 1:, :] - b[..., :-1, :]
    wx, wy = w[..., :, 1:] * w[..., :, :-1], w[..., 1:, :] * w[..., :-1, :]
    return ((dxa - dxb).abs() * wx).sum() / wx.sum().clamp(min=1) / 3 + \
        ((dya - dyb).abs() * wy).sum() / wy.sum().clamp(min=1) / 3


def gaussian_blur(x: torch.Tensor, sigma: float) -> torch.Tensor:
    """Separable Gaussian blur of (B, C, H, W), zero padding, kernel radius 3 sigma (plain
    torch: kornia's twin would be one more dependency for four lines)."""
    r = max(1, int(math.ceil(3 * sigma)))
    t = torch.arange(-r, r + 1, dtype=x.dtype, device=x.device)
    g = torch.exp(-0.5 * (t / sigma) ** 2)
    g = g / g.sum()
    c = x.shape[1]
    x = F.conv2d(x, g.view(1, 1, 1, -1).repeat(c, 1, 1, 1), padding=(0, r), groups=c)
    return F.conv2d(x, g.view(1, 1, -1, 1).repeat(c, 1, 1, 1), padding=(r, 0), groups=c)


def low_pass_l1(pred: torch.Tensor, gt: torch.Tensor, w: torch.Tensor, sigma: float):
    """Mean absolute low-pass residual of the composite fill (pred inside the mask w, gt
    outside) per masked pixel and channel: the part of a fill's error a downscaling reader
    sees."""
    low = gaussian_blur((pred - gt) * w, sigma)
    return low.abs().sum() / (w.sum() * 3).clamp(min=1)


def train(patches: np.ndarray, val_patches: np.ndarray, net_cfg: NetConfig = NetConfig(),
          cfg: TrainConfig = TrainConfig(), device: str = "auto", progress: bool = True,
          checkpoint: str | Path | None = None, patch_masks: np.ndarray | None = None,
          patch_maps: np.ndarray | None = None, time_limit_s: float = math.inf):
    """Train an :class:`InpaintNet` on marker-free patches with random masks.

    patches : (N, S, S, 3) uint8 with S >= crop; random crops, flips and masks are drawn per
        step from ``cfg.seed``. Loss: L1 inside the mask plus ``grad_weight`` x L1 of image
        gradients there (edges are what a smooth fill loses).
    patch_masks : optional (N, S, S) bool, the inpainting mask a marker put on each patch's
        own configuration (empty where none): a share ``cfg.real_mask_frac`` of the samples
        that have one are masked by it - the shapes and places the inpainter is used on.
    patch_maps : (N, s, s, C) float16 maps of the patches at the net's resolution
        (s = S x scale, :func:`downscale_map`), needed when the net reads one
        (``net_cfg.marker_ids`` or ``exemplar``); a sample masked by its real mask reads its
        map, one with a random mask zeros.
    With ``net_cfg.scale`` below 1 the patches and masks are downscaled first
    (:func:`downscale_masked`), and the losses and L1 figures are at the net's resolution.
    The training takes exactly ``cfg.steps`` steps on ``cfg.threads`` threads with torch's
    deterministic algorithms: the same inputs give the same checkpoint bytes. Past
    ``time_limit_s`` seconds it raises :class:`kpwork.torchkit.TrainingTimeLimit` and saves nothing.
    Returns (LearnedInpainter, history list of dicts); the seconds it took are in the
    model's ``timing`` (and beside the checkpoint, :func:`kpwork.torchkit.timing_path`).
    """
    with knn.reproducible(cfg.seed, cfg.threads):
        return _train(patches, val_patches, net_cfg, cfg, device, progress, checkpoint,
                      patch_masks, patch_maps, time_limit_s)


def _train(patches, val_patches, net_cfg, cfg, device, progress, checkpoint, patch_masks,
           patch_maps, time_limit_s):
    rng = np.random.default_rng(cfg.seed)
    dev = knn.device(device)
    net = InpaintNet(net_cfg).to(dev)
    soft = net_cfg.soft_mask and patch_masks is not None and cfg.real_mask_frac > 0
    C = net_cfg.map_channels
    if C:
        s_net = int(round(patches.shape[1] * net_cfg.scale))
        if patch_masks is None or patch_maps is None or \
                patch_maps.shape != (len(patches), s_net, s_net, C):
            got = None if patch_maps is None else patch_maps.shape
            raise InpaintError(f"NetConfig.marker_ids {net_cfg.marker_ids} / exemplar "
                               f"{net_cfg.exemplar} needs patch_masks and patch_maps of shape "
                               f"{(len(patches), s_net, s_net, C)}; got {got}")
    opt, sched = knn.optimiser(net.parameters(), cfg.lr, cfg.steps)
    if net_cfg.scale != 1.0:  # the net learns at its own resolution
        f = net_cfg.multiple // 4
        for name, arr in (("patches", patches), ("val_patches", val_patches)):
            if arr.shape[1] % f:
                raise InpaintError(f"{name} of side {arr.shape[1]} do not divide by {f} "
                                   f"(NetConfig.scale {net_cfg.scale})")
        blank = np.zeros(patches.shape[1:3], bool)
        if patch_masks is not None:
            patches, patch_masks, *patch_cov = map(np.stack, zip(*[
                downscale_masked(p, pm, net_cfg.scale, coverage=soft)
                for p, pm in zip(patches, patch_masks, strict=True)], strict=True))
        else:
            patches = np.stack([downscale_masked(p, blank, net_cfg.scale)[0] for p in patches])
        val_patches = np.stack([downscale_masked(p, blank, net_cfg.scale)[0]
                                for p in val_patches])
    if soft:
        patch_cov = patch_cov[0] if net_cfg.scale != 1.0 else patch_masks.astype(np.float32)
    S, c = patches.shape[1], int(round(net_cfg.crop_px * net_cfg.scale))
    vrng = np.random.default_rng(cfg.seed + 1)
    o = (val_patches.shape[1] - c) // 2  # fixed centre crops and masks: a comparable curve
    vimg = np.ascontiguousarray(val_patches[:, o:o + c, o:o + c])
    vmask = np.stack([random_mask(vrng, c) for _ in range(len(vimg))])
    history = []
    t0 = time.perf_counter()
    bar = tqdm(range(cfg.steps), desc="inpainter", disable=not progress)
    for step in bar:
        idx = rng.integers(0, len(patches), cfg.batch)
        ox, oy = rng.integers(0, S - c + 1, (2, cfg.batch))
        flip = rng.random(cfg.batch) < 0.5

        def crop(a: np.ndarray, idx=idx, ox=ox, oy=oy, flip=flip) -> np.ndarray:
            # the batch's windows of a, flipped alike
            out = np.stack([a[i, y:y + c, x:x + c] for i, x, y in zip(idx, ox, oy, strict=True)])
            out[flip] = out[flip, :, ::-1]
            return out

        img = crop(patches)
        m = np.stack([random_mask(rng, c) for _ in range(cfg.batch)])
        use = np.zeros(cfg.batch, bool)  # the samples masked by their own marker mask
        if patch_masks is not None and cfg.real_mask_frac > 0:
            real = crop(patch_masks)
            use = (rng.random(cfg.batch) < cfg.real_mask_frac) & real.any((1, 2))
            m[use] = real[use]
        mb = None
        if C:  # only a real mask comes with what its markers say
            mb = crop(patch_maps).astype(np.float32)
            mb[~use] = 0
        cov = None
        if soft:  # a random mask covers whole net pixels; a real one its cells' shares
            cov = m.astype(np.float32)
            cov[use] = crop(patch_cov)[use]
        x = _to_input(img, m, cov, mb).to(dev)
        gt = torch.from_numpy(img).float().div(255).permute(0, 3, 1, 2).to(dev)
        w = torch.from_numpy(m.astype(np.float32))[:, None].to(dev)
        net.train()
        pred = net(x)
        l1 = ((pred - gt).abs() * w).sum() / (w.sum() * 3).clamp(min=1)
        loss = l1 + cfg.grad_weight * _grad_l1(pred, gt, w)
        if cfg.low_weight > 0:
            sigma = cfg.low_sigma_px * net_cfg.scale  # in the net's pixels
            loss = loss + cfg.low_weight * low_pass_l1(pred, gt, w, sigma)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        rec = {"step": step, "loss": loss.item(), "l1_mask": l1.item() * 255}
        if (step + 1) % cfg.val_every == 0 or step == cfg.steps - 1:
            rec["val_l1_mask"] = _val_l1(net, vimg, vmask, dev, C)
            bar.set_postfix(val_l1=f"{rec['val_l1_mask']:.2f}")
        history.append(rec)
        knn.check_time_limit("inpainter training", t0, time_limit_s, step + 1, cfg.steps,
                             "time_limit_s")
    bar.close()
    meta = {"train": asdict(cfg), "lr_schedule": knn.SCHEDULE, "steps_planned": cfg.steps,
            "steps_done": len(history), "n_patches": int(len(patches)), "history": history}
    model = LearnedInpainter(net, net_cfg, device, meta)
    model.timing = {"train_s": time.perf_counter() - t0}
    if checkpoint is not None:
        model.save(checkpoint)
    return model, history


def load_trained(path: str | Path, net_cfg: NetConfig, cfg: TrainConfig, n_patches: int,
                 device: str = "auto") -> LearnedInpainter:
    """The checkpoint at ``path`` when :func:`train` made it with ``net_cfg`` and ``cfg`` on
    ``n_patches`` patches (a notebook rerun that only re-measures); else InpaintError
    naming each value that differs."""
    model = LearnedInpainter.load(path, device)
    want = {"net." + k: v for k, v in asdict(net_cfg).items()}
    want.update({"train." + k: v for k, v in asdict(cfg).items()})
    want["n_patches"] = int(n_patches)
    have = {"net." + k: v for k, v in asdict(model.cfg).items()}
    have.update({"train." + k: v for k, v in model.meta.get("train", {}).items()})
    have["n_patches"] = model.meta.get("n_patches")
    diff = knn.trained_otherwise(want, have)
    if diff:
        raise InpaintError(f"{path} was trained otherwise; (checkpoint, asked): {diff}")
    return model


@torch.no_grad()
def _val_l1(net, img, m, dev, map_channels: int = 0) -> float:
    net.eval()  # the validation crops' random masks carry no markers: a zero map
    mmap = np.zeros((*m.shape, map_channels), np.float32) if map_channels else None
    pred = net(_to_input(img, m, mmap=mmap).to(dev)).permute(0, 2, 3, 1).cpu().numpy() * 255
    return float(np.abs(pred - img.astype(np.float32))[m].mean())
