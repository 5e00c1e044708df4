"""Notebook 04's summaries: the seeds of each condition as mean and spread, the headline table
(``learned`` against ``clean`` and the ``paired_exemplar`` upper bound, with whether each
difference lies inside the spread of seeds), and the stage's metrics."""

from __future__ import annotations

import math

import numpy as np

from .trainings import condition_label, learned_protocol

SPLIT_SUFFIX = {"test": "", "test_plain": "_plain"}


def _suffix(robot: str, cond: str) -> str:
    return cond if robot == "panda" else f"{cond}_{robot}"


def seed_summary(table):
    """Per (robot, condition) of a :func:`evaluate_all` table (indexed by robot, condition,
    seed): every column's mean over the seeds, ``err_mean_px_std`` (their standard deviation,
    ddof 1; NaN for one seed), ``n_seeds`` and ``err_mean_px_seeds`` (each seed's, as text)."""
    g = table.groupby(level=["robot", "condition"], sort=False)
    out = g.mean()
    out["err_mean_px_std"] = g["err_mean_px"].std(ddof=1)
    out["n_seeds"] = g.size()
    out["err_mean_px_seeds"] = g["err_mean_px"].apply(lambda s: ", ".join(f"{v:.3f}" for v in s))
    return out


def spread_verdict(a: float, a_std: float, b: float, b_std: float) -> str:
    """Whether the difference of two seed means ``a - b`` lies inside the spread of their
    seeds (``|a - b| <= a_std + b_std``): ``"inside the spread"``, ``"outside the spread"``,
    or ``"spread not measured (one seed)"`` when either std is unknown."""
    if not (math.isfinite(a_std) and math.isfinite(b_std)):
        return "spread not measured (one seed)"
    return "inside the spread" if abs(a - b) <= a_std + b_std else "outside the spread"


def headline_table(summaries: dict, heads: list[str], robot: str = "panda", ref: str = "clean"):
    """One row per headline condition of ``robot``: mean ± std over seeds on every split of
    ``summaries`` ({split: :func:`seed_summary`}), the seeds, and the difference to ``ref``
    with :func:`spread_verdict`; each condition labelled with what it stands for."""
    import pandas as pd

    rows = []
    for cond in heads:
        row = {"condition": condition_label(cond)}
        for split, s in summaries.items():
            if (robot, cond) not in s.index:
                continue
            r = s.loc[(robot, cond)]
            sp = SPLIT_SUFFIX[split]
            row["seeds"] = int(r.n_seeds)
            row[f"err_mean_px{sp}"] = r.err_mean_px
            row[f"err_std_px{sp}"] = r.err_mean_px_std
            row[f"per_seed_px{sp}"] = r.err_mean_px_seeds
            if split == "test":
                row["within5"], row["oks_ap"] = r.within5, r.oks_ap
            if cond != ref and (robot, ref) in s.index:
                c = s.loc[(robot, ref)]
                row[f"minus_{ref}_px{sp}"] = r.err_mean_px - c.err_mean_px
                row[f"vs_{ref}{sp}"] = spread_verdict(
                    r.err_mean_px, r.err_mean_px_std, c.err_mean_px, c.err_mean_px_std
                )
        rows.append(row)
    return pd.DataFrame(rows).set_index("condition")


def headline_sentences(summaries: dict, heads: list[str], robot: str = "panda") -> list[str]:
    """One sentence per split and headline condition but ``clean``: its mean ± std over
    seeds against ``clean``'s and whether the difference lies inside the spread of seeds."""
    out = []
    for split, s in summaries.items():
        if (robot, "clean") not in s.index:
            continue
        c = s.loc[(robot, "clean")]
        for cond in heads:
            if cond == "clean" or (robot, cond) not in s.index:
                continue
            r = s.loc[(robot, cond)]
            mine = f"{r.err_mean_px:.3f} ± {r.err_mean_px_std:.3f} px ({int(r.n_seeds)} seeds)"
            ref = f"{c.err_mean_px:.3f} ± {c.err_mean_px_std:.3f} px"
            verdict = spread_verdict(
                r.err_mean_px, r.err_mean_px_std, c.err_mean_px, c.err_mean_px_std
            )
            out.append(f"{split}: {condition_label(cond)} {mine} against clean {ref}: {verdict}")
    return out


