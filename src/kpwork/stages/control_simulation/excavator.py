"""Notebook 07's excavator studies: the joint-error model fitted on held-out stills, the
camera calibration estimated from them, the PID loops of seed 002 and the motor-rate sweep."""

from __future__ import annotations

from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ... import control_sim as cs
from ... import pose
from ...render import PairRenderer
from .loops import (  # noqa: F401
    _FOR,
    Setup,
    _run_tasks,
    _Sim,
    valid_pairs,
)

# ----------------------------------------------------------------------------- excavator


def fit_error_model(
    S: Setup,
    perception: cs.Perception,
    n: int,
    offset_rad: float,
    margin_px: float,
    rng: np.random.Generator,
) -> pose.LinkErrorModel | None:
    """The excavator perception's errors along and across each link, measured on ``n``
    configurations of their own, drawn as the PID moves are (both ends of each); rendered
    when the perception needs images. None for n = 0.
    """
    perception.require_robot("excavator", _FOR["excavator"])
    if n == 0:
        return None
    qs, uv, vis = _still_frames(S, perception, n, offset_rad, margin_px, rng)
    names = S.models_true["excavator"].chain.names
    never = [names[k] for k in np.flatnonzero(np.sum(vis, axis=0) == 0)]
    if never:
        raise ValueError(
            f"the excavator's perception ({perception.why}) found keypoints {never} in none of "
            f"the {len(qs)} error-model frames: it scored every detection of them below its "
            f"min_score {perception.min_score:g} (notebook 07's pid_min_score), so there is "
            "no error model for them. Lower pid_min_score, or train that detector further "
            "(notebook 04)"
        )
    return pose.LinkErrorModel.fit(S.models_true["excavator"], qs, uv, vis)


