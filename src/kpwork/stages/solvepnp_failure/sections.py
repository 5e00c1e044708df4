"""Notebook 06's sections: the estimates each section makes (in the notebook's order of
random draws), its verdict sentences, the summary table and the metrics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ... import docking as dk
from ... import report
from ...params import Params
from .pattern import FIG2_ITEMS, cause_set_name, fig2_cause_sets
from .studies import (
    Setup,
    conditioning_study,
    coplanarity_study,
    efficiency_at_locations,
    flip_monte_carlo,
    solver_cameras,
    table,
    twin_table,
)

READING_METHODS = ["iterative", "epnp", "p3p", "sqpnp", "colmap"]
CORNER_METHODS = ["epnp", "sqpnp", "colmap", "recommended"]
RAISE_METHODS = ["iterative", "iterative_guess", "epnp", "sqpnp", "recommended"]
SOLVER_METHODS = ["epnp", "recommended"]
EFFICIENCY_METHODS = ["recommended", "sqpnp", "epnp", "iterative", "colmap"]
REMEDY_COLUMNS = [
    "case",
    "method",
    "lateral_rmse_cm",
    "lateral_bias_cm",
    "range_rmse_cm",
    "yaw_rmse_deg",
    "flip_rate",
    "fail_rate",
]


def box_check(S: Setup, shots: list) -> pd.DataFrame:
    """Per location, the largest distance (px) between a shot's detected boxes and the boxes
    of the board's projected 3D corners."""
    return (
        pd.DataFrame(
            [
                dict(
                    location=s.location,
                    max_box_diff_px=np.abs(
                        dk.projected_boxes(S.camera, s.T_cam_board, S.raised) - s.boxes
                    ).max(),
                )
                for s in shots
            ]
        )
        .groupby("location", sort=False)
        .max()
    )


def _estimate(
    S: Setup, views, methods, rng, noise_px=0.0, draws=1, board=None, camera=None, **kw
) -> pd.DataFrame:
    return dk.estimate_views(
        views,
        methods,
        camera or S.camera,
        board or S.raised,
        S.T_base_cam,
        noise_px,
        draws,
        rng,
        **kw,
    )


