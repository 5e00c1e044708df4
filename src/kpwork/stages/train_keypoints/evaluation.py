"""Notebook 04's evaluation: every detector against exact truth on the markerless test
renders, the training-image gaps, per-keypoint tables, seed 000's Fig. 5 and 6 panels, the
failure cases, inference speed and the pass ablation (on validation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import datasets as ds
from ... import detector as dt
from ... import metrics as km
from ...datasets import image_dir, load_labelled, load_truth, truth_coco
from ...fileio import resolve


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
    dense = (
        _halving(c.wide_rho_px) if det.wide is not None and c.wide_rho_px else (),
        _halving(c.hole_rho_px),
    )
    if dense != ((tuple(c.wide_rho_px) if det.wide is not None else ()), tuple(c.hole_rho_px)):
        out["halving passes"] = dense
    return out


def pass_ablation(
    det, imgs: np.ndarray, uv: np.ndarray, vis: np.ndarray, schedules: dict, n_time: int = 50
) -> list[dict]:
    """Error and batch-1 time of ``det`` under each (wide, refine) pass schedule of
    ``schedules`` (see :meth:`Detector.with_passes`): which stage buys what."""
    rows = []
    for name, (wide, refine) in schedules.items():
        d = det.with_passes(wide, refine)
        pred = d.predict_all(imgs)
        times = d.frame_ms(imgs, min(n_time, len(imgs)))
        e = km.error_summary(km.pixel_errors(pred, uv, vis))
        rows.append(
            {
                "schedule": name,
                "wide_rho_px": str(d.cfg.wide_rho_px if d.wide else ()),
                "refine_rho_px": str(d.cfg.hole_rho_px),
                **e,
                "ms_per_frame": float(np.median(times)),
            }
        )
    return rows


def evaluate(
    pred: np.ndarray,
    uv: np.ndarray,
    vis: np.ndarray,
    wh: np.ndarray,
    coco: dict,
    ids: list[int],
    sigmas,
) -> dict[str, float]:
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
    if not dfs:  # saved without history
        dfs = {"(no training history)": pd.DataFrame({"stage": [], "step": [], "loss": []})}
    stages = [
        s for s in ("coarse", "wide", "refine") if any((d.stage == s).any() for d in dfs.values())
    ]
    fig, axes = plt.subplots(
        1, len(stages) + 1, figsize=(5 * (len(stages) + 1), 3.6), squeeze=False
    )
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


def steps_table(histories: dict[tuple, list[dict]]):
    """DataFrame of the coarse net's validation error (px) against its step, one column per
    (robot, condition[, seed index]) key (a seed index 0 left out of the name): the rows of
    each history that carry ``val_err_px``."""
    import pandas as pd

    cols = {}
    for key, h in histories.items():
        d = pd.DataFrame([r for r in h if r.get("stage") == "coarse" and "val_err_px" in r])
        name = "/".join(key[:2]) + (f"/seed{key[2]}" if len(key) > 2 and key[2] else "")
        if len(d):
            cols[name] = d.set_index(d.step + 1).val_err_px
    out = pd.DataFrame(cols)
    out.index.name = "steps"
    return out.round(3)


TABLE_COLUMNS = [
    "err_mean_px",
    "err_median_px",
    "err_p95_px",
    "within5",
    "within10",
    "pck02",
    "pdj005",
    "oks_ap",
    "oks_ap50",
    "oks_ap75",
]


def evaluate_all(evaluated: dict, truth: dict, data: dict[str, Path], sigmas, split="test"):
    """(table indexed by (robot, condition, seed index) with every :func:`evaluate` metric,
    predictions by (robot, condition, seed index)): each detector of ``evaluated`` (keyed
    so) on its robot's clean ``split`` images (``truth``: :func:`kpwork.datasets.load_truth`
    of that split per robot)."""
    import pandas as pd

    rows, preds = [], {}
    for (robot, cond, k), det in evaluated.items():
        imgs, uv, vis, wh, ids, recs = truth[robot]
        pred = det.predict_all(imgs)
        preds[robot, cond, k] = pred
        rows.append(
            {
                "robot": robot,
                "condition": cond,
                "seed": k,
                **evaluate(pred, uv, vis, wh, truth_coco(data[robot], split, recs), ids, sigmas),
            }
        )
    return pd.DataFrame(rows).set_index(["robot", "condition", "seed"]), preds


def training_gaps(evaluated: dict, data: dict[str, Path], inpainted_root):
    """Per (robot, condition), :func:`own_vs_clean_error` on its own training images and on
    the paired clean renders."""
    import pandas as pd

    rows = []
    for (robot, cond), det in evaluated.items():
        e_own, e_cln = own_vs_clean_error(
            det, data[robot], image_dir(data[robot], resolve(inpainted_root), robot, cond, "train")
        )
        rows.append(
            {
                "robot": robot,
                "condition": cond,
                "train_err_own_images_px": e_own,
                "train_err_clean_renders_px": e_cln,
            }
        )
    return pd.DataFrame(rows).set_index(["robot", "condition"])


def keypoint_tables(preds: dict, truth, names: list[str], robot: str, conds: list[str]):
    """Per condition of ``robot``, :func:`kpwork.metrics.keypoint_table` with each keypoint's
    bias, stacked."""
    import pandas as pd

    _, uv, vis, *_ = truth
    return pd.concat(
        {
            c: km.keypoint_table(
                km.pixel_errors(preds[robot, c], uv, vis),
                names,
                km.keypoint_bias(preds[robot, c], uv, vis),
            )
            for c in conds
        },
        names=["condition"],
    )


def best_condition(models: dict, conds: list[str], robot: str = "panda") -> str:
    """``learned`` when it was trained, else the last of ``conds``."""
    return "learned" if (robot, "learned") in models else conds[-1]


def eval_panels(det, dataset: Path, n_show: int):
    """Seed 000's Fig. 5 on the ``eval`` split: (images with truth and predictions drawn,
    titles, the split's error summary)."""
    imgs, uv, vis, _, ids, _ = load_truth(dataset, "eval")
    pred = det.predict_batch(imgs)
    err = km.error_summary(km.pixel_errors(pred, uv, vis))
    shown = [
        draw_predictions(imgs[i], pred[i], uv[i], vis[i]) for i in range(min(n_show, len(imgs)))
    ]
    return shown, [f"eval {i}" for i in ids[: len(shown)]], err


