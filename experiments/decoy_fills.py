"""Does a detector trained on `learned` fills stop keying on them when the same inpainter
also fills marker-shaped decoys elsewhere on the robot? (docs/findings/fair-protocol.md)

Notebook 04's fair `learned` detector scores 1.1 px on its own training images and 22.8 px on
the clean renders of the same configurations: it finds the fills, which mark the keypoints.
Here the training images of the `learned` condition get, in addition, ``--decoys`` copies of
their own marker masks moved along the robot's links (between consecutive keypoints, away from
every keypoint) and filled by the same fair inpainter (``data/models/<profile>/inpainter.pt``),
so a fill no longer says "keypoint". Only what the `learned` condition may read is used: its
inpainted images, the labelled split's marker labels and masks, and the fair inpainter.

Two detectors train alike (notebook 04's network and settings, ``--steps`` coarse steps on
``--images`` training images, one thread each, side by side), without and with decoys, and
are scored on the validation split's clean renders (the evaluation a choice may read; never
the test split), per keypoint too, and on their own training images.

    .venv/bin/python experiments/decoy_fills.py --profile default --images 800 --steps 600
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from kpwork import datasets as ds
from kpwork import detector as dt
from kpwork import inpaint as ip
from kpwork import keypoint_train as kt
from kpwork import metrics as km
from kpwork import parallel as par
from kpwork import params
from kpwork.fileio import resolve
from kpwork.stages import train_keypoints as tk


def decoy_mask(mask: np.ndarray, uv: np.ndarray, vis: np.ndarray, rng, n: int) -> np.ndarray:
    """``n`` of ``mask``'s connected components moved to random points of the segments between
    consecutive visible keypoints (a quarter to three quarters along), each at least its own
    radius plus 6 px from every keypoint; the union of the moved components."""
    n_cc, lab, stats, cent = cv2.connectedComponentsWithStats(mask.astype(np.uint8))
    comps = [i for i in range(1, n_cc) if stats[i, cv2.CC_STAT_AREA] >= 4]
    pts = uv[vis]
    segs = [(uv[i], uv[i + 1]) for i in range(len(uv) - 1) if vis[i] and vis[i + 1]]
    out = np.zeros_like(mask, bool)
    if not comps or not segs:
        return out
    H, W = mask.shape
    for _ in range(n):
        c = comps[rng.integers(len(comps))]
        ys, xs = np.nonzero(lab == c)
        r = np.hypot(xs - cent[c, 0], ys - cent[c, 1]).max()
        for _ in range(30):
            a, b = segs[rng.integers(len(segs))]
            p = a + rng.uniform(0.25, 0.75) * (b - a)
            if np.min(np.linalg.norm(pts - p, axis=1)) < r + 6:
                continue
            dx, dy = np.round(p - cent[c]).astype(int)
            x2, y2 = xs + dx, ys + dy
            if x2.min() < 0 or y2.min() < 0 or x2.max() >= W or y2.max() >= H:
                continue
            out[y2, x2] = True
            break
    return out & ~mask


def coarse_config(P, steps: int):
    """Notebook 04's training settings for ``steps`` coarse steps alone, on one thread."""
    tcfg = tk.train_config(P)
    return type(tcfg)(
        **{
            **tcfg.__dict__,
            "coarse_steps": steps,
            "refine_steps": 0,
            "wide_steps": 0,
            "threads": 1,
            "val_every": max(1, steps // 10),
        }
    )


def _train(args):
    imgs, uv, vis, masks, val, cfg_kw, tcfg, dataset, ckpt = args
    cfg = kt.detector_config(cfg_kw, dataset, uv.shape, imgs.shape[1:3])
    t0 = time.perf_counter()
    dt.train(imgs, uv, vis, *val, cfg, tcfg, progress=False, checkpoint=ckpt, masks=masks)
    return str(ckpt), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="default")
    ap.add_argument("--images", type=int, default=800)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--decoys", type=int, default=4)
    ap.add_argument("--val", type=int, default=60)
    ap.add_argument("--out", default="/tmp/kpwork_decoys")
    a = ap.parse_args()
    P = params.load("04_train_keypoints", profile=a.profile)
    P3 = params.load("03_inpainting", profile=a.profile)
    dataset = resolve(P.dataset_root) / "panda"
    own = ds.image_dir(dataset, resolve(P.inpainted_root), "panda", "learned", "train")
    rng = np.random.default_rng([P.seed, 77])
    with ds.sealed("test", "test_plain"):
        imgs, uv, vis = ds.load_labelled(dataset, own, "train", a.images)
        masks = ds.load_masks(dataset, "train", a.images)
        val = ds.load_labelled(dataset, dataset / "val" / "clean", "val", a.val)
    model = ip.LearnedInpainter.load(resolve(P3.model_path), device="cpu")
    t0 = time.perf_counter()
    decoyed, decoy_masks = imgs.copy(), masks.copy()
    for i in range(len(imgs)):
        m = decoy_mask(masks[i], uv[i], vis[i], rng, a.decoys)
        if m.any():
            decoyed[i] = ip.inpaint(imgs[i], m, "learned", model)
            decoy_masks[i] |= m  # fill jitter treats the decoys as fills too
    fill_s = time.perf_counter() - t0
    tcfg = coarse_config(P, a.steps)
    cfg_kw = tk.net_kwargs(P)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out / "decoy_example.png"), cv2.cvtColor(decoyed[0], cv2.COLOR_RGB2BGR))
    jobs = [
        (x, uv, vis, m, val, cfg_kw, tcfg, dataset, out / f"{name}.pt")
        for name, x, m in (("plain", imgs, masks), ("decoys", decoyed, decoy_masks))
    ]
    res = list(par.imap_ordered(_train, jobs, workers=2))
    rows = {"fill_s": fill_s, "images": len(imgs), "steps": a.steps, "decoys_per_image": a.decoys}
    for name, (ckpt, train_s) in zip(("plain", "decoys"), res, strict=True):
        det = dt.Detector.load(ckpt, device="cpu", robot="panda")
        err = km.pixel_errors(det.predict_all(val[0]), val[1], val[2])
        e_val = km.error_summary(err)
        per_kp = np.where(val[2], err, np.nan)  # (N, K), NaN where hidden
        e_own = km.error_summary(km.pixel_errors(det.predict_all(imgs[:100]), uv[:100], vis[:100]))
        rows[name] = {
            "train_s": train_s,
            "val_clean_err_mean_px": e_val["err_mean_px"],
            "val_clean_err_median_px": e_val["err_median_px"],
            "train_own_err_mean_px": e_own["err_mean_px"],
            "val_clean_err_mean_px_per_keypoint": np.nanmean(per_kp, 0).round(2).tolist(),
            "val_clean_err_median_px_per_keypoint": np.nanmedian(per_kp, 0).round(2).tolist(),
            "val_clean_beyond_20px_per_keypoint": np.nanmean(per_kp > 20, 0).round(3).tolist(),
        }
    print(json.dumps(rows, indent=1))
    (out / "result.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
