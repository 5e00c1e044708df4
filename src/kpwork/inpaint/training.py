"""Training the learned inpainter for a fixed number of steps on clean patches and masks, and
reusing a checkpoint trained with the same settings."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
import torch
from torch.nn import functional as F
from tqdm.auto import tqdm

from .. import torchkit as knn
from .classical import InpaintError
from .learned import LearnedInpainter, _to_input, downscale_masked
from .net import InpaintNet, NetConfig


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
                cv2.line(
                    m,
                    tuple(np.round(p).astype(int)),
                    tuple(np.round(q).astype(int)),
                    1,
                    int(rng.integers(4, 14)),
                )
                p = q
    else:  # a box
        w, h = rng.uniform(0.15, 0.6, 2) * size
        x0, y0 = (c - [w / 2, h / 2]).astype(int)
        m[max(y0, 0) : y0 + int(h), max(x0, 0) : x0 + int(w)] = 1
    return m > 0


def extract_patches(
    images: list[np.ndarray],
    centres: list[np.ndarray],
    size: int,
    rng: np.random.Generator,
    jitter_px: float = 12.0,
    masks=None,
    origins: bool = False,
):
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
            out.append(img[y0 : y0 + size, x0 : x0 + size])
            orig.append((n, x0, y0))
            if masks is not None:
                mout.append(np.asarray(masks[n])[y0 : y0 + size, x0 : x0 + size] > 0)
    res = (np.stack(out),) if masks is None else (np.stack(out), np.stack(mout))
    res += (orig,) if origins else ()
    return res if len(res) > 1 else res[0]


@dataclass(frozen=True)
class TrainConfig:
    # the switches of features a study turns on in its params, off by default here (the
    # params' config binding test accepts these defaults; kpwork.params.build)
    NEUTRAL: ClassVar[dict] = {"real_mask_frac": 0.0}

    steps: int = 1500
    batch: int = 16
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
    return ((dxa - dxb).abs() * wx).sum() / wx.sum().clamp(min=1) / 3 + (
        (dya - dyb).abs() * wy
    ).sum() / wy.sum().clamp(min=1) / 3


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


def train(
    patches: np.ndarray,
    val_patches: np.ndarray,
    net_cfg: NetConfig = NetConfig(),  # noqa: B008 - frozen
    cfg: TrainConfig = TrainConfig(),
    device: str = "auto",
    progress: bool = True,
    checkpoint: str | Path | None = None,
    patch_masks: np.ndarray | None = None,
    patch_maps: np.ndarray | None = None,
    time_limit_s: float = math.inf,
):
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
        return _train(
            patches,
            val_patches,
            net_cfg,
            cfg,
            device,
            progress,
            checkpoint,
            patch_masks,
            patch_maps,
            time_limit_s,
        )


def _train(
    patches,
    val_patches,
    net_cfg,
    cfg,
    device,
    progress,
    checkpoint,
    patch_masks,
    patch_maps,
    time_limit_s,
):
    rng = np.random.default_rng(cfg.seed)
    dev = knn.device(device)
    net = InpaintNet(net_cfg).to(dev)
    soft = net_cfg.soft_mask and patch_masks is not None and cfg.real_mask_frac > 0
    C = net_cfg.map_channels
    if C:
        s_net = int(round(patches.shape[1] * net_cfg.scale))
        if (
            patch_masks is None
            or patch_maps is None
            or patch_maps.shape != (len(patches), s_net, s_net, C)
        ):
            got = None if patch_maps is None else patch_maps.shape
            raise InpaintError(
                f"NetConfig.marker_ids {net_cfg.marker_ids} / exemplar "
                f"{net_cfg.exemplar} needs patch_masks and patch_maps of shape "
                f"{(len(patches), s_net, s_net, C)}; got {got}"
            )
    opt, sched = knn.optimiser(net.parameters(), cfg.lr, cfg.steps)
    if net_cfg.scale != 1.0:  # the net learns at its own resolution
        f = net_cfg.multiple // 4
        for name, arr in (("patches", patches), ("val_patches", val_patches)):
            if arr.shape[1] % f:
                raise InpaintError(
                    f"{name} of side {arr.shape[1]} do not divide by {f} "
                    f"(NetConfig.scale {net_cfg.scale})"
                )
        blank = np.zeros(patches.shape[1:3], bool)
        if patch_masks is not None:
            patches, patch_masks, *patch_cov = map(
                np.stack,
                zip(
                    *[
                        downscale_masked(p, pm, net_cfg.scale, coverage=soft)
                        for p, pm in zip(patches, patch_masks, strict=True)
                    ],
                    strict=True,
                ),
            )
        else:
            patches = np.stack([downscale_masked(p, blank, net_cfg.scale)[0] for p in patches])
        val_patches = np.stack([downscale_masked(p, blank, net_cfg.scale)[0] for p in val_patches])
    if soft:
        patch_cov = patch_cov[0] if net_cfg.scale != 1.0 else patch_masks.astype(np.float32)
    S, c = patches.shape[1], int(round(net_cfg.crop_px * net_cfg.scale))
    vrng = np.random.default_rng(cfg.seed + 1)
    o = (val_patches.shape[1] - c) // 2  # fixed centre crops and masks: a comparable curve
    vimg = np.ascontiguousarray(val_patches[:, o : o + c, o : o + c])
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
            out = np.stack(
                [a[i, y : y + c, x : x + c] for i, x, y in zip(idx, ox, oy, strict=True)]
            )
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
        knn.check_time_limit(
            "inpainter training", t0, time_limit_s, step + 1, cfg.steps, "time_limit_s"
        )
    bar.close()
    meta = {
        "train": asdict(cfg),
        "lr_schedule": knn.SCHEDULE,
        "steps_planned": cfg.steps,
        "steps_done": len(history),
        "n_patches": int(len(patches)),
        "history": history,
    }
    model = LearnedInpainter(net, net_cfg, device, meta)
    model.timing = {"train_s": time.perf_counter() - t0}
    if checkpoint is not None:
        model.save(checkpoint)
    return model, history


def load_trained(
    path: str | Path, net_cfg: NetConfig, cfg: TrainConfig, n_patches: int, device: str = "auto"
) -> LearnedInpainter:
    """The checkpoint at ``path`` when :func:`train` made it with ``net_cfg`` and ``cfg`` on
    ``n_patches`` patches (a notebook rerun that only re-measures); else InpaintError
    naming each value that differs."""
    model = LearnedInpainter.load(path, device)
    diff = knn.settings_otherwise(model, net_cfg, cfg, {"n_patches": int(n_patches)})
    if diff:
        raise InpaintError(f"{path} was trained otherwise; (checkpoint, asked): {diff}")
    return model


@torch.no_grad()
def _val_l1(net, img, m, dev, map_channels: int = 0) -> float:
    net.eval()  # the validation crops' random masks carry no markers: a zero map
    mmap = np.zeros((*m.shape, map_channels), np.float32) if map_channels else None
    pred = net(_to_input(img, m, mmap=mmap).to(dev)).permute(0, 2, 3, 1).cpu().numpy() * 255
    return float(np.abs(pred - img.astype(np.float32))[m].mean())
