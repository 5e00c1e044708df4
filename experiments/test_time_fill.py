"""Does the fair `learned` detector find the robot's keypoints on a clean image once the
image is given what its training images had: fills by the same fair inpainter at the
keypoints? (docs/findings/fair-protocol.md)

Notebook 04's `learned` detector trains on marker images whose markers the fair inpainter
(trained on the `unpaired` split only) filled; it never sees the robot clean where a marker
sat, and on clean renders it loses the end-effector keypoint (>20 px in 9 of 10 validation
images). Here nothing is retrained: each clean image is first read as it is (pass 0); then,
at every predicted keypoint, a marker-shaped hole (the component of a training image's marker
mask at that keypoint, moved there) is filled by the fair inpainter, and the filled image is
read again; ``--passes`` times, each from the previous pass's keypoints. Only what a real rig
has is used: the clean image itself, the fair inpainter, the detector and the labelled
split's marker masks (shapes only). Scored on the validation split's clean renders (never
the test split), per keypoint too.

    .venv/bin/python experiments/test_time_fill.py --profile default --val 60 --passes 3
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
from kpwork import metrics as km
from kpwork import parallel as par
from kpwork import params
from kpwork.fileio import resolve
from kpwork.stages import train_keypoints as tk


def marker_shapes(masks: np.ndarray, uv: np.ndarray, vis: np.ndarray) -> list[list[np.ndarray]]:
    """Per keypoint, the (M, 2) pixel offsets of the marker-mask component that covers it in
    each training image where one does (the shapes a fill had at that keypoint)."""
    K = uv.shape[1]
    out: list[list[np.ndarray]] = [[] for _ in range(K)]
    for m, u, v in zip(masks, uv, vis, strict=True):
        n_cc, lab = cv2.connectedComponents(m.astype(np.uint8))
        for k in range(K):
            x, y = np.round(u[k]).astype(int)
            if not v[k] or not (0 <= y < m.shape[0] and 0 <= x < m.shape[1]) or lab[y, x] == 0:
                continue
            ys, xs = np.nonzero(lab == lab[y, x])
            out[k].append(np.stack([xs - u[k, 0], ys - u[k, 1]], axis=1))
    return out


def hole(
    shape, uv_pred: np.ndarray, shapes, rng, dilate_px: int, jitter_px: float = 0.0, base=None
) -> np.ndarray:
    """A mask with one marker shape of each keypoint's own moved to its predicted position
    (``base``: a mask to start from, e.g. the image's own markers), and with ``jitter_px`` > 0
    a second copy moved by a random offset of up to that length, so that the hole's centre
    is not the keypoint."""
    H, W = shape
    m = np.zeros((H, W), bool) if base is None else base.astype(bool).copy()
    for k, p in enumerate(uv_pred):
        if not shapes[k] or not np.all(np.isfinite(p)):
            continue
        off = shapes[k][rng.integers(len(shapes[k]))]
        centres = [p] if base is None else []
        if jitter_px > 0:
            a, r = rng.uniform(0, 2 * np.pi), jitter_px * np.sqrt(rng.uniform())
            centres.append(p + r * np.array([np.cos(a), np.sin(a)]))
        for c in centres:
            xy = np.round(off + c).astype(int)
            ok = (xy[:, 0] >= 0) & (xy[:, 0] < W) & (xy[:, 1] >= 0) & (xy[:, 1] < H)
            m[xy[ok, 1], xy[ok, 0]] = True
    if dilate_px > 0:
        m = cv2.dilate(m.astype(np.uint8), np.ones((2 * dilate_px + 1,) * 2, np.uint8)) > 0
    return m


def evaluate(det, val, shapes, model, rng, passes: int, dilate: int, jitter: float) -> dict:
    """Pass 0 on the clean images, then ``passes`` passes on fills at the last keypoints."""
    imgs, uv, vis = val
    pred = det.predict_all(imgs)
    rows: dict = {}
    for p in range(passes + 1):
        err = km.pixel_errors(pred, uv, vis)
        per_kp = np.where(vis, err, np.nan)
        s = km.error_summary(err)
        rows[f"pass{p}"] = {
            "err_mean_px": s["err_mean_px"],
            "err_median_px": s["err_median_px"],
            "err_mean_px_per_keypoint": np.nanmean(per_kp, 0).round(2).tolist(),
            "err_median_px_per_keypoint": np.nanmedian(per_kp, 0).round(2).tolist(),
            "beyond_20px_per_keypoint": np.nanmean(per_kp > 20, 0).round(3).tolist(),
        }
        print(p, json.dumps(rows[f"pass{p}"]), flush=True)
        if p == passes:
            break
        filled = np.stack(
            [
                ip.inpaint(
                    x, hole(x.shape[:2], q[:, :2], shapes, rng, dilate, jitter), "learned", model
                )
                for x, q in zip(imgs, pred, strict=True)
            ]
        )
        pred = det.predict_all(filled)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="default")
    ap.add_argument("--val", type=int, default=60)
    ap.add_argument("--passes", type=int, default=3)
    ap.add_argument("--dilate", type=int, default=1)
    ap.add_argument("--jitter", type=float, default=0.0, help="px; a second, moved marker copy")
    ap.add_argument("--detector", default=None, help="default: the profile's learned Panda model")
    ap.add_argument("--train-steps", type=int, default=0, help="> 0: train two detectors alike")
    ap.add_argument("--images", type=int, default=800)
    ap.add_argument("--out", default="/tmp/kpwork_test_time_fill")
    a = ap.parse_args()
    P = params.load("04_train_keypoints", profile=a.profile)
    P3 = params.load("03_inpainting", profile=a.profile)
    dataset = resolve(P.dataset_root) / "panda"
    n_tr = max(300, a.images if a.train_steps else 0)
    with ds.sealed("test", "test_plain"):
        mk, uv_tr, vis_tr = ds.load_labelled(dataset, dataset / "train" / "markers", "train", n_tr)
        masks = ds.load_masks(dataset, "train", n_tr)
        val = ds.load_labelled(dataset, dataset / "val" / "clean", "val", a.val)
        if a.train_steps:
            own = ds.image_dir(dataset, resolve(P.inpainted_root), "panda", "learned", "train")
            fills, _, _ = ds.load_labelled(dataset, own, "train", a.images)
    shapes = marker_shapes(masks[:300], uv_tr[:300], vis_tr[:300])
    model = ip.LearnedInpainter.load(resolve(P3.model_path), device="cpu")
    rng = np.random.default_rng([P.seed, 91])
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: dict = {"images_val": a.val, "dilate_px": a.dilate, "jitter_px": a.jitter}
    t0 = time.perf_counter()
    if not a.train_steps:
        ckpt = a.detector or str(resolve(P.model_dir) / "detector_panda_learned.pt")
        det = dt.Detector.load(ckpt, device="cpu", robot="panda")
        rows["detector"] = ckpt
        rows["eval"] = evaluate(det, val, shapes, model, rng, a.passes, a.dilate, a.jitter)
    else:
        from decoy_fills import _train, coarse_config  # the same training job

        n = a.images
        holes = [
            hole(m.shape, u, shapes, rng, a.dilate, a.jitter, base=m)
            for m, u in zip(masks[:n], uv_tr[:n], strict=True)
        ]
        jit = np.stack(
            [ip.inpaint(x, h, "learned", model) for x, h in zip(mk[:n], holes, strict=True)]
        )
        cv2.imwrite(str(out / "jitter_example.png"), cv2.cvtColor(jit[0], cv2.COLOR_RGB2BGR))
        rows["fill_s"] = time.perf_counter() - t0
        tcfg = coarse_config(P, a.train_steps)
        cfg_kw = tk.net_kwargs(P)
        vval = (val[0][:20], val[1][:20], val[2][:20])
        jobs = [
            (x, uv_tr[:n], vis_tr[:n], m, vval, cfg_kw, tcfg, dataset, out / f"{name}.pt")
            for name, x, m in (("fills", fills, masks[:n]), ("jitter", jit, np.stack(holes)))
        ]
        res = list(par.imap_ordered(_train, jobs, workers=2))
        for name, (ckpt, train_s) in zip(("fills", "jitter"), res, strict=True):
            det = dt.Detector.load(ckpt, device="cpu", robot="panda")
            print(name, flush=True)
            rows[name] = {
                "train_s": train_s,
                "eval": evaluate(det, val, shapes, model, rng, a.passes, a.dilate, a.jitter),
            }
    rows["seconds"] = time.perf_counter() - t0
    print(json.dumps(rows, indent=1))
    (out / "result.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
