"""Training both stages for a fixed number of steps, and reusing a checkpoint trained with the
same settings on the same data."""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
import torch
from tqdm.auto import tqdm

from .. import torchkit as knn
from .augmentation import _padded_window, add_distractors, augment, hole_crop, jitter_fill
from .coords import (
    _gaussians,
    _to_tensor,
    coarse_cell_to_px,
    focal_loss,
    local_peak,
    local_soft_argmax,
    peak_centroid,
)
from .model import Detector
from .nets import DetectorConfig, DetectorError


def training_fingerprint(images: np.ndarray, uv: np.ndarray, vis: np.ndarray) -> str:
    """SHA-256 of a training set (images, labels, visibility): a checkpoint records it, so a
    rerun reuses a model only when trained on the very same pictures and labels."""
    h = hashlib.sha256()
    for a in (images, np.asarray(uv, np.float64), np.asarray(vis, bool)):
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).data)
    return h.hexdigest()


def load_trained(
    path: str | Path,
    cfg: DetectorConfig,
    tcfg: TrainConfig,
    images: np.ndarray,
    uv: np.ndarray,
    vis: np.ndarray,
    device: str = "auto",
    robot: str | None = None,
) -> Detector:
    """The checkpoint at ``path`` when :func:`train` made it with ``cfg`` and ``tcfg`` on
    exactly these training images and labels (a notebook rerun that only re-measures), for
    ``robot`` when given; else DetectorError naming each value that differs."""
    det = Detector.load(path, device, robot)
    diff = knn.settings_otherwise(
        det, cfg, tcfg, {"train_data": training_fingerprint(images, uv, vis)}
    )
    if diff:
        raise DetectorError(f"{path} was trained otherwise; (checkpoint, asked): {diff}")
    return det


# ---------------------------------------------------------------------- training
@dataclass(frozen=True)
class TrainConfig:
    # the switches of features a study turns on in its params, off by default here (the
    # params' config binding test accepts these defaults; kpwork.params.build)
    NEUTRAL: ClassVar[dict] = {"fill_jitter": 0.0, "coarse_coord_weight": 0.0, "wide_steps": 0}

    coarse_steps: int = 1200
    refine_steps: int = 300
    wide_steps: int = 0  # hole mode's wide stage (when the detector has one)
    batch_coarse: int = 16
    batch_refine: int = 32
    lr: float = 0.003
    coord_weight: float = 0.2
    shift_px: float = 8.0  # refine crops are centred this far (uniform) from the truth
    seed: int = 0
    threads: int = 1  # torch threads while training: part of what the figures depend on
    val_every: int = 250
    distractors: int = 0  # inpainted marker-sized blobs away from the keypoints, per sample
    distractor_side_px: float = 30.0  # their side in original pixels
    # per coarse sample, the chance that the pixels inside the inpainting mask (``masks`` of
    # :func:`train`) are blurred or sharpened by a random amount (:func:`jitter_fill`)
    fill_jitter: float = 0.0
    fill_blur_px: float = 0.3  # its largest blur sigma, in coarse-input pixels
    fill_sharpen: float = 4.0  # its largest unsharp-masking amount
    # weight of an L1 loss (in output cells) on the coarse net's decoded sub-cell position
    # (:func:`peak_centroid`) beside its focal loss; 0: the focal loss alone
    coarse_coord_weight: float = 0.0


def train(
    images: np.ndarray,
    uv: np.ndarray,
    vis: np.ndarray,
    val_images: np.ndarray,
    val_uv: np.ndarray,
    val_vis: np.ndarray,
    cfg: DetectorConfig = DetectorConfig(),  # noqa: B008 - frozen
    tcfg: TrainConfig = TrainConfig(),
    progress: bool = True,
    checkpoint: str | Path | None = None,
    device: str = "auto",
    masks: np.ndarray | None = None,
    time_limit_s: float = math.inf,
    robot: str | None = None,
):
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
        return _train(
            images,
            uv,
            vis,
            val_images,
            val_uv,
            val_vis,
            cfg,
            tcfg,
            progress,
            checkpoint,
            masks,
            time_limit_s,
            robot,
        )


