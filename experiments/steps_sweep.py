"""Validation error of notebook 04's coarse detector against its training length.

Each step count is its own training (one cycle of the rate over exactly those steps), in the
default recipe of ``params/default/04_train_keypoints.yaml``, on the ``learned`` Panda
training images; it is scored with ``passes: coarse_only`` (what notebook 04 evaluates) on
the whole validation split against its labels. The test split is never opened. Along one run
the rate is still annealing, so notebook 04's in-run curve is only an upper bound on what a
shorter training reaches: this is the table the default ``coarse_steps`` is chosen from.

Needs notebooks 02 and 03's default outputs (``make inpaint``). Usage::

    python experiments/steps_sweep.py --steps 600 1200 2500 --threads 2 --out table.csv
"""

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import pandas as pd

from kpwork import datasets as ds
from kpwork import detector as dt
from kpwork import keypoint_train as kt
from kpwork import params
from kpwork.fileio import resolve
from kpwork.stages import train_keypoints as tk

STEM = "04_train_keypoints"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, nargs="+", required=True, help="coarse step counts")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--condition", default="learned")
    ap.add_argument("--profile", default="default")
    ap.add_argument(
        "--out", type=Path, required=True, help="CSV written with one row per step count"
    )
    a = ap.parse_args()
    P = params.load(STEM, profile=a.profile)
    data = resolve(P.dataset_root) / a.robot
    ds.seal("test")
    imgs, uv, vis = ds.load_labelled(
        data,
        ds.image_dir(data, resolve(P.inpainted_root), a.robot, a.condition, "train"),
        "train",
        P.max_train_images,
    )
    val = ds.load_labelled(data, data / "val" / "clean", "val")
    masks = ds.load_masks(data, "train", P.max_train_images) if P.fill_jitter > 0 else None
    cfg = kt.detector_config(tk.net_kwargs(P), data, uv.shape, imgs.shape[1:3])  # notebook 04's
    rows = []
    for n in a.steps:
        tc = dataclasses.replace(
            tk.train_config(P),
            coarse_steps=n,
            refine_steps=1,
            wide_steps=0,
            val_every=10**9,
            threads=a.threads,
        )
        t = time.perf_counter()
        det, _ = dt.train(
            imgs, uv, vis, val[0][:0], val[1][:0], val[2][:0], cfg, tc, progress=False, masks=masks
        )
        train_s = time.perf_counter() - t
        pred = dt.apply_passes(det, "coarse_only").predict_all(val[0])
        err = np.linalg.norm(pred[..., :2] - val[1], axis=-1)[val[2]]
        rows.append(
            dict(
                coarse_steps=n,
                threads=a.threads,
                val_err_mean_px=float(err.mean()),
                val_err_median_px=float(np.median(err)),
                val_within5=float((err < 5).mean()),
                train_s=train_s,
                n_val=len(val[0]),
            )
        )
        print(rows[-1], flush=True)
        pd.DataFrame(rows).to_csv(a.out, index=False)


if __name__ == "__main__":
    main()
