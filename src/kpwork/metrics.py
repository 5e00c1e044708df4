"""Keypoint metrics: pixel errors, PCK, PDJ, and COCO OKS average precision (pycocotools).

Arrays: ``pred`` (N, K, 2 or 3) predicted x, y (and score) in pixels; ``true`` (N, K, 2);
``vis`` (N, K) bool, True where the ground truth has a position. Only visible keypoints are
scored by the pixel metrics.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np


def pixel_errors(pred: np.ndarray, true: np.ndarray, vis: np.ndarray) -> np.ndarray:
    """(N, K) Euclidean errors in pixels, NaN where the ground truth is not visible."""
    e = np.linalg.norm(np.asarray(pred)[..., :2] - np.asarray(true)[..., :2], axis=-1)
    return np.where(np.asarray(vis, bool), e, np.nan)


def error_summary(err: np.ndarray) -> dict[str, float]:
    """Mean / median / p95 / max error and the fractions within 5 and 10 px (NaNs ignored)."""
    e = np.asarray(err, float)
    e = e[np.isfinite(e)]
    if e.size == 0:
        raise ValueError("no visible keypoint to score")
    return {
        "err_mean_px": float(e.mean()),
        "err_median_px": float(np.median(e)),
        "err_p95_px": float(np.percentile(e, 95)),
        "err_max_px": float(e.max()),
        "within5": float((e < 5).mean()),
        "within10": float((e < 10).mean()),
        "n_keypoints": int(e.size),
    }


def pck(err: np.ndarray, bbox_wh: np.ndarray, alpha: float = 0.2) -> float:
    """PCK@alpha (seed 002 §3.4.3): error < alpha * max(h, w) of the object's bounding box.

    err : (N, K) with NaN for invisible; bbox_wh : (N, 2) box width and height per image.
    """
    thr = alpha * np.asarray(bbox_wh, float).max(axis=1)[:, None]
    ok = np.isfinite(err)
    return float((err[ok] < np.broadcast_to(thr, err.shape)[ok]).mean())


def pdj(err: np.ndarray, bbox_wh: np.ndarray, frac: float = 0.05) -> float:
    """PDJ@frac (seed 001): error < frac * the bounding box diagonal."""
    thr = frac * np.linalg.norm(np.asarray(bbox_wh, float), axis=1)[:, None]
    ok = np.isfinite(err)
    return float((err[ok] < np.broadcast_to(thr, err.shape)[ok]).mean())


def oks_ap(coco_gt: dict, pred: np.ndarray, image_ids: list[int], sigmas) -> dict[str, float]:
    """COCO keypoint AP, AP50, AP75 with pycocotools and per-keypoint OKS ``sigmas``.

    coco_gt : a COCO keypoints dict (one instance per image, as stage 02 writes);
    pred : (N, K, 3) x, y, score for ``image_ids`` in that order; the instance score is the
    mean keypoint score.
    """
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    sig = np.asarray(sigmas, float)
    K = pred.shape[1]
    if sig.shape != (K,):
        raise ValueError(f"need one OKS sigma per keypoint ({K}), got {sig.shape[0]}")
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO()
        gt.dataset = coco_gt
        gt.createIndex()
        dets = [
            {
                "image_id": int(i),
                "category_id": 1,
                "score": float(p[:, 2].mean()),
                "keypoints": np.column_stack([p[:, :2], np.ones(K)]).ravel().tolist(),
            }
            for i, p in zip(image_ids, pred, strict=True)
        ]
        dt = gt.loadRes(dets)
        ev = COCOeval(gt, dt, "keypoints")
        ev.params.kpt_oks_sigmas = sig
        ev.params.imgIds = [int(i) for i in image_ids]
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return {
        "oks_ap": float(ev.stats[0]),
        "oks_ap50": float(ev.stats[1]),
        "oks_ap75": float(ev.stats[2]),
    }


def keypoint_bias(pred: np.ndarray, true: np.ndarray, vis: np.ndarray) -> np.ndarray:
    """(K, 2) mean residual pred - true (x, y pixels) of each keypoint over the images where it
    is visible (NaN where never): the systematic part of the error, which more data or
    averaging does not remove."""
    d = np.asarray(pred, float)[..., :2] - np.asarray(true, float)
    v = np.asarray(vis, bool)
    n = v.sum(0)
    s = np.where(v[..., None], d, 0.0).sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n[:, None] > 0, s / n[:, None], np.nan)


def keypoint_table(err: np.ndarray, names: list[str], bias: np.ndarray | None = None):
    """Per-keypoint error statistics (pandas DataFrame, one row per keypoint), with the
    mean residual (:func:`keypoint_bias`) when ``bias`` is given."""
    import pandas as pd

    rows = []
    for k, n in enumerate(names):
        e = err[:, k]
        e = e[np.isfinite(e)]
        row = {
            "keypoint": n,
            "n": int(e.size),
            "mean_px": float(e.mean()) if e.size else np.nan,
            "median_px": float(np.median(e)) if e.size else np.nan,
            "p95_px": float(np.percentile(e, 95)) if e.size else np.nan,
            "within5": float((e < 5).mean()) if e.size else np.nan,
        }
        if bias is not None:
            row.update(bias_x_px=float(bias[k, 0]), bias_y_px=float(bias[k, 1]))
        rows.append(row)
    return pd.DataFrame(rows).set_index("keypoint")
