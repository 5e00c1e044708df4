"""Does a fill paint the joint where its mask is? Detectors read on clean renders refilled in
moved masks.

An analysis script beside notebook 04 (it reads the datasets of stage 02 and the models of
stages 03 and 04 in a profile). Each clean test render of the robot is inpainted again by
notebook 03's learned inpainter, in its markers' own masks (the detected quads, scaled by
the dataset's ``mask_scale``) moved by ``--shift`` pixels along x, and notebook 04's
``learned`` and ``clean`` detectors (coarse net alone) read it. It writes:

* ``gain_x_<condition>``: how far an estimate moves per pixel the masks move (the central
  difference between the shifts +d and -d; 1 = it follows the fill, 0 = it ignores it), and
  per keypoint;
* ``err_mean_px_<condition>_renders`` and ``_refilled``: each detector's error on the renders
  and on the renders refilled in their unmoved masks (the fill it was, or was not, trained on);
* ``err_mean_px_learned_retest_<i>``: test-time re-inpainting, which a markerless robot
  allows: the masks' quads placed on the ``learned`` detector's estimate, the render refilled
  there and read again, ``--rounds`` times. (The quads' shapes are the true markers', which
  a markerless image does not give: the most this could do.)

    .venv/bin/python experiments/fill_follows_mask.py --images 100 --out follows.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def quads(recs: list[dict], vis: np.ndarray) -> list[list[np.ndarray]]:
    """Per image, the (4, 2) detected corners of each visible keypoint's marker (K entries;
    None where the keypoint is not visible)."""
    return [
        [
            np.asarray(m["corners_px"], float) if vis[n, k] else None
            for k, m in enumerate(r["markers"])
        ]
        for n, r in enumerate(recs)
    ]


def moved_masks(
    shape_hw: tuple[int, int], corner_sets: list, offsets: np.ndarray, scale: float
) -> np.ndarray:
    """(H, W) bool: each marker quad (``None`` skipped) moved by its (2,) offset, scaled by
    ``scale`` about its centre and filled (:func:`kpwork.markers.mask`)."""
    from kpwork import markers as mk

    sets = [c + o for c, o in zip(corner_sets, offsets, strict=True) if c is not None]
    return mk.mask(shape_hw, sets, scale) > 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--images", type=int, default=100, help="the first N test images")
    ap.add_argument("--shift", type=float, default=3.0, help="mask shift d (px), +d and -d")
    ap.add_argument("--rounds", type=int, default=3, help="test-time re-inpainting rounds")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--inpainter",
        default=None,
        help="another inpainter checkpoint (experiments/inpaint_trial.py's model.pt)",
    )
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(a.threads)
    from kpwork import datasets as ds
    from kpwork import detector as dt
    from kpwork import inpaint as ip
    from kpwork import metrics as km
    from kpwork import params
    from kpwork.datasets import load_manifest
    from kpwork.fileio import resolve

    P3, P4 = (
        params.load("03_inpainting", profile=a.profile),
        params.load("04_train_keypoints", profile=a.profile),
    )
    data = resolve(P4.dataset_root) / a.robot
    scale = float(load_manifest(data)["identity"]["config"]["mask_scale"])
    imgs, uv, vis, _, _, recs = ds.load_truth(data, "test", a.images)
    Q = quads(recs, vis)
    uv_det = np.array(
        [[m["uv"] if m["detected"] else m["uv_true"] for m in r["markers"]] for r in recs], float
    )
    inp = ip.LearnedInpainter.load(resolve(a.inpainter or P3.model_path))

    def refill(offsets: np.ndarray) -> np.ndarray:  # offsets (N, K, 2)
        return np.stack(
            [
                ip.inpaint(img, moved_masks(img.shape[:2], Q[n], offsets[n], scale), "learned", inp)
                for n, img in enumerate(imgs)
            ]
        )

    def err(pred: np.ndarray) -> float:
        return float(np.nanmean(km.pixel_errors(pred, uv, vis)))

    zero = np.zeros(uv.shape)
    dx = np.zeros(uv.shape)
    dx[..., 0] = a.shift
    fills = {d: refill(zero + s * dx) for d, s in (("-", -1), ("0", 0), ("+", 1))}
    out = {
        "profile": a.profile,
        "robot": a.robot,
        "images": len(imgs),
        "shift_px": a.shift,
        "inpainter": str(a.inpainter or P3.model_path),
    }
    for cond in ("learned", "clean"):
        det = dt.apply_passes(
            dt.Detector.load(resolve(P4.model_dir) / f"detector_{a.robot}_{cond}.pt"), "coarse_only"
        )
        pred = {d: det.predict_all(f) for d, f in fills.items()}
        g = (pred["+"][..., 0] - pred["-"][..., 0]) / (2 * a.shift)
        out[f"gain_x_{cond}"] = float(g[vis].mean())
        out[f"gain_x_{cond}_per_keypoint"] = [
            float(g[:, k][vis[:, k]].mean()) for k in range(vis.shape[1])
        ]
        p = det.predict_all(imgs)
        out[f"err_mean_px_{cond}_renders"] = err(p)
        out[f"err_mean_px_{cond}_refilled"] = err(pred["0"])
        if cond == "learned":
            for i in range(a.rounds):  # the quads centred on the last estimate
                p = det.predict_all(refill(p[..., :2] - uv_det))
                out[f"err_mean_px_learned_retest_{i + 1}"] = err(p)
        print(json.dumps({k: v for k, v in out.items() if cond in k}), flush=True)
    Path(a.out).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