def _still_frames(
    S: Setup,
    perception: cs.Perception,
    n: int,
    offset_rad: float,
    margin_px: float,
    rng: np.random.Generator,
):
    """``n`` excavator configurations drawn as the PID moves are (both ends of each), and the
    perception's keypoints (n, K, 2) and visibility (n, K) on each, rendered when it needs
    images."""
    pairs = valid_pairs(S, "excavator", (n + 1) // 2, offset_rad, margin_px, rng)
    qs = [q for pair in pairs for q in pair][:n]
    model = S.models_true["excavator"]
    ctx = PairRenderer(S.specs["excavator"]) if perception.needs_image else None
    uv, vis = [], []
    try:
        for q in qs:
            rgb = None
            if ctx is not None:
                ctx.pose(q, markers=False)
                rgb = ctx.render(S.cam_true).rgb
            u, v = perception(rgb, model(q)[0])
            uv.append(u)
            vis.append(v)
    finally:
        if ctx is not None:
            ctx.close()
    return qs, uv, vis


def estimate_calibration(
    S: Setup,
    perception: cs.Perception,
    error_model: pose.LinkErrorModel | None,
    n: int,
    offset_rad: float,
    margin_px: float,
    rng: np.random.Generator,
) -> pd.DataFrame | None:
    """How often a still pose's joint estimate errs beyond one and two of its standard
    deviations (the weighted solve's covariance under ``error_model``), per joint, on ``n``
    configurations of their own drawn as the PID moves are; the solve starts at the truth,
    as a tracking solve starts near it. This is what ``la_resume_z`` reads: at a joint that
    stands at its reference, the fraction beyond z sd is the chance that one judgment
    corrects it away. None without an error model (no covariance to judge by) or n = 0."""
    perception.require_robot("excavator", _FOR["excavator"])
    if error_model is None or n == 0:
        return None
    model, m_cal = S.models_true["excavator"], S.model_cal_excavator
    qs, uvs, viss = _still_frames(S, perception, n, offset_rad, margin_px, rng)
    err, sd = [], []
    for q, uv, vis in zip(qs, uvs, viss, strict=True):
        try:
            sol = pose.track_joint_angles(
                uv,
                vis,
                m_cal,
                q,
                limit_margin_rad=S.pid_cfg.limit_margin_rad,
                sqrt_info=error_model.sqrt_info(m_cal, q),
            )
        except pose.PoseError:
            sol = None
        if sol is not None:
            err.append(sol.theta - q)
            sd.append(np.sqrt(np.diag(sol.cov)))
    if not err:
        return None
    z = np.abs(np.array(err)) / np.array(sd)
    return pd.DataFrame(
        {
            "rms_err_deg": np.degrees(np.sqrt((np.array(err) ** 2).mean(axis=0))),
            "median_sd_deg": np.degrees(np.median(np.array(sd), axis=0)),
            "beyond_1sd": (z > 1).mean(axis=0),
            "beyond_2sd": (z > 2).mean(axis=0),
            "frames": len(err),
        },
        index=list(model.chain.joint_names),
    )


def _pid_task(sim: _Sim, item):
    q0, qr, cfg, variant, perception, render, error_model, metrics_only = item
    S = sim.S
    r = cs.pid_run(
        S.models_true["excavator"],
        S.model_cal_excavator,
        q0,
        qr,
        cfg,
        variant,
        perception,
        sim.renderer("excavator") if render else None,
        S.cam_true,
        error_model,
    )
    return r.metrics if metrics_only else r


def pid_study(
    S: Setup,
    pairs,
    perception: cs.Perception,
    variants,
    render: bool,
    error_model: pose.LinkErrorModel | None = None,
    stream: int = 0,
    workers: int = 1,
) -> tuple[pd.DataFrame, dict, float]:
    """Every pair under every variant; rows, runs keyed (label, i), loop frames per second.

    ``variants``: a list of variants (``"paper"``, ``"smith"``; labelled by themselves, the
    setup's gain unit) or a dict label -> (variant, gain unit or None for the setup's).
    Move i of the k-th label draws its noise from ``perception.for_move((stream, k, i))``;
    ``workers``: processes (the results do not depend on it)."""
    perception.require_robot("excavator", _FOR["excavator"])
    render = render or perception.needs_image
    readings = variants if isinstance(variants, dict) else {v: (v, None) for v in variants}
    labels = list(readings)
    cfgs = {
        lb: replace(S.pid_cfg, gain_unit=u or S.pid_cfg.gain_unit)
        for lb, (_, u) in readings.items()
    }
    keys = [(lb, i) for lb in labels for i in range(len(pairs))]
    items = [
        (
            *pairs[i],
            cfgs[lb],
            readings[lb][0],
            perception.for_move((stream, labels.index(lb), i)),
            render,
            error_model,
            False,
        )
        for lb, i in keys
    ]
    out = _run_tasks(S, _pid_task, items, workers, "PID " + ", ".join(labels))
    runs = dict(zip(keys, out, strict=True))
    rows = [{"variant": v, "target": i, **runs[(v, i)].metrics} for v, i in keys]
    loop_s = sum(r.loop_s for r in out)
    frames = sum(r.frames for r in out)
    return pd.DataFrame(rows), runs, frames / loop_s if render and loop_s > 0 else float("nan")


def plot_pid(runs: dict, i: int, joint: int, title: str):
    """Seed 002 Fig. 5.9: one joint's true angle, the delayed filtered estimate the controller
    saw, and the reference, for every variant."""
    vs = sorted({v for v, _ in runs})
    fig, axes = plt.subplots(1, len(vs), figsize=(6 * len(vs), 3.6), squeeze=False)
    for ax, v in zip(axes[0], vs, strict=True):
        r = runs[(v, i)]
        ax.plot(r.t_s, np.degrees(r.theta[:, joint]), label="true")
        ax.plot(r.t_meas_s, np.degrees(r.meas[:, joint]), ".", ms=3, label="estimate used")
        ax.axhline(np.degrees(r.ref[joint]), color="k", ls="--", lw=0.8, label="reference")
        ax.set(xlabel="t (s)", ylabel=f"theta_{joint + 1} (deg)", title=f"{title}: {v}")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def pid_rate_sweep(
    S: Setup,
    pairs,
    perception: cs.Perception,
    rates,
    variant="paper",
    error_model: pose.LinkErrorModel | None = None,
    stream: int = 0,
    workers: int = 1,
) -> pd.DataFrame:
    """Sensitivity of one variant (or of each of a list, rows tagged ``variant``) to the
    (assumed) motor speed: success rate, end-effector error, tail swing and time to steady
    state for each ``motor_rate_per_pwm`` in ``rates``. No frames are rendered: ``perception``
    must not need images. Move i at rate r under variant v draws its noise from
    ``perception.for_move((stream, r, v, i))``; ``workers``: processes (the results do not
    depend on it)."""
    if perception.needs_image:
        raise ValueError("pid_rate_sweep renders nothing: give it a perception without images")
    if isinstance(variant, dict):  # label -> (variant, gain unit or None)
        readings = variant
    else:
        readings = {v: (v, None) for v in ([variant] if isinstance(variant, str) else variant)}
    variants = list(readings)
    keys = [(a, b) for b in range(len(variants)) for a in range(len(rates))]
    items = []
    for a, b in keys:
        v, unit = readings[variants[b]]
        cfg = replace(
            S.pid_cfg, motor_rate_per_pwm=float(rates[a]), gain_unit=unit or S.pid_cfg.gain_unit
        )
        items += [
            (q0, qr, cfg, v, perception.for_move((stream, a, b, i)), False, error_model, True)
            for i, (q0, qr) in enumerate(pairs)
        ]
    ms = _run_tasks(S, _pid_task, items, workers, "PID motor-rate sweep")
    rows = []
    for k, (a, b) in enumerate(keys):
        df = pd.DataFrame(ms[k * len(pairs) : (k + 1) * len(pairs)])
        rate = float(rates[a])
        rows.append(
            {
                "motor_rate_per_pwm": rate,
                "speed_at_200_deg_s": float(
                    np.degrees(rate * (200.0 - S.pid_cfg.motor_deadband_pwm))
                ),
                "success_rate": df.success.mean(),
                "ee_err_cm": df.ee_err_cm.mean(),
                "tail_swing_deg": df.tail_swing_deg.mean(),
                "time_to_steady_s": df.time_to_steady_s.mean(),
            }
        )
        if not isinstance(variant, str):
            rows[-1]["variant"] = variants[b]
    return pd.DataFrame(rows)
