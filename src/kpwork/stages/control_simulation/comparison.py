"""Seed 000's Tables I and II in notebook 07: the same servo targets driven by the prior
method's detector (labels by calibration and kinematics: the ``clean`` condition of notebook
04) and by the proposed one (markers inpainted away: ``learned``), side by side, with the
paper's figures beside them as context (a real Panda and camera, other features).

A difference is called *inside the spread* when it is no larger than the larger of the two
standard deviations over the targets (Table I) or the repeats (Table II), the ± the paper
prints; the paired column says whether the difference is *systematic* over the same targets
and noise draws (its mean beyond two standard errors of the paired differences).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import control_sim as cs
from ...params import ParamsError

#: the quantities of Tables I and II: (row label, column of a servo study's rows)
QUANTITIES = (
    ("system rise time (s)", "rise_s"),
    ("system settling time (s)", "settling_s"),
    ("end effector rise time (s)", "ee_rise_s"),
    ("end effector settling time (s)", "ee_settling_s"),
    ("overshoot (%)", "overshoot_pct"),
    ("final RMS error (px)", "final_rms_px"),
    ("success rate", "success"),
)

#: seed 000 Table I (20 targets; mean ± sd): column -> (prior method, proposed algorithm)
TABLE_I = {
    "rise_s": ((6.16, 2.10), (5.85, 2.9)),
    "settling_s": ((11.29, 2.42), (8.31, 2.9)),
    "ee_rise_s": ((5.37, 1.66), (5.435, 2.65)),
    "ee_settling_s": ((10.05, 3.48), (7.72, 3.1)),
    "overshoot_pct": ((2.9, 2.73), (3.43, 3.28)),
}
#: seed 000 Table II (five runs, one start and reference; proposed algorithm only)
TABLE_II = {
    "rise_s": (6.82, 0.11),
    "settling_s": (9.12, 0.23),
    "ee_rise_s": (6.82, 0.11),
    "ee_settling_s": (9.0, 0.1),
    "overshoot_pct": (1.096, 0.27),
}

#: the two methods' labels and the suffix of their metrics
METHODS = (("prior (clean)", "prior"), ("proposed (learned)", "proposed"))


def servo_perceptions(P) -> tuple[cs.Perception, cs.Perception]:
    """Notebook 07's servoing perceptions: (proposed, prior). The proposed reads
    ``detector_panda_path`` (notebook 04's ``learned`` condition), the prior
    ``detector_panda_prior_path`` (its ``clean`` condition, seed 000's prior method); every
    other setting is shared, the seed too, so both draw the same camera noise on the same
    move. A missing checkpoint gives projected truth + ``vs_noise_px``. Refuses one
    checkpoint for both (``ParamsError``)."""
    if str(P.detector_panda_prior_path) == str(P.detector_panda_path):
        raise ParamsError(
            f"detector_panda_prior_path {P.detector_panda_prior_path!r} is "
            "detector_panda_path: the prior method needs its own detector (notebook 04's "
            "clean condition, detector_panda_clean.pt)"
        )
    return tuple(
        cs.Perception(
            path,
            P.vs_noise_px,
            P.detector_min_score,
            np.random.default_rng(P.seed + 10),
            P.detector_passes,
            P.camera_noise_dn,
        )
        for path in (P.detector_panda_path, P.detector_panda_prior_path)
    )


def _fmt(mean: float, sd: float) -> str:
    return "—" if not np.isfinite(mean) else f"{mean:.3g} ± {sd:.2g}"


def compare_servo(
    prior: pd.DataFrame, proposed: pd.DataFrame, over: str = "targets"
) -> pd.DataFrame:
    """Prior beside proposed, one row per quantity of :data:`QUANTITIES`.

    prior, proposed : a servo study's rows each (``vs_studies``), row i of both the same move
        (start, reference, noise stream); ``over`` names what the rows are (targets, repeats).

    Returns columns ``{prior,proposed}_{mean,sd,n}`` (over the runs where the quantity is
    finite: settling is NaN for a run that never settled in the 2 % band), ``diff`` (proposed
    mean - prior mean), ``spread`` (the larger sd), ``inside_spread`` (|diff| <= spread),
    ``paired_diff_mean``, ``paired_diff_se`` and ``paired_n`` (over the moves where both are
    finite), ``systematic`` (|paired mean| > 2 se, a se of 0 with a nonzero mean included)
    and ``verdict`` (words). Raises ``ValueError`` when the studies differ in length.
    """
    if len(prior) != len(proposed):
        raise ValueError(
            f"the prior study has {len(prior)} runs, the proposed {len(proposed)}: "
            "Table I pairs the same moves"
        )
    rows = {}
    for label, col in QUANTITIES:
        a = prior[col].to_numpy(dtype=float)
        b = proposed[col].to_numpy(dtype=float)
        fa, fb = a[np.isfinite(a)], b[np.isfinite(b)]
        both = np.isfinite(a) & np.isfinite(b)
        d = b[both] - a[both]
        r = {
            "prior_mean": fa.mean() if fa.size else np.nan,
            "prior_sd": fa.std(ddof=1) if fa.size > 1 else np.nan,
            "prior_n": float(fa.size),
            "proposed_mean": fb.mean() if fb.size else np.nan,
            "proposed_sd": fb.std(ddof=1) if fb.size > 1 else np.nan,
            "proposed_n": float(fb.size),
            "paired_diff_mean": d.mean() if d.size else np.nan,
            "paired_diff_se": d.std(ddof=1) / np.sqrt(d.size) if d.size > 1 else np.nan,
            "paired_n": float(d.size),
        }
        r["diff"] = r["proposed_mean"] - r["prior_mean"]
        sds = [v for v in (r["prior_sd"], r["proposed_sd"]) if np.isfinite(v)]
        r["spread"] = max(sds) if sds else np.nan
        spread = r["spread"] if sds else 0.0  # one run each: any difference lies outside
        r["inside_spread"] = bool(np.isfinite(r["diff"]) and abs(r["diff"]) <= spread + 1e-12)
        se = r["paired_diff_se"]
        m = r["paired_diff_mean"]
        r["systematic"] = bool(
            np.isfinite(m) and abs(m) > 1e-12 and (not np.isfinite(se) or abs(m) > 2 * se)
        )
        if not np.isfinite(r["diff"]):
            r["verdict"] = "not measured"
        elif r["inside_spread"]:
            r["verdict"] = f"inside the spread over {over}" + (
                " (systematic when paired)" if r["systematic"] else ""
            )
        else:
            r["verdict"] = f"outside the spread over {over}" + (
                "" if r["systematic"] else " (not systematic when paired)"
            )
        rows[label] = r
    return pd.DataFrame.from_dict(rows, orient="index")


def table_i(prior: pd.DataFrame, proposed: pd.DataFrame) -> pd.DataFrame:
    """Seed 000 Table I's layout: per quantity, prior and proposed as mean ± sd over the
    targets, the difference and its verdict (:func:`compare_servo`), and the paper's prior
    and proposed figures in columns of their own, marked as context (a real Panda and
    D435i camera, the prior method detecting joint centres: not the same quantity)."""
    c = compare_servo(prior, proposed, "targets")
    out = pd.DataFrame(index=c.index)
    out["prior (clean)"] = [_fmt(m, s) for m, s in zip(c.prior_mean, c.prior_sd, strict=True)]
    out["proposed (learned)"] = [
        _fmt(m, s) for m, s in zip(c.proposed_mean, c.proposed_sd, strict=True)
    ]
    out["proposed − prior"] = [
        "—" if not np.isfinite(d) else f"{d:+.3g} (paired {m:+.3g} ± {2 * s:.2g})"
        for d, m, s in zip(c["diff"], c.paired_diff_mean, c.paired_diff_se, strict=True)
    ]
    out["verdict"] = c.verdict
    cols = dict(QUANTITIES)
    for i, head in enumerate(("seed 000 prior method (context)", "seed 000 proposed (context)")):
        out[head] = [
            _fmt(*TABLE_I[cols[q]][i]) if cols[q] in TABLE_I else "not reported" for q in out.index
        ]
    return out


def table_ii(prior: pd.DataFrame, proposed: pd.DataFrame) -> pd.DataFrame:
    """Seed 000 Table II's layout for both methods: the repeatability runs (one start and
    reference, fresh camera noise each run) as mean ± sd over the repeats, the difference and
    its verdict over the repeats, and the paper's proposed figures (context; the paper ran
    the repeatability test for its proposed method only)."""
    c = compare_servo(prior, proposed, "repeats")
    out = pd.DataFrame(index=c.index)
    out["prior (clean)"] = [_fmt(m, s) for m, s in zip(c.prior_mean, c.prior_sd, strict=True)]
    out["proposed (learned)"] = [
        _fmt(m, s) for m, s in zip(c.proposed_mean, c.proposed_sd, strict=True)
    ]
    out["proposed − prior"] = ["—" if not np.isfinite(d) else f"{d:+.3g}" for d in c["diff"]]
    out["verdict"] = c.verdict
    cols = dict(QUANTITIES)
    out["seed 000 proposed (context)"] = [
        _fmt(*TABLE_II[cols[q]]) if cols[q] in TABLE_II else "not reported" for q in out.index
    ]
    return out


def comparison_metrics(
    prior: pd.DataFrame,
    proposed: pd.DataFrame,
    rep_prior: pd.DataFrame,
    rep_proposed: pd.DataFrame,
) -> dict:
    """The metrics of Tables I and II: per method (suffix ``_prior``, ``_proposed``) the
    success rate, the means over the targets (``vs_rise_s_mean_*``, ``vs_settling_s_mean_*``,
    ``vs_ee_rise_s_mean_*``, ``vs_ee_settling_s_mean_*``, ``vs_overshoot_pct_mean_*``,
    ``vs_final_rms_px_mean_*``, ``vs_settled_2pct_rate_*``) and their sd over the targets
    (``vs_*_targets_std_*``); the repeatability runs' spread as the earlier single-method
    names have it (``vs_rise_s_std_*``, ``vs_settling_s_std_*``, ``vs_overshoot_pct_std_*``,
    ``vs_repeats_settled_*``) and their means (``vs_repeat_*_mean_*``); per quantity the
    difference proposed - prior and whether it lies inside the spread (1/0) and is systematic
    when paired (1/0), over the targets (``vs_*_diff``, ``vs_*_diff_inside_spread``,
    ``vs_*_diff_systematic``) and over the repeats (``vs_repeat_*_diff...``)."""
    out: dict = {
        "vs_targets_compared": float(len(prior)),
        "vs_repeats_compared": float(len(rep_prior)),
    }
    for (_, sfx), df, rep in (
        (METHODS[0], prior, rep_prior),
        (METHODS[1], proposed, rep_proposed),
    ):
        out[f"vs_success_rate_{sfx}"] = float(df.success.mean())
        out[f"vs_settled_2pct_rate_{sfx}"] = float(df.settled_2pct.mean())
        for _, col in QUANTITIES[:-1]:
            out[f"vs_{col}_mean_{sfx}"] = float(df[col].mean())
            out[f"vs_{col}_targets_std_{sfx}"] = float(df[col].std())
            out[f"vs_repeat_{col}_mean_{sfx}"] = float(rep[col].mean())
        out[f"vs_repeat_success_rate_{sfx}"] = float(rep.success.mean())
        out[f"vs_rise_s_std_{sfx}"] = float(rep.rise_s.std())
        out[f"vs_settling_s_std_{sfx}"] = float(rep.settling_s.std())
        out[f"vs_overshoot_pct_std_{sfx}"] = float(rep.overshoot_pct.std())
        out[f"vs_ee_rise_s_std_{sfx}"] = float(rep.ee_rise_s.std())
        out[f"vs_ee_settling_s_std_{sfx}"] = float(rep.ee_settling_s.std())
        out[f"vs_repeats_settled_{sfx}"] = float(rep.settling_s.notna().sum())
    for pre, a, b, over in (
        ("vs", prior, proposed, "targets"),
        ("vs_repeat", rep_prior, rep_proposed, "repeats"),
    ):
        c = compare_servo(a, b, over)
        for label, col in QUANTITIES:
            out[f"{pre}_{col}_diff"] = float(c.loc[label, "diff"])
            out[f"{pre}_{col}_diff_inside_spread"] = float(c.loc[label, "inside_spread"])
            out[f"{pre}_{col}_diff_systematic"] = float(c.loc[label, "systematic"])
    return out