def stage_metrics(
    tables: dict,
    models: dict,
    gaps,
    train_wall_s: float,
    infer_ms_per_frame: float,
    abl_rows: list[dict],
    e_err: dict,
    t_err: dict,
    results: list[dict],
    heads: list[str],
) -> dict:
    """Notebook 04's metrics. Per split of ``tables`` ({split: :func:`evaluate_all` table};
    ``_plain`` for ``test_plain``) and (robot, condition) (suffix the condition, and
    ``_<robot>`` for robots other than the Panda): every evaluation metric as the mean over
    seeds, ``err_mean_px_<s>_std`` for the headline conditions, ``err_mean_px_<s>_seed<k>``
    per seed where there are several; training time, steps and images; the audit of clean
    reads; own-against-clean training errors; the pass ablation; the eval and trajectory
    splits; the ratios to ``clean`` of the means (both trained alike) and whether
    ``learned`` and ``clean`` differ inside the spread of seeds."""
    metrics: dict = {"learned_protocol": learned_protocol(results)}
    summaries = {split: seed_summary(t) for split, t in tables.items()}
    for split, s in summaries.items():
        sp = SPLIT_SUFFIX[split]
        for (robot, cond), r in s.iterrows():
            sx = _suffix(robot, cond) + sp
            for k, v in r.items():
                if k not in ("err_mean_px_std", "n_seeds", "err_mean_px_seeds"):
                    metrics[f"{k}_{sx}"] = float(v)
            if robot == "panda" and cond in heads:
                metrics[f"err_mean_px_{sx}_std"] = float(r.err_mean_px_std)
        t = tables[split]
        for (robot, cond, k), r in t.iterrows():
            if int(summaries[split].loc[(robot, cond)].n_seeds) > 1:
                metrics[f"err_mean_px_{_suffix(robot, cond)}{sp}_seed{k}"] = float(r.err_mean_px)
        for a in ("learned", "paired_exemplar"):
            if f"err_mean_px_clean{sp}" in metrics and f"err_mean_px_{a}{sp}" in metrics:
                metrics[f"{a}_over_clean_err_ratio{sp}"] = (
                    metrics[f"err_mean_px_{a}{sp}"] / metrics[f"err_mean_px_clean{sp}"]
                )
        if ("panda", "learned") in s.index and ("panda", "clean") in s.index:
            a, c = s.loc[("panda", "learned")], s.loc[("panda", "clean")]
            metrics[f"learned_vs_clean_spread{sp}"] = spread_verdict(
                a.err_mean_px, a.err_mean_px_std, c.err_mean_px, c.err_mean_px_std
            )
    by_cond: dict[str, list] = {}
    for (robot, cond, _), det in models.items():
        by_cond.setdefault(_suffix(robot, cond), []).append(det)
    for s, dets in by_cond.items():
        metrics[f"train_s_{s}"] = float(np.mean([d.timing.get("train_s", np.nan) for d in dets]))
        metrics[f"steps_planned_{s}"] = dets[0].meta["steps_planned"]
        metrics[f"steps_done_{s}"] = min(d.meta["steps_done"] for d in dets)
        metrics[f"n_train_images_{s}"] = dets[0].meta.get("n_train", np.nan)
        metrics[f"n_seeds_{s}"] = len(dets)
    for r in results:
        s = _suffix(r["robot"], r["condition"])
        key = f"labelled_clean_reads_{s}"
        metrics[key] = metrics.get(key, 0) + int(r["labelled_clean_reads"])
    for (robot, cond), r in gaps.iterrows():
        s = _suffix(robot, cond)
        metrics[f"train_err_own_px_{s}"] = float(r.train_err_own_images_px)
        metrics[f"train_err_clean_px_{s}"] = float(r.train_err_clean_renders_px)
    times = [d.timing.get("train_s", float("nan")) for d in models.values()]
    metrics["train_s_per_condition"] = float(max(times))  # the longest single training
    head = [
        d.timing.get("train_s", np.nan)
        for (robot, cond, _), d in models.items()
        if robot == "panda" and cond in heads
    ]
    if head:  # what one more seed of one headline condition costs, on one worker
        metrics["train_s_headline_mean"] = float(np.mean(head))
    metrics["n_trainings"] = len(models)
    metrics["train_wall_s"] = train_wall_s  # every training, train_workers at a time
    metrics["infer_ms_per_frame"] = infer_ms_per_frame
    for r in abl_rows:
        key = r["schedule"].replace(" + ", "_").replace(" ", "_")
        metrics[f"passes_val_err_mean_px_{r['condition']}_{key}"] = r["err_mean_px"]
        metrics[f"passes_val_err_median_px_{r['condition']}_{key}"] = r["err_median_px"]
        metrics[f"passes_ms_{r['condition']}_{key}"] = r["ms_per_frame"]
    metrics.update({f"eval20_{k}": v for k, v in e_err.items()})
    metrics.update({f"trajectory_{k}": v for k, v in t_err.items()})
    return metrics
