"""Notebook 04 (keypoint training): its setup from params, the trainings of every condition,
the evaluation against exact truth, the pass ablation, figures, tables and metrics.

The detector is :mod:`kpwork.detector`, the trainings run as jobs of
:mod:`kpwork.keypoint_train`, the keypoint sets of each condition come from
:mod:`kpwork.datasets` (``load_labelled``, ``load_truth``) and the scores from
:mod:`kpwork.metrics`.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import datasets as ds
from .. import detector as dt
from .. import keypoint_train as kt
from .. import metrics as km
from .. import params
from ..datasets import image_dir, load_labelled, load_truth, truth_coco
from ..fileio import resolve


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


def condition_train_config(tcfg, verdict: bool, frac: float):
    """``tcfg`` for one condition: a condition that only shows a failure (``verdict``) takes
    ``frac`` of every stage's steps (at least one each), the others ``tcfg`` as it is."""
    if not verdict:
        return tcfg
    if not 0 < frac <= 1:
        raise ValueError(f"verdict_step_frac must be in (0, 1], got {frac}")

    def cut(n: int) -> int:
        return max(1, int(round(n * frac))) if n else 0

    return replace(
        tcfg,
        coarse_steps=cut(tcfg.coarse_steps),
        refine_steps=cut(tcfg.refine_steps),
        wide_steps=cut(tcfg.wide_steps),
        val_every=max(1, cut(tcfg.val_every)),
    )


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


def net_kwargs(P) -> dict:
    """Notebook 04's network settings from its params ``P``: the :class:`Job` ``cfg_kw``."""
    hole = P.refine_mode == "hole"
    wide = hole and P.wide_crop_px
    return dict(
        coarse_scale=P.coarse_scale,
        coarse_width=P.coarse_width,
        refine_width=P.refine_width,
        crop_px=P.crop_px,
        hole=hole,
        hole_rho_px=tuple(params.parse_list(P.hole_rho_px, float)),
        refine_scale=P.refine_scale if hole else 1.0,
        refine_head=P.refine_head if hole else "heatmap",
        wide_crop_px=P.wide_crop_px if hole else 0,
        wide_scale=P.wide_scale,
        wide_rho_px=tuple(params.parse_list(P.wide_rho_px, float)) if wide else (),
    )


