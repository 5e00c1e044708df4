"""Notebook 07's excavator PID against seed 002 (Tables 5.1, 5.2: the readings of its gains)
and the stage's metrics, assembled from the studies' tables (:mod:`.loops`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import control_sim as cs

#: seed 002's loop under each reading of its gains, and our latency-aware variant: label ->
#: (variant, gain unit; None: the setup's ``pid_gain_unit``)
READINGS = {"paper per degree": ("paper", "deg"), "paper per radian": ("paper", "rad")}


#: seed 002 Table 5.1 (steady-state error per joint, deg: true and measured angle against the
#: reference) and Table 5.2 (end-effector error, success, time to steady state)
TABLE_5_1_GT_DEG = (2.393, 0.716, 4.308, 7.367)
TABLE_5_1_MEAS_DEG = (1.675, 0.674, 1.405, 3.630)
TABLE_5_2 = {"ee_err_cm": 1.78, "success_rate": 0.886, "time_to_steady_s": 6.5}


def pid_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per variant (label): the mean over its moves of the end-effector error, joint error,
    tail swing, time to steady state and of Table 5.1's per-joint errors, and the success rate;
    seed 002's figures in a last row, ``seed 002`` (NaN where the thesis gives none)."""
    g = df.groupby("variant", sort=False)
    cols = ["ee_err_cm", "joint_err_deg_mean", "tail_swing_deg", "time_to_steady_s"]
    cols += sorted(c for c in df.columns if c.startswith(("err_gt_deg_j", "err_meas_deg_j")))
    out = g[cols].mean()
    out["success_rate"] = g["success"].mean()
    out["moves"] = g.size()
    thesis = {
        **TABLE_5_2,
        **{f"err_gt_deg_j{j + 1}": v for j, v in enumerate(TABLE_5_1_GT_DEG)},
        **{f"err_meas_deg_j{j + 1}": v for j, v in enumerate(TABLE_5_1_MEAS_DEG)},
    }
    out.loc["seed 002"] = [thesis.get(c, np.nan) for c in out.columns]
    return out


def reading_verdict(
    summary: pd.DataFrame, labels=("paper per degree", "paper per radian")
) -> pd.DataFrame:
    """How far each reading's figures lie from seed 002's (Tables 5.1, 5.2): per figure the
    absolute difference, and per reading the number of figures on which it is the closer.
    Success and the end-effector error are the thesis's headline figures; Table 5.1's eight
    per-joint errors say where the joints stop."""
    ref = summary.loc["seed 002"]
    figs = [c for c in summary.columns if np.isfinite(ref[c])]
    d = pd.DataFrame({lb: (summary.loc[lb, figs] - ref[figs]).abs() for lb in labels})

    def closer(r):  # a tie (both as far from the thesis) favours neither reading
        if not np.isfinite(r).any():
            return ""
        best = np.flatnonzero(r == np.nanmin(r))
        return labels[best[0]] if len(best) == 1 else "tie"

    d["closer"] = [closer(r) for r in d.values]
    return d


# ----------------------------------------------------------------------------- metrics


def pid_readings(P) -> dict:
    """Notebook 07's PID runs on the held-out moves: the paper's loop under each reading of
    the gains, and the latency-aware variant under ``la_gain_unit``; label -> (variant,
    gain unit)."""
    return {**READINGS, "latency-aware": ("smith", P.la_gain_unit)}


def _reading_metrics(df: pd.DataFrame, label: str, suffix: str) -> dict:
    d = df[df.variant == label]
    out = {
        f"pid_success_rate_{suffix}": d.success.mean(),
        f"pid_ee_err_cm_mean_{suffix}": d.ee_err_cm.mean(),
        f"pid_time_s_mean_{suffix}": d.time_to_steady_s.mean(),
        f"pid_tail_swing_deg_mean_{suffix}": d.tail_swing_deg.mean(),
        f"pid_joint_err_deg_mean_{suffix}": d.joint_err_deg_mean.mean(),
    }
    for j in range(4):
        out[f"pid_ss_err_gt_deg_j{j + 1}_{suffix}"] = d[f"err_gt_deg_j{j + 1}"].mean()
        out[f"pid_ss_err_meas_deg_j{j + 1}_{suffix}"] = d[f"err_meas_deg_j{j + 1}"].mean()
    return out