def _train(
    images,
    uv,
    vis,
    val_images,
    val_uv,
    val_vis,
    cfg,
    tcfg,
    progress,
    checkpoint,
    masks,
    time_limit_s,
    robot=None,
):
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
            raise DetectorError(
                f"fill_jitter {tcfg.fill_jitter} needs one mask per training "
                f"image, got {None if masks is None else len(masks)}"
            )
        if np.shape(masks)[1:3] != images.shape[1:3]:
            raise DetectorError(
                f"masks are {np.shape(masks)[1:3]}, the training images {images.shape[1:3]}"
            )
        # the masks at the coarse scale, area-averaged: a soft blend weight per pixel
        small_w = np.stack(
            [
                cv2.resize(
                    (np.asarray(m) > 0).astype(np.float32), (w, h), interpolation=cv2.INTER_AREA
                )
                for m in masks
            ]
        )
    # refine_steps 0 (and wide_steps 0): a coarse-only training, for a detector read with
    # passes "coarse_only" alone; its context nets stay at their initial weights and
    # :func:`apply_passes` refuses any schedule that would run them
    coarse_only = cfg.hole and tcfg.refine_steps == 0
    wide_steps = tcfg.wide_steps if det.wide is not None and not coarse_only else 0
    if det.wide is not None and wide_steps < 1 and not coarse_only:
        raise DetectorError("the detector has a wide stage: wide_steps must be >= 1")
    if tcfg.refine_steps < 1 and not cfg.hole:
        raise DetectorError("a plain-mode detector always refines: refine_steps must be >= 1")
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
            src = add_distractors(
                src,
                kp_s,
                vis[i],
                rng,
                tcfg.distractors,
                tcfg.distractor_side_px * s,
                tcfg.distractor_side_px * s,
            )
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
    coarse_s = time.perf_counter() - t0

    # stage 2: refinement on full-resolution crops around (shifted) true keypoints
    if cfg.hole:
        for name, net, crop, sc, rhos, _head in det.hole_stages():
            steps = wide_steps if name == "wide" else tcfg.refine_steps
            _train_refine_holes(
                det,
                name,
                net,
                crop,
                sc,
                rhos,
                steps,
                images,
                uv,
                vis,
                val_images,
                val_uv,
                val_vis,
                tcfg,
                rng,
                history,
                limit,
                progress,
            )
    else:
        _train_refine(
            det, images, uv, vis, val_images, val_uv, val_vis, tcfg, rng, history, limit, progress
        )
    det.refine.eval()
    planned = {"coarse": tcfg.coarse_steps, "wide": wide_steps, "refine": tcfg.refine_steps}
    det.meta = {
        "train": asdict(tcfg),
        "lr_schedule": knn.SCHEDULE,
        "steps_planned": sum(planned.values()),
        "steps_done": len(history),
        **{f"{k}_steps_planned": v for k, v in planned.items()},
        **{f"{k}_steps_done": sum(h["stage"] == k for h in history) for k in planned},
        "n_train": int(len(images)),
        "train_data": training_fingerprint(images, uv, vis),
        "history": history,
    }
    if robot is not None:  # only when named: a checkpoint keeps its bytes otherwise
        det.meta["robot"] = str(robot)
    train_s = time.perf_counter() - t0
    det.timing = {"train_s": train_s, "coarse_s": coarse_s, "context_s": train_s - coarse_s}
    if checkpoint is not None:
        det.save(checkpoint)
    return det, history


def _check_limit(history: list[dict], limit: tuple) -> None:
    """The detector training's wall-clock guard after each step (:func:`kpwork.torchkit.
    check_time_limit`); ``limit`` is (t0, limit_s, steps planned over all stages)."""
    t0, limit_s, planned = limit
    knn.check_time_limit(
        f"detector training ({history[-1]['stage']} stage)",
        t0,
        limit_s,
        len(history),
        planned,
        "time_limit_s",
    )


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


def _train_refine_holes(
    det,
    name,
    net,
    S,
    sc,
    rhos,
    steps,
    images,
    uv,
    vis,
    val_images,
    val_uv,
    val_vis,
    tcfg,
    rng,
    history,
    limit,
    progress,
):
    """Hole-mode refinement: each sample is a crop centred on an estimate drawn uniformly in
    a disc of radius rho around the true point (rho log-uniform over the pass schedule's
    range), every visible keypoint blanked by a disc of ``hole_radii(rho)`` around its own
    such estimate - the same picture the detector makes at test time, whatever the images'
    markers looked like."""
    cfg = det.cfg
    if steps == 0:  # a coarse-only training (see _train)
        net.eval()
        return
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
            est = kp + (rho * np.sqrt(rng.uniform(0, 1, len(kp))))[:, None] * np.stack(
                [np.cos(a), np.sin(a)], 1
            )
            x, oc = hole_crop(img, est[k], est[vis[i]], det.hole_radii(rho)[vis[i]], S, sc)
            local = (kp - oc + 0.5) * sc - 0.5  # cells
            inside = (local >= 0).all(1) & (local <= n_cells - 1).all(1) & vis[i]
            own = np.zeros(len(kp), bool)
            own[k] = True
            xs.append(x)
            ts.append(_gaussians((n_cells, n_cells), local, inside & own, cfg.sigma_refine))
            kk.append(k)
            cs.append(local[k])
        loss, coord = _refine_step(
            det,
            net,
            opt,
            sched,
            torch.from_numpy(np.stack(xs)),
            torch.from_numpy(np.stack(ts)),
            kk,
            cs,
            tcfg,
            sc,
        )
        rec = {"stage": name, "step": step, "loss": loss, "coord_err_px": coord}
        if name == "refine" and ((step + 1) % tcfg.val_every == 0 or step == steps - 1):
            net.eval()
            rec["val_err_px"] = _val_full(det, val_images, val_uv, val_vis)
            net.train()
        history.append(rec)
        _check_limit(history, limit)
    net.eval()


def _train_refine(
    det, images, uv, vis, val_images, val_uv, val_vis, tcfg, rng, history, limit, progress
):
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
            win = add_distractors(
                win,
                uv[i] - o,
                vis[i],
                rng,
                tcfg.distractors,
                tcfg.distractor_side_px,
                tcfg.distractor_side_px,
            )
            img, kp = augment(win, uv[i] - o, rng, max_shift_px=0.0)
            x0 = pad + int(rng.integers(-2, 3))
            y0 = pad + int(rng.integers(-2, 3))
            crop = img[y0 : y0 + S, x0 : x0 + S]
            local = kp - [x0, y0]
            xs.append(crop)
            inside = (local >= 0).all(1) & (local <= S - 1).all(1) & vis[i]
            ts.append(_gaussians((S, S), local, inside, cfg.sigma_refine))
            kk.append(k)
            cs.append(local[k])
        loss, coord = _refine_step(
            det,
            net,
            opt,
            sched,
            _to_tensor(np.stack(xs)),
            torch.from_numpy(np.stack(ts)),
            kk,
            cs,
            tcfg,
        )
        rec = {"stage": "refine", "step": step, "loss": loss, "coord_err_px": coord}
        if (step + 1) % tcfg.val_every == 0 or step == tcfg.refine_steps - 1:
            det.refine.eval()
            rec["val_err_px"] = _val_full(det, val_images, val_uv, val_vis)
            net.train()
        history.append(rec)
        _check_limit(history, limit)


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