def train_config(P) -> dt.TrainConfig:
    """Notebook 04's training settings from its params ``P`` (every condition's, before
    :func:`condition_train_config` shortens the verdict conditions)."""
    return dt.TrainConfig(
        coarse_steps=P.coarse_steps,
        refine_steps=P.refine_steps,
        wide_steps=P.wide_steps,
        batch_coarse=P.batch_coarse,
        batch_refine=P.batch_refine,
        lr=P.lr,
        coord_weight=P.coord_weight,
        seed=P.seed,
        val_every=max(1, P.coarse_steps // 10),
        threads=P.train_threads,
        distractors=P.distractors,
        fill_jitter=P.fill_jitter,
        fill_blur_px=P.fill_blur_px,
        fill_sharpen=P.fill_sharpen,
        coarse_coord_weight=P.coarse_coord_weight,
    )


# ====================================================================== the notebook's sections
def conditions(P) -> dict[str, list[str]]:
    """{robot: its training conditions} of notebook 04's params, the Panda first."""
    return {
        "panda": params.parse_list(P.conditions, str),
        "excavator": params.parse_list(P.excavator_conditions, str),
    }


def jobs(P, conds: dict[str, list[str]], data: dict[str, Path]) -> list[kt.Job]:
    """One :class:`kpwork.keypoint_train.Job` per (robot, condition), in that order: the
    condition's training images, its checkpoint ``detector_<robot>_<condition>.pt`` in
    ``model_dir``, the verdict conditions' shortened steps."""
    tcfg, cfg_kw = train_config(P), net_kwargs(P)
    verdict = params.parse_list(P.verdict_conditions, str)
    model_dir, inpainted = resolve(P.model_dir), resolve(P.inpainted_root)
    return [
        kt.Job(
            robot,
            cond,
            str(data[robot]),
            str(image_dir(data[robot], inpainted, robot, cond, "train")),
            str(model_dir / f"detector_{robot}_{cond}.pt"),
            cfg_kw,
            condition_train_config(tcfg, cond in verdict, P.verdict_step_frac),
            P.max_train_images,
            P.max_val_images,
            fill_masks=P.fill_jitter > 0,
            reuse=P.reuse_models,
            time_limit_s=P.time_limit_s,
        )
        for robot, cs in conds.items()
        for cond in cs
    ]


def train_all(job_list: list[kt.Job], workers: int):
    """(models, histories, wall seconds): every job run ``workers`` at a time
    (:func:`kpwork.keypoint_train.run_jobs`), then each checkpoint loaded for its robot;
    both dicts keyed by (robot, condition)."""
    t0 = time.perf_counter()
    results = kt.run_jobs(job_list, workers)
    wall_s = time.perf_counter() - t0
    models = {
        (r["robot"], r["condition"]): dt.Detector.load(r["checkpoint"], robot=r["robot"])
        for r in results
    }
    histories = {(r["robot"], r["condition"]): r["history"] for r in results}
    return models, histories, wall_s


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
    """(table indexed by (robot, condition) with every :func:`evaluate` metric, predictions
    by (robot, condition)): each detector on its robot's clean ``split`` images (``truth``:
    :func:`kpwork.datasets.load_truth` per robot)."""
    import pandas as pd

    rows, preds = [], {}
    for (robot, cond), det in evaluated.items():
        imgs, uv, vis, wh, ids, recs = truth[robot]
        pred = det.predict_all(imgs)
        preds[robot, cond] = pred
        rows.append(
            {
                "robot": robot,
                "condition": cond,
                **evaluate(pred, uv, vis, wh, truth_coco(data[robot], split, recs), ids, sigmas),
            }
        )
    return pd.DataFrame(rows).set_index(["robot", "condition"]), preds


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
    :func:`pass_schedules`, on the validation split with the test split sealed (it chooses
    the ``passes`` param)."""
    rows = []
    with ds.sealed("test"):
        val_truth = load_truth(dataset, "val")
        for cond in conds:
            det = models.get((robot, cond))
            if det is None or not det.cfg.hole:
                continue
            for r in pass_ablation(det, *val_truth[:3], pass_schedules(det)):
                rows.append({"condition": cond, **r})
    return rows


def _suffix(robot: str, cond: str) -> str:
    return cond if robot == "panda" else f"{cond}_{robot}"


def stage_metrics(
    table,
    models: dict,
    gaps,
    train_wall_s: float,
    infer_ms_per_frame: float,
    abl_rows: list[dict],
    e_err: dict,
    t_err: dict,
) -> dict[str, float]:
    """Notebook 04's metrics: each (robot, condition)'s evaluation (suffix the condition, and
    ``_<robot>`` for robots other than the Panda), training time and steps, own-against-clean
    training errors, the pass ablation, the eval and trajectory splits, and
    ``learned_over_clean_err_ratio``."""
    metrics = {}
    for (robot, cond), r in table.iterrows():
        metrics.update({f"{k}_{_suffix(robot, cond)}": float(v) for k, v in r.items()})
    for (robot, cond), det in models.items():
        s = _suffix(robot, cond)
        metrics[f"train_s_{s}"] = det.timing.get("train_s", float("nan"))
        metrics[f"steps_planned_{s}"] = det.meta["steps_planned"]
        metrics[f"steps_done_{s}"] = det.meta["steps_done"]
    for (robot, cond), r in gaps.iterrows():
        s = _suffix(robot, cond)
        metrics[f"train_err_own_px_{s}"] = float(r.train_err_own_images_px)
        metrics[f"train_err_clean_px_{s}"] = float(r.train_err_clean_renders_px)
    metrics["train_s_per_condition"] = float(
        max(d.timing.get("train_s", float("nan")) for d in models.values())
    )
    metrics["train_wall_s"] = train_wall_s  # every training, train_workers at a time
    metrics["infer_ms_per_frame"] = infer_ms_per_frame
    for r in abl_rows:
        key = r["schedule"].replace(" + ", "_").replace(" ", "_")
        metrics[f"passes_val_err_mean_px_{r['condition']}_{key}"] = r["err_mean_px"]
        metrics[f"passes_val_err_median_px_{r['condition']}_{key}"] = r["err_median_px"]
        metrics[f"passes_ms_{r['condition']}_{key}"] = r["ms_per_frame"]
    metrics.update({f"eval20_{k}": v for k, v in e_err.items()})
    metrics.update({f"trajectory_{k}": v for k, v in t_err.items()})
    if "err_mean_px_clean" in metrics and "err_mean_px_learned" in metrics:
        metrics["learned_over_clean_err_ratio"] = (
            metrics["err_mean_px_learned"] / metrics["err_mean_px_clean"]
        )
    return metrics
