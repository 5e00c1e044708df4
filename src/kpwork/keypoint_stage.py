"""Notebook 04's glue: the training sets of each condition, evaluation against exact truth,
and the figures. A *condition* names where the training images come from:

* ``markers`` - the raw marker images of stage 02;
* ``clean`` - the paired clean renders (an oracle no real experiment has);
* ``telea``, ``ns``, ``learned`` - the marker images inpainted by stage 03.

Training labels are always the seed-000 label files (detected marker centres), as a user would
have them; evaluation is on the *clean* test images against the true projections of the 3D
marker centres, for the keypoints whose marker was found (the others are not visible).
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from . import metrics as km
from .datasets import DatasetError, load_manifest, read_rgb
from .fileio import remake_hint

CONDITIONS = ("markers", "telea", "ns", "learned", "clean")


def image_dir(dataset: Path, inpainted_root: Path, robot: str, condition: str, split: str) -> Path:
    if condition in ("markers", "clean"):
        return Path(dataset) / split / condition
    if condition in ("telea", "ns", "learned"):
        return Path(inpainted_root) / robot / condition / split / "images"
    raise DatasetError(f"unknown training condition {condition!r}; one of {CONDITIONS}")


def check_images(images: Path) -> None:
    """DatasetError naming the stage and make target when the image folder ``images`` does
    not exist; an inpainted dataset's (``<root>/<split>/images``) is checked against its
    manifest (a paired dataset's own folders are checked with it by ``load_manifest``)."""
    images = Path(images)
    root = images.parent.parent
    inpainted = images.name == "images"
    if not images.is_dir():
        stage = "03_inpainting" if inpainted else "02_synthetic_pairs"
        raise DatasetError(f"no images at {images}: {remake_hint(stage, _profile())} makes "
                           "them")
    if inpainted:
        load_manifest(root)  # checks its files


def _profile() -> str | None:
    return os.environ.get("KPWORK_PROFILE")


def load_labelled(dataset: Path, images: Path, split: str, limit: int | None = None):
    """Images of a split with their seed-000 labels.

    Returns ((N, H, W, 3) uint8, (N, K, 2) pixels, (N, K) bool visible). The dataset, and
    the inpainted dataset ``images`` lies in, are checked against their manifests first
    (:func:`kpwork.datasets.check_intact`); DatasetError names a missing folder's stage."""
    man = load_manifest(dataset)
    check_images(images)
    recs = man["images"][split][:limit]
    imgs, uv, vis = [], [], []
    for r in recs:
        n = f"{r['id']:06d}"
        lab = json.loads((Path(dataset) / split / "labels" / f"{n}.json").read_text())
        kp = np.array([k[0] for k in lab["keypoints"]], float)  # (K, 3)
        imgs.append(read_rgb(Path(images) / f"{n}.png"))
        uv.append(kp[:, :2])
        vis.append(kp[:, 2] > 0)
    if not imgs:
        raise DatasetError(f"{dataset}: split {split!r} has no images")
    return np.stack(imgs), np.stack(uv), np.stack(vis)


def load_masks(dataset: Path, split: str, limit: int | None = None) -> np.ndarray:
    """(N, H, W) bool: the inpainting masks of a split's images, in :func:`load_labelled`'s
    order (the same ``limit``)."""
    from .inpaint_stage import read_mask  # imported here: it brings torch (kpwork.inpaint)

    man = load_manifest(dataset)
    out = [read_mask(Path(dataset) / split / "mask" / f"{r['id']:06d}.png") > 0
           for r in man["images"][split][:limit]]
    if not out:
        raise DatasetError(f"{dataset}: split {split!r} has no images")
    return np.stack(out)


def footprint_radius(dataset: Path, split: str = "train") -> np.ndarray:
    """(K,) per keypoint, the largest distance from a label to the edge of its marker's
    inpainting mask (the marker's detected corners scaled by the dataset's ``mask_scale``
    about its centre) over the split: what a hole-mode detector must blank out."""
    man = load_manifest(dataset)
    scale = float(man["identity"]["config"]["mask_scale"])
    K = len(man["keypoint_names"])
    r = np.zeros(K)
    for rec in man["images"][split]:
        for k, m in enumerate(rec["markers"]):
            if m["detected"]:
                c = np.asarray(m["corners_px"], float)
                r[k] = max(r[k], scale * np.linalg.norm(c - np.asarray(m["uv"]), axis=1).max())
    if not (r > 0).all():
        raise DatasetError(f"{dataset}: split {split!r} has a keypoint never detected: {r}")
    return r


def own_vs_clean_error(det, dataset: Path, images: Path, limit: int = 100) -> tuple[float, float]:
    """Mean pixel error of ``det`` against the labels on the first ``limit`` training images
    of its condition (``images``) and on the paired clean renders of the same configurations.
    A gap means the model relies on something the clean robot does not show."""
    errs = []
    for d in (images, Path(dataset) / "train" / "clean"):
        imgs, uv, vis = load_labelled(dataset, d, "train", limit)
        pred = det.predict_all(imgs)
        errs.append(km.error_summary(km.pixel_errors(pred, uv, vis))["err_mean_px"])
    return errs[0], errs[1]


def _halving(rhos) -> tuple:
    """rho from the schedule's largest down to its smallest, halving: (32, 8) -> (32, 16, 8)."""
    hi, lo = max(rhos), min(rhos)
    out = [hi]
    while out[-1] / 2 >= lo * 0.999:
        out.append(out[-1] / 2)
    if out[-1] > lo * 1.001:
        out.append(lo)
    return tuple(out)


def pass_schedules(det) -> dict[str, tuple]:
    """Named (wide, refine) pass schedules of a hole-mode detector for
    :func:`pass_ablation`: each stage alone, the configured passes, and passes halving rho
    over each stage's trained range."""
    c = det.cfg
    out = {"coarse only": ((), ())}
    if det.wide is not None:
        out["coarse + wide"] = (None, ())
        out["coarse + refine"] = ((), None)
    out["configured"] = (None, None)
    dense = (_halving(c.wide_rho_px) if det.wide is not None and c.wide_rho_px else (),
             _halving(c.hole_rho_px))
    if dense != ((tuple(c.wide_rho_px) if det.wide is not None else ()), tuple(c.hole_rho_px)):
        out["halving passes"] = dense
    return out


def pass_ablation(det, imgs: np.ndarray, uv: np.ndarray, vis: np.ndarray, schedules: dict,
                  n_time: int = 50) -> list[dict]:
    """Error and batch-1 time of ``det`` under each (wide, refine) pass schedule of
    ``schedules`` (see :meth:`Detector.with_passes`): which stage buys what."""
    rows = []
    for name, (wide, refine) in schedules.items():
        d = det.with_passes(wide, refine)
        pred = d.predict_all(imgs)
        times = d.frame_ms(imgs, min(n_time, len(imgs)))
        e = km.error_summary(km.pixel_errors(pred, uv, vis))
        rows.append({"schedule": name, "wide_rho_px": str(d.cfg.wide_rho_px if d.wide else ()),
                     "refine_rho_px": str(d.cfg.hole_rho_px), **e,
                     "ms_per_frame": float(np.median(times))})
    return rows


def load_truth(dataset: Path, split: str, limit: int | None = None):
    """Clean images of a split and the truth: (images, uv_true (N, K, 2), visible (N, K),
    robot bounding box (N, 2) w, h, image ids, records)."""
    man = load_manifest(dataset)
    recs = man["images"][split][:limit]
    imgs = np.stack([read_rgb(Path(dataset) / split / "clean" / f"{r['id']:06d}.png")
                     for r in recs])
    uv = np.array([[m["uv_true"] for m in r["markers"]] for r in recs], float)
    vis = np.array([[m["detected"] for m in r["markers"]] for r in recs], bool)
    wh = np.array([r["robot_bbox_xywh"][2:] for r in recs], float)
    return imgs, uv, vis, wh, [r["id"] for r in recs], recs


def truth_coco(dataset: Path, split: str, recs: list[dict]) -> dict:
    """The split's COCO dict with the keypoints replaced by the true projections."""
    coco = json.loads((Path(dataset) / split / "coco.json").read_text())
    by_id = {r["id"]: r for r in recs}
    coco["images"] = [i for i in coco["images"] if i["id"] in by_id]
    coco["annotations"] = [a for a in coco["annotations"] if a["image_id"] in by_id]
    for a in coco["annotations"]:
        kps = []
        for m in by_id[a["image_id"]]["markers"]:
            kps += [m["uv_true"][0], m["uv_true"][1], 2] if m["detected"] else [0, 0, 0]
        a["keypoints"] = kps
    return coco


def evaluate(pred: np.ndarray, uv: np.ndarray, vis: np.ndarray, wh: np.ndarray, coco: dict,
             ids: list[int], sigmas) -> dict[str, float]:
    """All detector metrics of one model on one split."""
    err = km.pixel_errors(pred, uv, vis)
    out = km.error_summary(err)
    out["pck02"] = km.pck(err, wh, 0.2)
    out["pdj005"] = km.pdj(err, wh, 0.05)
    out.update(km.oks_ap(coco, pred, ids, sigmas))
    out["score_visible_mean"] = float(pred[..., 2][vis].mean())
    # the systematic part: the length of each keypoint's mean residual, averaged
    out["bias_px"] = float(np.nanmean(np.linalg.norm(km.keypoint_bias(pred, uv, vis), axis=1)))
    return out


def draw_predictions(img: np.ndarray, pred: np.ndarray, true: np.ndarray, vis: np.ndarray):
    """A copy of ``img`` with true keypoints (green circles) and predictions (red dots)."""
    import cv2

    out = img.copy()
    for p, t, v in zip(pred, true, vis, strict=True):
        if v:
            cv2.circle(out, tuple(int(round(c)) for c in t), 6, (40, 220, 40), 1)
        cv2.circle(out, tuple(int(round(c)) for c in p[:2]), 2, (230, 30, 30), -1)
    return out


def loss_figure(histories: dict[str, list[dict]]):
    """Training loss of each stage (coarse, hole mode's wide stage when a model has one,
    refine) and the validation error of the full detector, per condition."""
    import matplotlib.pyplot as plt
    import pandas as pd

    dfs = {c: pd.DataFrame(h) for c, h in histories.items() if h}  # none: a reused model
    if not dfs:                                                     # saved without history
        dfs = {"(no training history)": pd.DataFrame({"stage": [], "step": [], "loss": []})}
    stages = [s for s in ("coarse", "wide", "refine")
              if any((d.stage == s).any() for d in dfs.values())]
    fig, axes = plt.subplots(1, len(stages) + 1, figsize=(5 * (len(stages) + 1), 3.6),
                             squeeze=False)
    axes = axes[0]
    for c, df in dfs.items():
        for ax, stage in zip(axes[:-1], stages, strict=True):
            d = df[df.stage == stage]
            if len(d):
                ax.plot(d.step, d.loss.rolling(25, min_periods=1).mean(), label=c)
            ax.set_title(f"{stage} training loss (rolling mean)", fontsize=9)
            ax.set_yscale("log")
        if "val_err_px" in df:
            d = df[df.stage == "refine"].dropna(subset=["val_err_px"])
            axes[-1].plot(d.step, d.val_err_px, "o-", label=c)
    axes[-1].set_title("validation error of the full detector (px)", fontsize=9)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_xlabel("step")
    fig.tight_layout()
    return fig


def track_figure(pred: np.ndarray, true: np.ndarray, names: list[str]):
    """Keypoint coordinates along the continuous trajectory: detected (dots) and true (lines)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 3.6))
    t = np.arange(len(true))
    for k, n in enumerate(names):
        for ax, d in zip(axes, (0, 1), strict=True):
            ax.plot(t, true[:, k, d], "-", color=f"C{k}", lw=1, label=f"{n} true")
            ax.plot(t, pred[:, k, d], ".", color=f"C{k}", ms=3)
    axes[0].set_ylabel("u (px)")
    axes[1].set_ylabel("v (px)")
    for ax in axes:
        ax.set_xlabel("frame")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def condition_train_config(tcfg, verdict: bool, frac: float):
    """``tcfg`` for one condition: a condition that only shows a failure (``verdict``) takes
    ``frac`` of every stage's steps (at least one each), the others ``tcfg`` as it is."""
    if not verdict:
        return tcfg
    if not 0 < frac <= 1:
        raise ValueError(f"verdict_step_frac must be in (0, 1], got {frac}")

    def cut(n: int) -> int:
        return max(1, int(round(n * frac))) if n else 0
    return replace(tcfg, coarse_steps=cut(tcfg.coarse_steps), refine_steps=cut(tcfg.refine_steps),
                   wide_steps=cut(tcfg.wide_steps), val_every=max(1, cut(tcfg.val_every)))


def steps_table(histories: dict[tuple[str, str], list[dict]]):
    """DataFrame of the coarse net's validation error (px) against its step, one column per
    (robot, condition): the rows of each history that carry ``val_err_px``."""
    import pandas as pd

    cols = {}
    for (robot, cond), h in histories.items():
        d = pd.DataFrame([r for r in h if r.get("stage") == "coarse" and "val_err_px" in r])
        if len(d):
            cols[f"{robot}/{cond}"] = d.set_index(d.step + 1).val_err_px
    out = pd.DataFrame(cols)
    out.index.name = "steps"
    return out.round(3)
