"""Notebook 05's sections: joint angles from the dataset's image keypoints (the detector or the
labels), the stage's parameter checks, the trajectory and latency tables beside the thesis, and
the metrics."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import kinematics as kin
from ... import pose
from .studies import (  # noqa: F401
    Tracked,
    solve,
    wrap,
)


def image_keypoints_study(
    dataset_dir,
    split: str,
    model_solve: kin.ProjectionModel,
    source: str,
    init_perturb_deg: float,
    rng: np.random.Generator,
    detector_path=None,
    image_kind: str = "clean",
    min_score: float = 0.5,
    max_images: int | None = None,
    passes: str = "checkpoint",
    robot: str | None = None,
) -> pd.DataFrame:
    """Joint errors from keypoints found in a dataset's rendered images.

    ``source="aruco"``: the marker centres the dataset generator detected (manifest ``uv``;
    a marker not found is invisible). ``source="detector"``: ``kpwork.detector``'s
    ``Detector.load(detector_path).predict(image)`` (K, 3) x, y, score on the
    ``<split>/<image_kind>/`` images, with the pass schedule ``passes``
    (``kpwork.detector.load_with_passes``); a score below ``min_score`` hides the keypoint.
    The detector must be one of ``robot``, by default the robot the dataset's manifest names:
    a checkpoint that records another robot is refused (``DetectorError`` naming it). Rows:
    ``image, err_deg_j<i>, n_visible, error`` (refusal message, e.g. too few keypoints).
    """
    from pathlib import Path

    from ...datasets import load_manifest, read_rgb

    root = Path(dataset_dir)
    man = load_manifest(root)
    recs = man["images"][split][:max_images]
    ch = model_solve.chain
    det = None
    if source == "detector":
        from ...detector import load_with_passes  # issue 5: exists once the detector is trained

        if robot is None:
            robot = man.get("identity", {}).get("robot", {}).get("name")
        det = load_with_passes(detector_path, passes, robot=robot)
    elif source != "aruco":
        raise ValueError(f"source must be 'aruco' or 'detector', got {source!r}")
    rows = []
    for rec in recs:
        th = np.asarray(rec["q"], dtype=float)
        if det is None:
            uv = np.array(
                [m["uv"] if m.get("uv") is not None else [np.nan, np.nan] for m in rec["markers"]],
                dtype=float,
            )
        else:
            out = np.asarray(
                det.predict(read_rgb(root / split / image_kind / f"{rec['id']:06d}.png")),
                dtype=float,
            )
            uv = np.where(out[:, 2:3] >= min_score, out[:, :2], np.nan)
        vis = np.all(np.isfinite(uv), axis=1)
        row = {"image": rec["id"], "n_visible": int(vis.sum()), "error": ""}
        init = th + np.radians(init_perturb_deg) * rng.normal(size=ch.dof)
        try:
            e = np.degrees(wrap(solve("lm", uv, vis, model_solve, init).theta - th))
        except pose.PoseError as ex:
            e, row["error"] = np.full(ch.dof, np.nan), str(ex)
        row.update({f"err_deg_j{j + 1}": e[j] for j in range(ch.dof)})
        rows.append(row)
    return pd.DataFrame(rows)


def check_stage_params(P) -> None:
    """Cross-key checks of notebook 05's parameters (the schema checks each key alone)."""
    from ...params import ParamsError

    if not any(np.isclose(P.noise_ladder_px, 1.0)):
        raise ParamsError(
            f"noise_ladder_px {P.noise_ladder_px!r} must contain 1.0: the "
            "headline metrics are at 1 px"
        )
    if not P.filter_cutoff_hz < P.traj_fs_hz / 2:
        raise ParamsError(
            f"filter_cutoff_hz {P.filter_cutoff_hz} must be below half of traj_fs_hz {P.traj_fs_hz}"
        )


#: seed 002 Tables 4.2-4.5, unfiltered MAE per joint (deg), by the number of motors moving
TABLES_4_2_TO_4_5 = {
    1: (2.270, 0.836, 2.405, 5.192),
    2: (3.020, 1.437, 2.411, 4.316),
    3: (4.832, 1.072, 3.276, 5.188),
    4: (4.552, 1.346, 2.353, 4.899),
}


