"""The exemplar bank's settings (``kpwork.exemplar.SETTINGS``) scored on the validation split.

For each candidate (side_px, ring_px, k) the bank is built from a robot's training split
(clean renders and their detected markers, as notebook 03 builds it) and fills the markers
of the validation split's marker images; the fill is scored against the paired clean render
inside the inpainting mask (mean absolute error in grey levels, and PSNR). The test split is
sealed. The setting with the lowest validation error is what ``SETTINGS`` should hold.

Needs notebook 02's default datasets (``make pairs``). Usage::

    python experiments/exemplar_settings.py --out exemplar_settings.csv
"""

import argparse
import itertools
import time
from pathlib import Path

import numpy as np
import pandas as pd

from kpwork import datasets as ds
from kpwork import exemplar as ex
from kpwork import params
from kpwork.fileio import resolve
from kpwork.stages import inpainting as st


def score(bank, data: Path, recs: list[dict]) -> dict:
    err, n = 0.0, 0
    sq = 0.0
    for r in recs:
        img = ds.read_rgb(data / "val" / "markers" / f"{r['id']:06d}.png")
        clean = ds.read_rgb(data / "val" / "clean" / f"{r['id']:06d}.png")
        mask = ds.read_mask(data / "val" / "mask" / f"{r['id']:06d}.png") > 0
        fill = bank.fill(img, mask, st.record_markers(r))
        d = fill[mask].astype(np.float64) - clean[mask]
        err += np.abs(d).sum()
        sq += (d**2).sum()
        n += d.size
    mse = sq / max(n, 1)
    return {"l1_mask": err / max(n, 1), "psnr_mask_db": 10 * np.log10(255.0**2 / mse)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--side", type=int, nargs="+", default=[8, 16])
    ap.add_argument("--ring", type=int, nargs="+", default=[2, 4, 8])
    ap.add_argument("--k", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--robots", nargs="+", default=["panda", "excavator"])
    ap.add_argument("--val-images", type=int, default=60)
    ap.add_argument("--profile", default="default")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    P = params.load("03_inpainting", profile=a.profile)
    ds.seal("test")
    rows = []
    for robot in a.robots:
        data = resolve(P.dataset_root) / robot
        recs = ds.load_manifest(data)["images"]["val"][: a.val_images]
        for side, ring in itertools.product(a.side, a.ring):
            t = time.perf_counter()
            bank = st.exemplar_bank(data, "train", P.max_train_images, side_px=side, ring_px=ring)
            build_s = time.perf_counter() - t
            for k in a.k:
                bank.k = int(k)
                t = time.perf_counter()
                row = dict(robot=robot, side_px=side, ring_px=ring, k=k, **score(bank, data, recs))
                row.update(build_s=build_s, fill_s=time.perf_counter() - t, n_val=len(recs))
                rows.append(row)
                print(row, flush=True)
                pd.DataFrame(rows).to_csv(a.out, index=False)
    df = pd.DataFrame(rows)
    mean = df.groupby(["side_px", "ring_px", "k"])[["l1_mask", "psnr_mask_db"]].mean()
    print(mean.sort_values("l1_mask").round(3).to_string())
    print("current SETTINGS:", ex.SETTINGS)


if __name__ == "__main__":
    main()