def pid_metrics(P, df_pid: pd.DataFrame, verdict: pd.DataFrame) -> dict:
    """The excavator PID's metrics from the held-out moves: per reading of the gains
    (``_heldout_per_degree``, ``_heldout_per_radian``), the latency-aware variant
    (``_latency_aware_heldout``), the motor's source, how many of seed 002's figures each
    reading comes closer to, and the earlier names (``pid_success_rate``, ...: the paper's
    loop under ``pid_gain_unit``, and the latency-aware variant)."""
    out = {
        "motor_rate_per_pwm": P.motor_rate_per_pwm,
        "motor_rate_source": P.motor_rate_source,  # a string metric: the named choice
        "motor_rate_source_urdf_velocity": float(P.motor_rate_source == "urdf_velocity"),
        "pid_heldout_moves": float((df_pid.variant == "latency-aware").sum()),
    }
    for label, suffix in (
        ("paper per degree", "heldout_per_degree"),
        ("paper per radian", "heldout_per_radian"),
    ):
        out.update(_reading_metrics(df_pid, label, suffix))
    la = _reading_metrics(df_pid, "latency-aware", "latency_aware_heldout")
    out.update(
        {
            k.replace("_latency_aware_heldout", "") + "_latency_aware_heldout": v
            for k, v in la.items()
        }
    )
    for label, suffix in (("paper per degree", "per_degree"), ("paper per radian", "per_radian")):
        out[f"pid_reading_figures_closer_{suffix}"] = float((verdict.closer == label).sum())
    default = "paper per degree" if P.pid_gain_unit == "deg" else "paper per radian"
    d, s = df_pid[df_pid.variant == default], df_pid[df_pid.variant == "latency-aware"]
    out.update(
        {
            "pid_success_rate": d.success.mean(),
            "pid_success_rate_latency_aware": s.success.mean(),
            "pid_ee_err_cm_mean": d.ee_err_cm.mean(),
            "pid_ee_err_cm_mean_latency_aware": s.ee_err_cm.mean(),
            "pid_joint_err_deg_mean": d.joint_err_deg_mean.mean(),
            "pid_joint_err_deg_mean_latency_aware": s.joint_err_deg_mean.mean(),
            "pid_tail_swing_deg_mean": d.tail_swing_deg.mean(),
            "pid_tail_swing_deg_mean_latency_aware": s.tail_swing_deg.mean(),
            "pid_time_s_mean": d.time_to_steady_s.mean(),
            "pid_time_s_mean_latency_aware": s.time_to_steady_s.mean(),
        }
    )
    return out


def vs_metrics(
    v: pd.DataFrame, g: pd.DataFrame, rls: pd.DataFrame, rep: pd.DataFrame, gain: float
) -> dict:
    """Visual servoing's metrics: the perception's runs ``v``, ground truth ``g``, RLS, the
    repeatability runs ``rep`` and the tuned gain."""
    return {
        "vs_success_rate": v.success.mean(),
        "vs_overshoot_pct_mean": v.overshoot_pct.mean(),
        "vs_rise_s_mean": v.rise_s.mean(),
        "vs_settling_s_mean": v.settling_s.mean(),
        "vs_settling_5pct_s_mean": v.settling_5pct_s.mean(),
        "vs_ee_rise_s_mean": v.ee_rise_s.mean(),
        "vs_ee_settling_s_mean": v.ee_settling_s.mean(),
        "vs_final_rms_px_mean": v.final_rms_px.mean(),
        "vs_success_rate_gt": g.success.mean(),
        "vs_overshoot_pct_mean_gt": g.overshoot_pct.mean(),
        "vs_rise_s_mean_gt": g.rise_s.mean(),
        "vs_settling_s_mean_gt": g.settling_s.mean(),
        "vs_settling_5pct_s_mean_gt": g.settling_5pct_s.mean(),
        "vs_success_rate_rls": rls.success.mean(),
        "vs_rise_s_mean_rls": rls.rise_s.mean(),
        "vs_settling_s_mean_rls": rls.settling_s.mean(),
        "vs_settled_2pct_rate": v.settled_2pct.mean(),
        "vs_settled_2pct_rate_gt": g.settled_2pct.mean(),
        "vs_settling_s_std": rep.settling_s.std(),
        "vs_repeats_settled": rep.settling_s.notna().sum(),
        "vs_rise_s_std": rep.rise_s.std(),
        "vs_overshoot_pct_std": rep.overshoot_pct.std(),
        "vs_gain": gain,
    }


def dock_metrics(df: pd.DataFrame) -> dict:
    """Docking's metrics: the recommended pipeline's runs and the paper's."""
    rec, pap = df[df.pipeline == "recommended"], df[df.pipeline == "paper"]
    return {
        "dock_success_rate_recommended": rec.success.mean(),
        "dock_pos_err_cm_mean": rec.pos_err_cm.mean(),
        "dock_yaw_err_deg_mean": rec.yaw_err_deg.mean(),
        "dock_time_s_mean": rec.time_s.mean(),
        "dock_refused_sd_per_run": rec.refused_sd.mean(),
        "dock_lateral_sd_cm_median": rec.lateral_sd_cm_median.median(),
        "dock_success_rate_paper_pipeline": pap.success.mean(),
        "dock_pos_err_cm_median_paper_pipeline": pap.pos_err_cm.median(),
    }


def perception_metrics(
    P, per_vs: cs.Perception, per_pid: cs.Perception, per_prior: cs.Perception | None = None
) -> dict:
    """Which perception each loop ran on (1: the detector, 0: projected truth + noise);
    ``per_prior``: the prior method's servoing perception (seed 000 Table I), when run."""
    det_vs, det_pid = per_vs.kind == "detector", per_pid.kind == "detector"
    prior = {}
    if per_prior is not None:
        det = per_prior.kind == "detector"
        prior = {
            "perception_vs_prior_detector": float(det),
            "perception_vs_prior_noise_px": 0.0 if det else P.vs_noise_px,
        }
    return {
        **prior,
        "perception_vs_detector": float(det_vs),
        "perception_vs_noise_px": 0.0 if det_vs else P.vs_noise_px,
        "perception_pid_detector": float(det_pid),
        "perception_pid_noise_px": 0.0 if det_pid else P.pid_noise_px,
        "perception_dock_noise_px": P.dock_noise_px,
    }