def trajectory_metrics(df_track: pd.DataFrame) -> dict:
    """Notebook 05's trajectory metrics from :func:`tracking_table`: per number m of moving
    joints the mean over joints of the MAE unfiltered and filtered
    (``excavator_traj<m>_mae_deg_*``, no latency) and, when the table has them, as the
    estimates arrive late (``traj_mae_deg_latency_<m>joints``, unfiltered, beside seed 002
    Tables 4.2-4.5, and ``traj_mae_deg_latency_filtered_<m>joints``)."""
    out = {}
    for m in sorted(df_track.moving.unique()):
        rows = df_track[df_track.moving == m].set_index("signal")
        out[f"excavator_traj{m}_mae_deg_unfiltered"] = rows.loc["unfiltered", "mae_deg_mean"]
        out[f"excavator_traj{m}_mae_deg_filtered"] = rows.loc["filtered", "mae_deg_mean"]
        if "unfiltered, late" in rows.index:
            out[f"traj_mae_deg_latency_{m}joints"] = rows.loc["unfiltered, late", "mae_deg_mean"]
            out[f"traj_mae_deg_latency_filtered_{m}joints"] = rows.loc[
                "filtered, late", "mae_deg_mean"
            ]
    return out


def latency_beside_thesis(df_track: pd.DataFrame) -> pd.DataFrame:
    """Per number of moving joints, the late unfiltered MAE per joint beside seed 002's
    (Tables 4.2-4.5), and their means."""
    rows = []
    for m, thesis in TABLES_4_2_TO_4_5.items():
        r = df_track[(df_track.moving == m) & (df_track.signal == "unfiltered, late")]
        if r.empty:
            continue
        n = len(thesis)
        ours = [float(r[f"mae_deg_j{j + 1}"].iloc[0]) for j in range(n)]
        rows.append(
            {
                "moving": m,
                **{f"ours_j{j + 1}": ours[j] for j in range(n)},
                **{f"thesis_j{j + 1}": thesis[j] for j in range(n)},
                "ours_mean": float(np.mean(ours)),
                "thesis_mean": float(np.mean(thesis)),
            }
        )
    return pd.DataFrame(rows)


def stage_metrics(
    checks: dict,
    chains: dict,
    tables: dict,
    ratios: dict,
    calib: dict,
    cmp_tables: dict,
    cold: dict,
    compare_noise_px: float,
    ladder,
    df_track: pd.DataFrame,
    filter_group_delay_s: float,
    coeff_err: float,
    r4: Tracked,
    image_metrics: dict,
) -> dict:
    """Notebook 05's metrics from its studies (keys as ``tests/test_notebooks.py`` and
    ``anchors.yaml`` name them)."""
    metrics = {
        "fk_max_err_m": max(c["fk_max_err_m"] for c in checks.values()),
        "fk_max_rot_err_deg": max(c["fk_max_rot_err_deg"] for c in checks.values()),
        "jacobian_max_rel_err": max(c["jacobian_max_rel_err"] for c in checks.values()),
    }
    for k in chains:
        n, t = chains[k].dof, tables[k].loc["lm"]
        metrics[f"{k}_mae_deg_noise1px"] = t.loc[1.0, "mean"]
        metrics.update(
            {f"{k}_mae_deg_noise1px_j{j + 1}": t.loc[1.0, f"err_deg_j{j + 1}"] for j in range(n)}
        )
        metrics[f"{k}_mae_over_crlb_noise1px"] = ratios[k]
        metrics[f"{k}_mae_deg_noise0px"] = t.loc[0.0, "mean"] if 0.0 in t.index else np.nan
        metrics[f"{k}_mae_deg_noise{ladder[-1]:g}px"] = t.loc[ladder[-1], "mean"]
        metrics[f"{k}_mae_deg_noise1px_calibrated"] = calib[k].loc[("lm", 1.0), "mean"]
        for meth in ("dist3d", "oks", "huber", "trf_limits"):
            metrics[f"{k}_mae_deg_{meth}"] = cmp_tables[k].loc[(meth, compare_noise_px), "mean"]
        metrics[f"{k}_cold_start_fail_rate"] = cold[k]["fail_rate"]
    metrics.update(trajectory_metrics(df_track))
    metrics["filter_delay_s"] = float(np.nanmedian(df_track["delay_s"]))
    metrics["filter_group_delay_s"] = filter_group_delay_s
    metrics["butterworth_coeff_max_abs_err"] = coeff_err
    metrics["solve_ms_median"] = float(np.median(r4.solve_ms))
    metrics["solve_ms_p99"] = float(np.percentile(r4.solve_ms, 99))
    metrics["solve_ms_median_scipy"] = float(np.median(r4.solve_ms_scipy))
    metrics["solve_ms_p99_scipy"] = float(np.percentile(r4.solve_ms_scipy, 99))
    metrics.update(image_metrics)
    return metrics
