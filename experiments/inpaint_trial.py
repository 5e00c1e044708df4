"""Notebook 03's learned inpainter with other settings: train it the same way, fill a robot's
splits.

An analysis script beside notebook 03 (it reads the datasets of stage 02 in a profile). The
inpainter trains on notebook 03's patches, within notebook 03's time budget, with its
``NetConfig`` and ``TrainConfig`` fields overridden by ``--net`` and ``--train`` (JSON). It
then fills the robot's train and test splits into ``OUT/<robot>`` (the folder that
``experiments/fill_fidelity.py --fills OUT/<robot>/train/images`` trains a detector on) and
writes to ``OUT/result.json`` the test fill's scores (notebook 03's summary) and
:func:`low_band_rms`.

    .venv/bin/python experiments/inpaint_trial.py --net '{"scale": 0.25, "crop_px": 160}' --out q25
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np


def low_band_rms(
    fill: np.ndarray, clean: np.ndarray, mask: np.ndarray, factor: int = 4, sigma_px: float = 1.0
) -> tuple[float, float, int]:
    """(sum of squares, of the residual fill - clean; the same of its Gaussian low-pass of
    ``sigma_px``; pixel count), both taken after the images are area-downscaled by ``factor``
    (notebook 04's input), over the downscaled pixels that are mostly masked. Sum over
    images and divide to pool them: RMS = sqrt(sum / (3 n))."""
    from kpwork.inpaint import area_downscale

    m = area_downscale(np.asarray(mask) > 0, factor) > 0.5
    r = area_downscale(fill, factor) - area_downscale(clean, factor)
    low = cv2.GaussianBlur(r, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT)
    return float((r[m] ** 2).sum()), float((low[m] ** 2).sum()), int(m.sum())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--net", default="{}", help="NetConfig fields (JSON), over notebook 03's")
    ap.add_argument("--train", default="{}", help="TrainConfig fields (JSON), over notebook 03's")
    ap.add_argument("--profile", default="default")
    ap.add_argument("--robot", default="panda", help="the robot whose splits are filled")
    ap.add_argument("--out", required=True, help="folder for the model, fills and result.json")
    a = ap.parse_args(argv)
    from kpwork import inpaint as ip
    from kpwork import params
    from kpwork.datasets import load_manifest, read_rgb
    from kpwork.fileio import resolve
    from kpwork.stages import inpainting as st

    P = params.load("03_inpainting", profile=a.profile)
    robots = list(P.robots)
    src = {r: resolve(P.dataset_root) / r for r in robots}
    net_cfg = ip.NetConfig(
        **{
            "width": P.net_width,
            "blocks": P.net_blocks,
            "crop_px": P.crop_px,
            "scale": P.net_scale,
            **json.loads(a.net),
        }
    )
    tcfg = ip.TrainConfig(
        **{
            "steps": P.train_steps,
            "batch": P.batch,
            "lr": P.lr,
            "grad_weight": P.grad_weight,
            "seed": P.seed,
            "threads": P.train_threads,
            "val_every": max(1, P.train_steps // 12),
            "real_mask_frac": P.real_mask_frac,
            **json.loads(a.train),
        }
    )
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    # notebook 03's patches, drawn the same way
    rng = np.random.default_rng(P.seed)
    size = net_cfg.crop_px + 16
    tp = [
        st.training_patches(
            src[r],
            "train",
            size,
            rng,
            P.random_patches_per_image,
            P.max_train_images,
            with_masks=True,
            map_ids=net_cfg.marker_ids,
            map_scale=net_cfg.scale,
            bank=st.exemplar_bank(src[r]) if net_cfg.exemplar else None,
        )
        for r in robots
    ]
    patches, patch_masks = np.concatenate([t[0] for t in tp]), np.concatenate([t[1] for t in tp])
    patch_maps = np.concatenate([t[2] for t in tp]) if net_cfg.map_channels else None
    del tp
    val = np.concatenate([st.training_patches(src[r], "val", size, rng, 0, 64) for r in robots])
    model, _ = ip.train(
        patches,
        val,
        net_cfg,
        tcfg,
        checkpoint=out / "model.pt",
        patch_masks=patch_masks,
        patch_maps=patch_maps,
        progress=False,
    )
    meta = {"steps_done": model.meta["steps_done"], "train_s": model.timing["train_s"]}
    del patches, patch_masks, patch_maps, model
    fills = out / a.robot
    st.inpaint_dataset(
        src[a.robot],
        fills,
        "learned",
        out / "model.pt",
        P.telea_radius_px,
        P.workers,
        True,
        progress=False,
        splits=["train", "test"],
    )
    scores = st.summarize(
        st.score_split(src[a.robot], {"learned": fills}, "test", P.ring_px).assign(robot=a.robot)
    )
    sums = np.zeros(3)
    for r in load_manifest(src[a.robot])["images"]["test"]:
        n = f"{r['id']:06d}.png"
        sums += low_band_rms(
            read_rgb(fills / "test" / "images" / n),
            read_rgb(src[a.robot] / "test" / "clean" / n),
            st.read_mask(src[a.robot] / "test" / "mask" / n),
        )
    res = {
        "net": json.loads(a.net),
        "train": json.loads(a.train),
        "profile": a.profile,
        "robot": a.robot,
        **meta,
        **scores,
        "small_rms_test": float(np.sqrt(sums[0] / max(3 * sums[2], 1))),
        "small_low_rms_test": float(np.sqrt(sums[1] / max(3 * sums[2], 1))),
    }
    (out / "result.json").write_text(json.dumps(res, indent=1))
    print(json.dumps(res))
    return 0


if __name__ == "__main__":  # inpaint_dataset's workers are spawned and import this module
    sys.exit(main())
