"""How good must a fill be? The `learned` Panda detector trained on fills moved toward the truth.

An analysis script beside notebook 04 (it reads the datasets of stages 02 and 03 in a
profile). Each training image is ``clean + alpha * (fill - clean)``: alpha 1 is notebook 03's
learned fill, 0 the paired clean render (the oracle). The residual under the masks scales
by alpha, so the fill's PSNR there rises by -20 log10(alpha) dB. This is a diagnostic, not a
method: it uses the pairing, which a detector trained on inpainted images does not have.
With ``--band low`` or ``high`` the images keep only the residual's Gaussian low-pass, or
what it leaves (see :func:`blend`).
Each run trains the coarse net alone (notebook 04's params otherwise, the step cap instead
of the time budget) and scores it on the clean test renders.

    .venv/bin/python experiments/fill_fidelity.py --alpha 0.5 --steps 2000 --threads 1 \\
        --out a05.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np


def blend(
    fill: np.ndarray, clean: np.ndarray, alpha: float, band: str = "all", sigma_px: float = 4.0
) -> np.ndarray:
    """clean + alpha R, rounded to uint8 (alpha in [0, 1]), where R is the residual
    fill - clean (``band`` "all"), its Gaussian low-pass of ``sigma_px`` ("low", which
    spreads a little past the masks) or what that low-pass leaves ("high")."""
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha!r}")
    if band not in ("all", "low", "high"):
        raise ValueError(f"band must be all, low or high, got {band!r}")
    out = np.empty_like(fill)
    for i in np.ndindex(fill.shape[:-3]):  # one image at a time: float copies of a whole
        c = clean[i].astype(np.float32)  # training set do not fit in memory
        r = fill[i].astype(np.float32) - c
        if band != "all":  # inpaint.gaussian_blur is the training loss's twin (torch, zero
            # padding, radius 3 sigma): R is 0 outside the masks, so the two differ only
            # where a mask meets the image border and in OpenCV's 4-sigma tails
            low = cv2.GaussianBlur(r, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT)
            r = low if band == "low" else r - low
        out[i] = np.clip(np.rint(c + alpha * r), 0, 255)
    return out


def mask_psnr(a: np.ndarray, b: np.ndarray, masks: np.ndarray) -> float:
    """PSNR (8-bit) over every masked pixel of the stacks a and b, pooled (notebook 03's
    ``inpaint.region_metrics`` averages per image instead)."""
    d = a[masks].astype(np.float64) - b[masks].astype(np.float64)
    mse = float(np.mean(d**2))
    return float("inf") if mse == 0 else float(10 * np.log10(255.0**2 / mse))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alpha", type=float, required=True)
    ap.add_argument("--steps", type=int, default=2000, help="coarse steps")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument(
        "--band",
        default="all",
        choices=("all", "low", "high"),
        help="which part of the residual the images keep (see blend)",
    )
    ap.add_argument("--sigma", type=float, default=4.0, help="the band split, original px")
    ap.add_argument(
        "--fills",
        default=None,
        help="folder of the training fills (default: notebook 03's learned fill)",
    )
    ap.add_argument("--seed", type=int, default=None, help="the training seed (params' seed)")
    ap.add_argument("--profile", default="default")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--out", required=True, help="JSON file for the result")
    a = ap.parse_args(argv)
    # detector.train uses every core it is told of; two runs side by side take one each
    os.cpu_count = lambda: a.threads  # noqa: E731 - read by detector.train
    from kpwork import datasets as ds
    from kpwork import detector as dt
    from kpwork import metrics as km
    from kpwork import params
    from kpwork.fileio import resolve

    P = params.load("04_train_keypoints", profile=a.profile)
    data = resolve(P.dataset_root) / a.robot
    fill_dir = (
        Path(a.fills)
        if a.fills
        else ds.image_dir(data, resolve(P.inpainted_root), a.robot, "learned", "train")
    )
    fills, uv, vis = ds.load_labelled(data, fill_dir, "train", P.max_train_images)
    clean, uv_c, _ = ds.load_labelled(data, data / "train" / "clean", "train", P.max_train_images)
    if not np.array_equal(uv, uv_c):
        raise SystemExit("the fills and the clean renders carry different labels")
    masks = ds.load_masks(data, "train", P.max_train_images)
    psnr_fill = mask_psnr(fills, clean, masks)
    imgs = blend(fills, clean, a.alpha, a.band, a.sigma)
    psnr_blend = mask_psnr(imgs, clean, masks)
    del fills, clean
    val = ds.load_labelled(data, data / "val" / "clean", "val", P.max_val_images)
    cfg = dt.DetectorConfig(
        n_keypoints=uv.shape[1],
        image_hw=imgs.shape[1:3],
        coarse_scale=P.coarse_scale,
        coarse_width=P.coarse_width,
        refine_width=P.refine_width,
        crop_px=P.crop_px,
        hole=True,
        hole_radius_px=tuple(ds.footprint_radius(data)),
        hole_rho_px=P.hole_rho_px,
        refine_scale=P.refine_scale,
        refine_head=P.refine_head,
    )
    tcfg = dt.TrainConfig(
        coarse_steps=a.steps,
        refine_steps=1,
        wide_steps=0,
        batch_coarse=P.batch_coarse,
        batch_refine=P.batch_refine,
        lr=P.lr,
        coord_weight=P.coord_weight,
        val_every=a.steps,
        seed=P.seed if a.seed is None else a.seed,
        fill_jitter=P.fill_jitter,
        fill_blur_px=P.fill_blur_px,
        fill_sharpen=P.fill_sharpen,
        coarse_coord_weight=P.coarse_coord_weight,
    )
    t0 = time.perf_counter()
    det, _ = dt.train(imgs, uv, vis, *val, cfg, tcfg, masks=masks, progress=False)
    train_s = time.perf_counter() - t0
    det = dt.apply_passes(det, "coarse_only")
    t_imgs, t_uv, t_vis, *_ = ds.load_truth(data, "test")
    err = km.pixel_errors(det.predict_all(t_imgs), t_uv, t_vis)
    res = {
        "alpha": a.alpha,
        "coarse_steps": a.steps,
        "threads": a.threads,
        "seed": tcfg.seed,
        "fills": str(fill_dir),
        "profile": a.profile,
        "robot": a.robot,
        "train_s": train_s,
        "fill_mask_psnr_db_train": psnr_fill,
        "band": a.band,
        "sigma_px": a.sigma,
        "blend_mask_psnr_db_train": psnr_blend,
        **km.error_summary(err),
        "err_mean_px_per_keypoint": np.nanmean(err, axis=0).tolist(),
    }
    Path(a.out).write_text(json.dumps(res, indent=1))
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
