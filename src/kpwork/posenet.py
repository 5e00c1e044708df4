"""A compact top-down 17-keypoint heatmap net for people, trained from scratch on CPU.

Top-down: each person's box (here from a person mask) is cropped to a square of ``size`` px,
the net returns one heatmap per keypoint at stride 2 of the crop, and the peak, refined to a
fraction of a cell by a parabola through the log-heatmap (exact for the Gaussian targets), is
mapped back into the image. ``kpwork.detector`` finds the fixed keypoints of one rigid robot
in a whole frame; several people of many poses need a crop per person instead, so this is a
separate, smaller net. Shapes: crops (B, 3, S, S), heatmaps (B, K, S/2, S/2).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import cv2
import numpy as np
import torch
from scipy.ndimage import maximum_filter
from torch import nn
from torch.nn import functional as F

from . import torchkit


@dataclass(frozen=True)
class NetConfig:
    keypoints: int = 17
    size: int = 64
    width: int = 16
    pad: float = 1.25  # crop side = pad * the box's longer side


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 3000
    batch: int = 32
    lr: float = 3e-3
    sigma_cells: float = 1.0
    jitter_scale: float = 0.1
    jitter_shift: float = 0.06
    jitter_rot_deg: float = 15.0
    threads: int = 2
    seed: int = 0
    time_limit_s: float = 1500.0


def _block(i: int, o: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(i, o, 3, stride, 1, bias=False),
        nn.BatchNorm2d(o),
        nn.ReLU(inplace=True),
        nn.Conv2d(o, o, 3, 1, 1, bias=False),
        nn.BatchNorm2d(o),
        nn.ReLU(inplace=True),
    )


class PoseNet(nn.Module):
    """A small U-net: stride 2, 4, 8, 16 encoder, decoder back to stride 2 with skips."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        w = cfg.width
        self.e1 = nn.Sequential(
            nn.Conv2d(3, w, 3, 2, 1, bias=False), nn.BatchNorm2d(w), nn.ReLU(inplace=True)
        )  # (B, w, S/2)
        self.e2 = _block(w, 2 * w, 2)  # (B, 2w, S/4)
        self.e3 = _block(2 * w, 4 * w, 2)  # (B, 4w, S/8)
        self.e4 = _block(4 * w, 4 * w, 2)  # (B, 4w, S/16)
        self.d3 = _block(8 * w, 4 * w)
        self.d2 = _block(6 * w, 2 * w)
        self.d1 = _block(3 * w, w)
        self.head = nn.Conv2d(w, cfg.keypoints, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e1 = self.e1(x)
        e2 = self.e2(e1)
        e3 = self.e3(e2)
        e4 = self.e4(e3)
        up = lambda t, ref: F.interpolate(t, size=ref.shape[-2:], mode="nearest")  # noqa: E731
        d3 = self.d3(torch.cat([up(e4, e3), e3], 1))
        d2 = self.d2(torch.cat([up(d3, e2), e2], 1))
        d1 = self.d1(torch.cat([up(d2, e1), e1], 1))
        return self.head(d1)  # (B, K, S/2, S/2)


# ------------------------------------------------------------------ crops
def crop_transform(
    box_xyxy, size: int, pad: float, scale: float = 1.0, shift=(0.0, 0.0), rot_rad: float = 0.0
) -> np.ndarray:
    """(2, 3) affine from image pixels to crop pixels (pixel centres at integers in both): the
    box's centre (plus ``shift`` in box sides) to the crop's centre, its longer side times
    ``pad * scale`` to the crop's side, turned by ``rot_rad``."""
    x0, y0, x1, y1 = map(float, box_xyxy)
    side = max(x1 - x0, y1 - y0, 1.0) * pad * scale
    c = np.array([(x0 + x1) / 2 + shift[0] * side, (y0 + y1) / 2 + shift[1] * side])
    s = size / side
    R = np.array([[np.cos(rot_rad), -np.sin(rot_rad)], [np.sin(rot_rad), np.cos(rot_rad)]]) * s
    return np.column_stack([R, (size - 1) / 2 - R @ c])


def apply_affine(A: np.ndarray, uv: np.ndarray) -> np.ndarray:
    return uv @ A[:, :2].T + A[:, 2]


def invert_affine(A: np.ndarray) -> np.ndarray:
    Ri = np.linalg.inv(A[:, :2])
    return np.column_stack([Ri, -Ri @ A[:, 2]])


def crop(image: np.ndarray, A: np.ndarray, size: int, border=(120, 120, 120)) -> np.ndarray:
    """(size, size, 3) crop of ``image`` through the affine ``A`` (image -> crop)."""
    return cv2.warpAffine(
        image,
        A,
        (size, size),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=border,
    )


def mask_box(mask: np.ndarray) -> np.ndarray | None:
    """(4,) x0, y0, x1, y1 of a boolean mask's pixels (pixel centres), None when empty."""
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return None
    return np.array([xs.min(), ys.min(), xs.max(), ys.max()], float)


def _to_tensor(crops: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(crops)).permute(0, 3, 1, 2).float() / 127.5 - 1


# ------------------------------------------------------------------ heatmaps
def heatmap_targets(uv_cells: np.ndarray, w: np.ndarray, n: int, sigma: float) -> np.ndarray:
    """(B, K, n, n) Gaussians of peak 1 at ``uv_cells`` (B, K, 2) heatmap-cell coordinates;
    zero where ``w`` (B, K) is 0."""
    g = np.arange(n, dtype=np.float32)
    dx = (g[None, None, None, :] - uv_cells[..., 0, None, None]) ** 2
    dy = (g[None, None, :, None] - uv_cells[..., 1, None, None]) ** 2
    return (np.exp(-(dx + dy) / (2 * sigma**2)) * (w[..., None, None] > 0)).astype(np.float32)


#: share of a sampled Gaussian (sigma 1 cell) in the 3 x 3 cells about its peak
_MASS3 = 0.75


def decode_logits(logits: np.ndarray) -> np.ndarray:
    """(B, K, 3) from the net's (B, K, n, n) logits: the spatial softmax's peak (sub-cell, see
    :func:`decode`) and a score, the probability within the 3 x 3 cells about the peak over
    that of a sampled Gaussian of one cell (clipped to 1)."""
    z = logits - logits.max(axis=(-2, -1), keepdims=True)
    p = np.exp(z)
    p /= p.sum(axis=(-2, -1), keepdims=True)
    out = decode(p)
    B, Kp, n, _ = p.shape
    x, y = (
        np.clip(np.round(out[..., 0]).astype(int), 1, n - 2),
        np.clip(np.round(out[..., 1]).astype(int), 1, n - 2),
    )
    bi, ki = np.meshgrid(np.arange(B), np.arange(Kp), indexing="ij")
    mass = sum(p[bi, ki, y + dy, x + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    out[..., 2] = np.clip(mass / _MASS3, 0, 1)
    return out


def _subcell(L: np.ndarray, bi, ki, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Sub-cell offsets (each in [-0.5, 0.5]) of the integer peaks ``x, y`` of the
    log-heatmaps ``L`` (B, K, n, n): a parabola through each peak and its two neighbours
    along each axis (exact for a sampled Gaussian), 0 at the border."""
    n = L.shape[-1]

    def offset(lm, l0, lp):
        den = lm - 2 * l0 + lp
        with np.errstate(invalid="ignore", divide="ignore"):
            o = np.where(den < -1e-9, 0.5 * (lm - lp) / den, 0.0)
        return np.clip(o, -0.5, 0.5)

    xm, xp = np.clip(x - 1, 0, n - 1), np.clip(x + 1, 0, n - 1)
    ym, yp = np.clip(y - 1, 0, n - 1), np.clip(y + 1, 0, n - 1)
    ox = offset(L[bi, ki, y, xm], L[bi, ki, y, x], L[bi, ki, y, xp])
    oy = offset(L[bi, ki, ym, x], L[bi, ki, y, x], L[bi, ki, yp, x])
    ox = np.where((x > 0) & (x < n - 1), ox, 0.0)
    oy = np.where((y > 0) & (y < n - 1), oy, 0.0)
    return ox, oy


def decode(hm: np.ndarray) -> np.ndarray:
    """(B, K, 3) peak x, y in heatmap cells (sub-cell: a parabola through the log-heatmap at
    the peak and its neighbours, exact for a sampled Gaussian) and the peak value."""
    B, Kp, n, _ = hm.shape
    flat = hm.reshape(B, Kp, -1)
    idx = flat.argmax(-1)
    y, x = np.divmod(idx, n)
    score = np.take_along_axis(flat, idx[..., None], -1)[..., 0]
    L = np.log(np.clip(hm, 1e-4, None))
    bi, ki = np.meshgrid(np.arange(B), np.arange(Kp), indexing="ij")
    ox, oy = _subcell(L, bi, ki, x, y)
    return np.stack([x + ox, y + oy, np.clip(score, 0, 1)], -1)


def softmax_maps(logits: np.ndarray) -> np.ndarray:
    """(B, K, n, n) each keypoint's spatial softmax of the net's logits."""
    z = logits - logits.max(axis=(-2, -1), keepdims=True)
    p = np.exp(z)
    return p / p.sum(axis=(-2, -1), keepdims=True)


def local_peaks(logits: np.ndarray, m: int) -> np.ndarray:
    """(B, K, m, 3) the ``m`` largest local maxima (3 x 3) of each keypoint's spatial
    softmax, largest first: x, y in heatmap cells (sub-cell, as :func:`decode`) and the
    score :func:`decode_logits` gives a peak (the probability within its 3 x 3 cells over a
    sampled Gaussian's, clipped to 1); a map with fewer than ``m`` maxima fills the rest with
    score 0. The first peak is :func:`decode_logits`' keypoint. Other people's limbs and the
    mirrored limb show up as the later peaks, which views that agree in 3D can pick
    (:func:`kpwork.triangulation.triangulate_peaks`)."""
    p = softmax_maps(np.asarray(logits))  # in the logits' precision, as decode_logits
    B, Kp, n, _ = p.shape
    ismax = p == maximum_filter(p, size=(1, 1, 3, 3), mode="constant", cval=-1.0)
    flat = np.where(ismax, p, -1.0).reshape(B, Kp, -1)
    m_eff = min(m, n * n)
    top = np.argpartition(-flat, m_eff - 1, axis=-1)[..., :m_eff]  # the m largest, unordered
    # largest first, equal values by flat index: the first is then np.argmax's cell (decode)
    order = np.lexsort((top, -np.take_along_axis(flat, top, -1)), axis=-1)
    idx = np.take_along_axis(top, order, -1)  # (B, K, m)
    y, x = np.divmod(idx, n)
    bi, ki, _ = np.meshgrid(np.arange(B), np.arange(Kp), np.arange(m_eff), indexing="ij")
    ox, oy = _subcell(np.log(np.clip(p, 1e-4, None)), bi, ki, x, y)
    pad = np.pad(p, ((0, 0), (0, 0), (1, 1), (1, 1)))
    mass = sum(pad[bi, ki, y + 1 + dy, x + 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    real = np.take_along_axis(flat, idx, -1) >= 0
    out = np.zeros((B, Kp, m, 3))
    out[..., :m_eff, 0], out[..., :m_eff, 1] = x + ox, y + oy
    out[..., :m_eff, 2] = np.where(real, np.clip(mass / _MASS3, 0, 1), 0.0)
    return out


def cells_to_crop(uv_cells: np.ndarray) -> np.ndarray:
    """Heatmap cell coordinates to crop pixels: cell j covers crop pixels 2j, 2j + 1."""
    return 2 * uv_cells + 0.5


def crop_to_cells(uv_crop: np.ndarray) -> np.ndarray:
    return (uv_crop - 0.5) / 2


# ------------------------------------------------------------------ training
@dataclass
class Patches:
    """Training people: ``images`` (N, P, P, 3) uint8 patches, each the crop of its person at
    ``store_scale`` times the net's context, ``uv`` (N, K, 2) keypoints in patch pixels,
    ``v`` (N, K) COCO flags."""

    images: np.ndarray
    uv: np.ndarray
    v: np.ndarray
    store_scale: float = 1.3


def make_patch(
    image: np.ndarray, box, uv: np.ndarray, cfg: NetConfig, store_scale: float = 1.3
) -> tuple[np.ndarray, np.ndarray]:
    """One person's training patch (2 * size px, ``store_scale`` times the crop's context)."""
    P = 2 * cfg.size
    A = crop_transform(box, P, cfg.pad * store_scale)
    return crop(image, A, P), apply_affine(A, uv)


def _sample_batch(
    pt: Patches, idx: np.ndarray, cfg: NetConfig, tc: TrainConfig, rng: np.random.Generator
):
    P = pt.images.shape[1]
    S = cfg.size
    crops = np.empty((len(idx), S, S, 3), np.uint8)
    uv = np.empty((len(idx), cfg.keypoints, 2))
    # the patch is the crop at store_scale: a crop of it is a crop of the image
    h = P / (2 * pt.store_scale)
    box = np.array([-h, -h, h, h]) + (P - 1) / 2
    for j, i in enumerate(idx):
        A = crop_transform(
            box,
            S,
            1.0,
            scale=1 + rng.uniform(-1, 1) * tc.jitter_scale,
            shift=rng.uniform(-1, 1, 2) * tc.jitter_shift,
            rot_rad=np.radians(rng.uniform(-1, 1) * tc.jitter_rot_deg),
        )
        img = crop(pt.images[i], A, S).astype(np.float32)
        img = img * rng.uniform(0.8, 1.2) + rng.uniform(-20, 20) + rng.normal(0, 3, img.shape)
        crops[j] = np.clip(img, 0, 255).astype(np.uint8)
        uv[j] = apply_affine(A, pt.uv[i])
    inside = ((uv >= 0) & (uv <= S - 1)).all(-1)
    w = ((pt.v[idx] > 0) & inside).astype(np.float32)
    return crops, uv, w


def train(
    pt: Patches, cfg: NetConfig, tc: TrainConfig, log_every: int = 50, sample_batch=None
) -> tuple[PoseNet, dict]:
    """Train a :class:`PoseNet` for exactly ``tc.steps`` steps (AdamW, one-cycle rate) on
    the spatial-softmax cross-entropy against Gaussian targets; returns the net (eval mode)
    and a log (loss curve, steps, seconds, ms per step). ``sample_batch(pt, idx, cfg, tc,
    rng) -> (crops, uv, w)`` cuts the training crops (default: this module's, bilinear;
    :mod:`kpwork.posenet_hr` passes its anti-aliased one)."""
    sample_batch = sample_batch or _sample_batch
    if len(pt.images) == 0:
        raise ValueError("no training people")
    rng = np.random.default_rng(tc.seed)
    n = cfg.size // 2
    log = {"step": [], "loss": [], "steps_planned": tc.steps}
    t0 = time.perf_counter()
    with torchkit.reproducible(tc.seed, tc.threads):
        net = PoseNet(cfg)
        opt, sched = torchkit.optimiser(net.parameters(), tc.lr, tc.steps)
        net.train()
        run = 0.0
        for step in range(tc.steps):
            idx = rng.integers(0, len(pt.images), tc.batch)
            crops, uv, w = sample_batch(pt, idx, cfg, tc, rng)
            tgt = torch.from_numpy(heatmap_targets(crop_to_cells(uv), w, n, tc.sigma_cells))
            out = net(_to_tensor(crops))  # (B, K, n, n) logits
            # cross-entropy of each keypoint's spatial softmax against its normalised Gaussian:
            # a mean-squared loss on mostly-zero maps settled at the all-zero output here
            tgt = tgt.flatten(2)
            tgt = tgt / tgt.sum(-1, keepdim=True).clamp_min(1e-12)
            ce = -(tgt * F.log_softmax(out.flatten(2), -1)).sum(-1)  # (B, K)
            wt = torch.from_numpy(w)
            loss = (ce * wt).sum() / wt.sum().clamp_min(1.0)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            lv = float(loss.detach())
            run = 0.9 * run + 0.1 * lv if step else lv
            if (step + 1) % log_every == 0 or step + 1 == tc.steps:
                log["step"].append(step + 1)
                log["loss"].append(run)
                torchkit.check_time_limit(
                    "pose net", t0, tc.time_limit_s, step + 1, tc.steps, "train_time_limit_s"
                )
    net.eval()
    log["steps_done"] = tc.steps
    log["train_s"] = time.perf_counter() - t0
    log["ms_per_step"] = 1000 * log["train_s"] / max(tc.steps, 1)
    return net, log


class PoseDetector:
    """Inference: ``predict(image, boxes)`` -> (P, K, 3) x, y (image px) and score per box."""

    def __init__(self, net: PoseNet, cfg: NetConfig) -> None:
        self.net, self.cfg = net, cfg
        self._cache = torchkit.InferenceCache()

    def predict_crops(self, crops: np.ndarray) -> np.ndarray:
        """(B, K, 3) crop-pixel x, y and score of (B, S, S, 3) uint8 crops."""
        if len(crops) == 0:
            return np.zeros((0, self.cfg.keypoints, 3))
        out = decode_logits(self._cache(self.net, _to_tensor(crops)).numpy())
        out[..., :2] = cells_to_crop(out[..., :2])
        return out

    def predict(self, image: np.ndarray, boxes) -> np.ndarray:
        S = self.cfg.size
        As = [crop_transform(b, S, self.cfg.pad) for b in boxes]
        crops = np.stack([crop(image, A, S) for A in As]) if As else np.zeros((0, S, S, 3))
        out = self.predict_crops(crops.astype(np.uint8))
        for p, A in enumerate(As):
            out[p, :, :2] = apply_affine(invert_affine(A), out[p, :, :2])
        return out

    def state(self) -> dict:
        return {"config": asdict(self.cfg), "state_dict": self.net.state_dict()}