def trajectory(det, dataset: Path, names: list[str]):
    """Seed 000's Fig. 6 on the ``trajectory`` split: (figure, error summary)."""
    imgs, uv, vis, *_ = load_truth(dataset, "trajectory")
    pred = det.predict_batch(imgs)
    return track_figure(pred, uv, names), km.error_summary(km.pixel_errors(pred, uv, vis))


def failure_panels(preds: dict, truth, conds: list[str], robot: str = "panda", n: int = 2):
    """(images, titles): for each condition the ``n`` test images whose worst keypoint error
    is largest."""
    imgs, uv, vis, _, ids, _ = truth
    out, titles = [], []
    for cond in conds:
        err = km.pixel_errors(preds[robot, cond], uv, vis)
        worst = np.argsort(-np.nan_to_num(np.nanmax(err, axis=1), nan=-1))[:n]
        for i in worst:
            out.append(draw_predictions(imgs[i], preds[robot, cond][i], uv[i], vis[i]))
            titles.append(f"{cond}: image {ids[i]}, worst {np.nanmax(err[i]):.1f} px")
    return out, titles


def infer_ms(det, imgs: np.ndarray, n: int) -> tuple[float, np.ndarray]:
    """(median ms per batch-1 frame, after the first when there are several; every frame's
    ms) of ``det`` over ``n`` frames."""
    times = det.frame_ms(imgs, n)
    return float(np.median(times[1:] if len(times) > 1 else times)), times


ABLATION_COLUMNS = [
    "wide_rho_px",
    "refine_rho_px",
    "err_mean_px",
    "err_median_px",
    "err_p95_px",
    "within5",
    "within10",
    "ms_per_frame",
]


def passes_study(
    models: dict, dataset: Path, conds=("learned", "clean"), robot: str = "panda"
) -> list[dict]:
    """:func:`pass_ablation` of each hole-mode model of ``conds`` under
    :func:`pass_schedules`, on the validation split with the test splits sealed (it chooses
    the ``passes`` param); a coarse-only training (``refine_robots``) has none."""
    rows = []
    with ds.sealed("test", "test_plain"):
        val_truth = load_truth(dataset, "val")
        for cond in conds:
            det = models.get((robot, cond))
            if det is None or not det.cfg.hole or dt.coarse_only_trained(det):
                continue  # a coarse-only training has no context pass to ablate
            for r in pass_ablation(det, *val_truth[:3], pass_schedules(det)):
                rows.append({"condition": cond, **r})
    return rows
