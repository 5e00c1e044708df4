"""Coordinates between image pixels and heatmap cells, soft-argmax decoders, heatmap targets and
the focal loss."""

from __future__ import annotations

import numpy as np
import torch

from .nets import DetectorConfig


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
    return (
        torch.from_numpy(np.ascontiguousarray(imgs))
        .permute(0, 3, 1, 2)
        .float()
        .div_(127.5)
        .sub_(1.0)
    )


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
    win = logits[
        torch.arange(B, device=logits.device)[:, None, None], ys[:, :, None], xs[:, None, :]
    ]  # (B, 2r+1, 2r+1)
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
    inside = (
        (c[..., 0] >= r) & (c[..., 0] <= W - 1 - r) & (c[..., 1] >= r) & (c[..., 1] <= H - 1 - r)
    )
    cx, cy = c[..., 0].clamp(r, W - 1 - r), c[..., 1].clamp(r, H - 1 - r)
    o = torch.arange(-r, r + 1, device=logits.device)
    ys = (cy[..., None] + o)[..., :, None].expand(B, K, 2 * r + 1, 2 * r + 1)
    xs = (cx[..., None] + o)[..., None, :].expand(B, K, 2 * r + 1, 2 * r + 1)
    bi = torch.arange(B, device=logits.device)[:, None, None, None].expand_as(ys)
    ki = torch.arange(K, device=logits.device)[None, :, None, None].expand_as(ys)
    p = torch.sigmoid(logits[bi, ki, ys, xs])
    n = p.sum((-1, -2))
    return torch.stack([(p * xs).sum((-1, -2)) / n, (p * ys).sum((-1, -2)) / n], -1), inside


def _gaussians(
    shape_hw: tuple[int, int], centres: np.ndarray, vis: np.ndarray, sigma: float
) -> np.ndarray:
    """(K, H, W) float32 Gaussian targets at (K, 2) cell centres, exactly 1 at the nearest
    cell (a sub-pixel centre puts no sample at 1, and the focal loss needs one positive); zero
    for invisible ones."""
    H, W = shape_hw
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    out = np.zeros((len(centres), H, W), np.float32)
    for k, (c, v) in enumerate(zip(centres, vis, strict=True)):
        if v:
            out[k] = np.exp(-((xx - c[0]) ** 2 + (yy - c[1]) ** 2) / (2 * sigma**2))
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
    ln = -(torch.log(1 - p) * p**2 * (1 - target) ** 4)[~pos].sum()
    return (lp + ln) / n_pos