def exact_readings(S: Setup, exact, rng) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(estimates from the exact box corners with tvec read as the position, the table of
    both readings): section 2."""
    read_tvec = _estimate(S, exact, READING_METHODS, rng, reading="tvec")
    read_cam = _estimate(S, exact, READING_METHODS, rng, reading="camera")
    return read_tvec, table({"tvec as position": read_tvec, "-R^T t": read_cam})


def reading_verdict(read_tvec: pd.DataFrame, t_read: pd.DataFrame) -> tuple[str, pd.DataFrame]:
    """(verdict, per-location table of EPnP's tvec reading)."""
    by_loc = table({"tvec as position": read_tvec[read_tvec.method == "epnp"]}, ["location"])
    a, b = t_read.groupby("case").lateral_rmse_cm.median()[["tvec as position", "-R^T t"]]
    return (
        f"Verdict: reading tvec as the robot's position gives {a:.1f} cm lateral RMSE from "
        f"perfect points (per location {by_loc.lateral_mae_cm.min():.0f}-"
        f"{by_loc.lateral_mae_cm.max():.0f} cm, bias {by_loc.lateral_bias_cm.mean():+.0f} cm); "
        f"-R^T t gives {b:.2g} cm. This alone reproduces the systematic 10-50 cm lateral "
        "error."
    ), by_loc


def corner_tables(S: Setup, exact, box_views, corner_views, rng) -> pd.DataFrame:
    """Section 3: the true 6 box corners, the boxes' corners and the true 12 corners."""
    return table(
        {
            "true 6 corners": _estimate(S, exact, CORNER_METHODS, rng),
            "box corners (masks)": _estimate(S, box_views, CORNER_METHODS, rng),
            "true 12 corners": _estimate(S, corner_views, CORNER_METHODS, rng),
        }
    )


def box_verdict(S: Setup, box_views, t_box: pd.DataFrame, rng) -> tuple[str, pd.DataFrame]:
    """(verdict, per-location table of EPnP on the box corners)."""
    by_loc = table({"box corners, epnp": _estimate(S, box_views, ["epnp"], rng)}, ["location"])
    rmse = t_box[t_box.case == "box corners (masks)"].lateral_rmse_cm.median()
    return (
        f"Verdict: box corners alone bias the lateral estimate by "
        f"{by_loc.lateral_bias_cm.abs().min():.1f}-{by_loc.lateral_bias_cm.abs().max():.1f} "
        f"cm per location (RMSE {rmse:.1f} cm): real, but an order of magnitude below seed "
        "004's error."
    ), by_loc


def raise_study(S: Setup, P: Params, rng) -> pd.DataFrame:
    """Section 4: :func:`coplanarity_study` over ``raise_ladder_m``."""
    return coplanarity_study(
        S,
        list(P.raise_ladder_m),
        ["box", "corners"],
        RAISE_METHODS,
        P.detector_noise_px,
        P.study_draws,
        rng,
    )


@dataclass
class RaiseVerdict:
    flat: float  # ITERATIVE's largest flip rate from its homography start (coplanar points)
    dlt: pd.Series  # its flip rates from its DLT start (a raised logo)
    others: float  # the largest flip rate of every other method
    text: str


def raise_verdict(t_raise: pd.DataFrame) -> RaiseVerdict:
    it = t_raise[t_raise.method == "iterative"]
    flat, dlt = (
        it[it.iterative_init == "homography"].flip_rate.max(),
        it[it.iterative_init == "dlt"].flip_rate,
    )
    others = t_raise[
        t_raise.method.isin(["epnp", "sqpnp", "recommended", "iterative_guess"])
    ].flip_rate.max()
    text = (
        f"Verdict: with coplanar points (homography start) ITERATIVE flips at most "
        f"{flat:.0%}; once a logo is raised (DLT start) it flips {dlt.min():.0%}-"
        f"{dlt.max():.0%} of poses. EPnP, SQPnP, the recommended estimator and ITERATIVE "
        f"started at a good guess flip at most {others:.0%}. The raise caused the sign "
        "flips."
    )
    return RaiseVerdict(flat, dlt, others, text)


def ippe_verdict(S: Setup, t_ippe: pd.DataFrame) -> str:
    twins = twin_table(S, ["corners"])
    worst = t_ippe.loc[t_ippe.wrong_branch_rate.idxmax()]
    return (
        f"Verdict: the point-reflected twin of a coplanar pose reprojects with "
        f"{twins.iloc[0, 2:].max():.1e} px error (as the truth), a raised logo's twin with "
        f"{twins.iloc[1, 2:].min():.2g}-{twins.iloc[1, 2:].max():.2g} px, comparable with "
        "detector noise: ITERATIVE's flips are such twins behind the camera, which a "
        "cheirality check rejects. The planar two-fold ambiguity picks the wrong branch in up "
        f"to {worst.wrong_branch_rate:.0%} of coplanar solves ({worst.location}, "
        f"{worst.noise_px:g} px)."
    )


def conditioning(S: Setup, P: Params, rng) -> pd.DataFrame:
    """Section 5: :func:`conditioning_study` of the recommended estimator on the 12 corners."""
    return conditioning_study(
        S,
        list(P.distance_ladder_m),
        list(P.noise_ladder_px),
        list(P.scale_ladder),
        "corners",
        "recommended",
        P.study_draws,
        rng,
    )


def conditioning_figure(t_cond: pd.DataFrame):
    """Lateral RMSE and bound against distance at the largest noise per target scale, and the
    efficiency (RMSE / bound) against noise."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for sc, g in t_cond[t_cond.noise_px == t_cond.noise_px.max()].groupby("scale"):
        axes[0].plot(g.distance_m, g.lateral_rmse_cm, "o-", label=f"RMSE, target x{sc:g}")
        axes[0].plot(g.distance_m, g.lateral_crlb_cm, "k--", lw=0.8)
    axes[0].set(
        xlabel="distance (m)",
        ylabel="lateral error (cm)",
        yscale="log",
        title=f"{t_cond.noise_px.max():g} px noise; dashed: Cramér–Rao",
    )
    axes[0].legend(fontsize=8)
    report.line_plot(
        t_cond,
        "noise_px",
        ["lateral_rmse_over_crlb"],
        "pixel noise (px)",
        "lateral RMSE / bound",
        "efficiency of the recommended estimator",
        ax=axes[1],
    )
    return fig


def conditioning_verdict(t_cond: pd.DataFrame) -> tuple[str, pd.Series]:
    """(verdict, the row of the largest lateral RMSE at seed 004's target size)."""
    t1 = t_cond[(t_cond.scale == 1.0)]
    worst = t1.loc[t1.lateral_rmse_cm.idxmax()]
    near = t1[t1.distance_m == t1.distance_m.min()]
    halved = t_cond[
        (t_cond.scale == t_cond.scale.min())
        & (t_cond.distance_m == worst.distance_m)
        & (t_cond.noise_px == worst.noise_px)
    ]
    return (
        f"Verdict: at seed 004's target size the lateral bound grows from "
        f"{near.lateral_crlb_cm.min():.2g} cm ({near.distance_m.iloc[0]:g} m, "
        f"{near.noise_px.min():g} px) to {worst.lateral_crlb_cm:.2g} cm "
        f"({worst.distance_m:g} m, {worst.noise_px:g} px): the yaw uncertainty of a small "
        f"target times the range. A target x{t_cond.scale.min():g} there: "
        f"{halved.lateral_crlb_cm.iloc[0]:.2g} cm. Zero-mean noise scatters the estimates; "
        "it shifts a whole cluster only where the detector's error repeats from image to "
        "image."
    ), worst


def intrinsics_table(S: Setup, P: Params, box_views, rng) -> pd.DataFrame:
    """Section 6: the box corners solved with each solver camera (:func:`solver_cameras`)."""
    cams = solver_cameras(S, P)
    return table(
        {
            name: _estimate(S, box_views, SOLVER_METHODS, rng, camera=cam)
            for name, cam in cams.items()
        }
    )


def order_table(S: Setup, box_views, rng) -> pd.DataFrame:
    """Section 6: the box corners with the logos in their order, by confidence, swapped."""
    return table(
        {
            f"boxes: {p}": _estimate(S, box_views, SOLVER_METHODS, rng, permute=p)
            for p in ["none", "confidence", "swap_upper"]
        }
    )


def intrinsics_verdict(t_intr: pd.DataFrame, t_order: pd.DataFrame) -> str:
    ref = t_intr[t_intr.case == "true intrinsics"].lateral_rmse_cm.max()
    worst = t_intr.loc[t_intr.lateral_rmse_cm.idxmax()]
    bad = t_order[t_order.case != "boxes: none"]
    return (
        f"Verdict: with the true intrinsics the box corners give {ref:.1f} cm lateral RMSE; "
        f"the intrinsics errors give at most {worst.lateral_rmse_cm:.1f} cm ({worst.case}, "
        f"{worst.method}). A wrong logo order gives {bad.lateral_rmse_cm.min():.0f}-"
        f"{bad.lateral_rmse_cm.max():.0f} cm, with range errors of "
        f"{bad.range_rmse_cm.min():.0f}-{bad.range_rmse_cm.max():.0f} cm and yaw errors of "
        f"{bad.yaw_rmse_deg.min():.0f}-{bad.yaw_rmse_deg.max():.0f} deg: it would have "
        "spoiled z as well, which seed 004 found right."
    )


def _median(t: pd.DataFrame, case: str) -> float:
    return t[t.case == case].lateral_rmse_cm.median()


def verdict_table(
    t_read: pd.DataFrame, t_box: pd.DataFrame, rv: RaiseVerdict, worst: pd.Series
) -> pd.DataFrame:
    """One row per symptom of seed 004: its cause, the error it makes and what remains once
    it is fixed."""
    return pd.DataFrame(
        [
            dict(
                symptom="lateral x off by 10-50 cm, all estimates on one side",
                cause="tvec read as the robot position",
                measured_cm=_median(t_read, "tvec as position"),
                remaining_when_fixed_cm=_median(t_read, "-R^T t"),
            ),
            dict(
                symptom="lateral bias of a few cm",
                cause="box corners are not projected 3D corners",
                measured_cm=_median(t_box, "box corners (masks)"),
                remaining_when_fixed_cm=_median(t_box, "true 12 corners"),
            ),
            dict(
                symptom="ITERATIVE flips all three signs",
                cause="raised logo -> DLT start -> twin behind the camera",
                measured_cm=np.nan,
                remaining_when_fixed_cm=np.nan,
                flip_rate=rv.dlt.max(),
                flip_rate_when_fixed=rv.others,
            ),
            dict(
                symptom="scatter growing with distance",
                cause="pixel noise on a small target",
                measured_cm=worst.lateral_rmse_cm,
                remaining_when_fixed_cm=worst.lateral_crlb_cm,
            ),
        ]
    )


REMEDY_CORNERS = "+ 12 true corners (keypoints), recommended"


def remedies(
    S: Setup, P: Params, shots_coplanar: list, box_views, corner_views, rng
) -> pd.DataFrame:
    """Section 7: seed 004's pipeline, then one fix at a time, on noisy detections
    (``draws_per_image`` draws of ``detector_noise_px``)."""
    corner_views_c = dk.views_from_shots(shots_coplanar, "corners", S.camera, S.coplanar)
    box_views_c = dk.views_from_shots(shots_coplanar, "box", S.camera, S.coplanar)
    noise, n = P.detector_noise_px, P.draws_per_image

    def est(views, method, board=None, **kw):
        return _estimate(S, views, [method], rng, noise, n, board=board, **kw)

    return table(
        {
            "seed 004: EPnP, boxes, tvec": est(box_views, "epnp", reading="tvec"),
            "seed 004: ITERATIVE, boxes, tvec": est(box_views, "iterative", reading="tvec"),
            "+ read -R^T t (ITERATIVE)": est(box_views, "iterative"),
            "+ read -R^T t (EPnP)": est(box_views, "epnp"),
            "+ recommended estimator (boxes)": est(box_views, "recommended"),
            "+ coplanar board, ITERATIVE (boxes)": est(box_views_c, "iterative", S.coplanar),
            REMEDY_CORNERS: est(corner_views, "recommended"),
            "+ 12 corners, coplanar board, recommended": est(
                corner_views_c, "recommended", S.coplanar
            ),
        },
        ["method"],
    )


def monte_carlo(S: Setup, P: Params, rng) -> pd.DataFrame:
    """:func:`flip_monte_carlo` of ITERATIVE and the recommended estimator, boxes then
    corners."""
    noise = (P.mc_noise_min_px, P.mc_noise_max_px)
    return pd.concat(
        [
            flip_monte_carlo(
                S,
                P.rec_target,
                kind,
                ["iterative", "recommended"],
                P.mc_trials,
                noise,
                (P.mc_range_min_m, P.mc_range_max_m),
                P.mc_lateral_frac,
                P.mc_yaw_jitter_deg,
                rng,
            )
            for kind in ["box", "corners"]
        ]
    )


def efficiency(S: Setup, P: Params, rng) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(every method's efficiency at the six locations, the recommended estimator's straight
    ahead at 0.5 and 1.5 m), both at 1 px."""
    eff = efficiency_at_locations(
        S, P.rec_target, P.rec_points, EFFICIENCY_METHODS, 1.0, P.crlb_trials, rng
    )
    frontal = [(f"{d:g} m", dk.T_world_base(0.0, d, 0.0)) for d in (0.5, 1.5)]
    at_range = efficiency_at_locations(
        S, P.rec_target, P.rec_points, ["recommended"], 1.0, P.crlb_trials, rng, poses=frontal
    )
    return eff, at_range


def fig2_sentence(fig2_rates: pd.DataFrame, fig2_best: str, min_rate: float) -> str:
    """The verdict of section 7's sweep: what section 2's pipeline alone reproduces, the
    smallest set of causes that reproduces the most, and what stays unexplained."""
    rates = fig2_rates.set_index("causes")
    best, none = rates.loc[fig2_best], rates.loc["none"]
    held = [i for i in FIG2_ITEMS if best[i] >= min_rate]
    missed = [i for i in FIG2_ITEMS if i not in held]
    return (
        f"Verdict: section 2's pipeline alone reproduces {int(none.items_reproduced)} of "
        f"{len(FIG2_ITEMS)} items; the smallest set of causes that reproduces the most is "
        f"'{fig2_best}': {len(held)} of {len(FIG2_ITEMS)} "
        f"({', '.join(f'{i} {best[i]:.0%}' for i in held)}). Unexplained: "
        + (
            ", ".join(
                f"{i} (best {fig2_rates[i].max():.0%} of draws, by "
                f"'{fig2_rates.loc[fig2_rates[i].idxmax(), 'causes']}')"
                for i in missed
            )
            or "none"
        )
    )


def stage_metrics(
    repro: dict,
    t_read,
    t_box,
    rv: RaiseVerdict,
    mc,
    eff,
    at_range,
    remedy,
    fig2_rates,
    fig2_best: str,
    min_rate: float,
) -> dict[str, float]:
    """Notebook 06's metrics: section 2's reproduction, one figure per cause, the
    recommended estimator's flips, failures and efficiency, the remedies, and section 7's
    pattern (the best set of causes by its index in :func:`fig2_cause_sets`)."""
    rec = mc[mc.method == "recommended"]
    rec_eff = eff[eff.method == "recommended"]
    corners = remedy[remedy.case == REMEDY_CORNERS]
    rates = fig2_rates.set_index("causes")
    best, none = rates.loc[fig2_best], rates.loc["none"]
    return {
        **repro,
        "repro_lateral_err_cm_exact_points_tvec": _median(t_read, "tvec as position"),
        "lateral_rmse_cm_exact_points_camera_reading": _median(t_read, "-R^T t"),
        "box_corner_lateral_rmse_cm": _median(t_box, "box corners (masks)"),
        "iterative_flip_rate_raised_dlt": float(rv.dlt.max()),
        "iterative_flip_rate_coplanar": float(rv.flat),
        "recommended_flip_rate": float(rec.flipped.mean()),
        "recommended_fail_rate": float(rec.failed.mean()),
        "recommended_mc_trials": float(rec.trial.nunique() * rec.points.nunique()),
        "iterative_flip_rate_mc": float(mc[mc.method == "iterative"].flipped.mean()),
        "recommended_lateral_rmse_over_crlb": float(rec_eff.lateral_rmse_over_crlb.max()),
        "recommended_lateral_rmse_over_crlb_mean": float(rec_eff.lateral_rmse_over_crlb.mean()),
        "recommended_lateral_rmse_cm_1px_0p5m": float(at_range.lateral_rmse_cm.iloc[0]),
        "recommended_lateral_rmse_cm_1px_1p5m": float(at_range.lateral_rmse_cm.iloc[1]),
        "remedy_lateral_rmse_cm_corners_recommended": float(corners.lateral_rmse_cm.iloc[0]),
        "remedy_flip_rate_corners_recommended": float(corners.flip_rate.iloc[0]),
        "fig2_items_total": float(len(FIG2_ITEMS)),
        "fig2_items_reproduced": float(best.items_reproduced),
        "fig2_items_reproduced_no_cause": float(none.items_reproduced),
        "fig2_best_causes_index": float(
            [cause_set_name(c) for c in fig2_cause_sets()].index(fig2_best)
        ),
        **{f"fig2_item_{i}": float(best[i] >= min_rate) for i in FIG2_ITEMS},
        **{f"fig2_rate_{i}": float(best[i]) for i in FIG2_ITEMS},
    }
