"""Notebook 04's trainings: the conditions, seeds and settings from params, one
:class:`kpwork.keypoint_train.Job` per (robot, condition, seed), the check that the headline
conditions were trained alike, and the trainings themselves."""

from __future__ import annotations

import time
from dataclasses import asdict, replace
from pathlib import Path

from ... import datasets as ds
from ... import detector as dt
from ... import keypoint_train as kt
from ... import params
from ...datasets import image_dir
from ...fileio import resolve

# the condition whose training images need paired clean photos at the labelled poses: an
# upper bound no real rig has, named so in every table
UPPER_BOUND = {"paired_exemplar": "upper bound, no real rig"}
ORACLE = {"clean": "oracle, the prior method"}


def condition_label(cond: str) -> str:
    """``cond`` with what it stands for when it is not a method a real rig can run."""
    note = UPPER_BOUND.get(cond) or ORACLE.get(cond)
    return f"{cond} ({note})" if note else cond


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


def coarse_only_config(tcfg):
    """``tcfg`` without its context stages (refine and wide steps 0): a detector that is only
    read with passes ``coarse_only`` (:func:`kpwork.detector.apply_passes` refuses others)."""
    return replace(tcfg, refine_steps=0, wide_steps=0)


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
        hole_rho_px=P.hole_rho_px,
        refine_scale=P.refine_scale if hole else 1.0,
        refine_head=P.refine_head if hole else "heatmap",
        wide_crop_px=P.wide_crop_px if hole else 0,
        wide_scale=P.wide_scale,
        wide_rho_px=P.wide_rho_px if wide else (),
    )


def train_config(P) -> dt.TrainConfig:
    """Notebook 04's training settings from its params ``P`` (every condition's, before
    :func:`condition_train_config` shortens the verdict conditions)."""
    return params.build(dt.TrainConfig, P, val_every=max(1, P.coarse_steps // 10))


# ====================================================================== conditions and seeds
def conditions(P) -> dict[str, list[str]]:
    """{robot: its training conditions} of notebook 04's params, the Panda first."""
    return {
        "panda": list(P.conditions),
        "excavator": list(P.excavator_conditions),
    }


def headline(P) -> list[str]:
    """The Panda conditions trained ``headline_seeds`` times (ValueError when one is also a
    verdict condition, which trains fewer steps: the headline is compared alike)."""
    heads = list(P.headline_conditions)
    short = set(heads) & set(P.verdict_conditions)
    if short:
        raise ValueError(
            f"headline_conditions {sorted(short)} are also verdict_conditions (fewer steps): "
            "the headline conditions must be trained alike"
        )
    return heads


def n_seeds(P, robot: str, cond: str) -> int:
    """How many trainings (seeds ``seed``, ``seed + 1``, ...) the (robot, condition) gets:
    ``headline_seeds`` for a Panda headline condition, one otherwise."""
    return P.headline_seeds if robot == "panda" and cond in headline(P) else 1


def checkpoint_path(model_dir: Path, robot: str, cond: str, k: int) -> Path:
    """Seed index 0 keeps ``detector_<robot>_<condition>.pt`` (notebooks 05 and 07 read
    it); the others are ``detector_<robot>_<condition>_seed<k>.pt``."""
    tail = "" if k == 0 else f"_seed{k}"
    return Path(model_dir) / f"detector_{robot}_{cond}{tail}.pt"


def refine_robots(P) -> list[str]:
    """The robots whose detectors train their context stages (``refine_robots``): the others
    train the coarse net alone. ValueError when ``passes`` would read an untrained stage."""
    robots = list(P.refine_robots)
    unknown = set(robots) - {"panda", "excavator"}
    if unknown:
        raise ValueError(f"refine_robots: unknown robots {sorted(unknown)}")
    if P.passes != "coarse_only":
        missing = [r for r in conditions(P) if r not in robots and conditions(P)[r]]
        if missing:
            raise ValueError(
                f"passes {P.passes!r} runs the context stages, but refine_robots "
                f"({P.refine_robots!r}) leaves {missing} without them: add them or use "
                "passes coarse_only"
            )
    return robots


def available(P, conds: dict[str, list[str]], data: dict[str, Path]):
    """(conditions whose training and validation images exist, notes on those left out).
    With ``missing_data: skip`` a condition the data lacks is left out with a note; with
    ``fail`` the first missing folder raises DatasetError naming the stage that makes it."""
    inpainted = resolve(P.inpainted_root)
    out, notes = {}, []
    for robot, cs in conds.items():
        out[robot] = []
        for cond in cs:
            try:
                for split in ("train", "val"):
                    ds.check_images(image_dir(data[robot], inpainted, robot, cond, split))
            except ds.DatasetError as e:
                if P.missing_data != "skip":
                    raise
                notes.append(f"{robot}/{cond} left out (missing_data: skip): {e}")
                continue
            out[robot].append(cond)
    return out, notes


def eval_splits(P, data: dict[str, Path]):
    """(the evaluation splits every robot's dataset holds: ``test`` and, when its dataset
    has it, ``test_plain``, the uniform-background test configurations; notes). A dataset
    without ``test_plain`` is an error unless ``missing_data: skip``."""
    out, notes = ["test"], []
    lacking = [r for r, d in data.items() if "test_plain" not in ds.load_manifest(d)["images"]]
    if not lacking:
        out.append("test_plain")
    elif P.missing_data == "skip":
        notes.append(f"test_plain left out (missing_data: skip): {lacking} have no such split")
    else:
        raise ds.DatasetError(
            f"{[str(data[r]) for r in lacking]} have no test_plain split (notebook 02 with "
            "its clutter switch on makes it); set missing_data: skip to evaluate on test alone"
        )
    return out, notes


def jobs(P, conds: dict[str, list[str]], data: dict[str, Path]) -> list[kt.Job]:
    """One :class:`kpwork.keypoint_train.Job` per (robot, condition, seed index), in that
    order: the condition's training and validation images (its own: a real rig validates on
    what it trains on), its checkpoint (:func:`checkpoint_path`), seed ``seed + k``, the
    verdict conditions' shortened steps, no context stages outside ``refine_robots``."""
    tcfg, cfg_kw = train_config(P), net_kwargs(P)
    verdict = list(P.verdict_conditions)
    refine = refine_robots(P)
    model_dir, inpainted = resolve(P.model_dir), resolve(P.inpainted_root)
    out = []
    for robot, cs in conds.items():
        for cond in cs:
            tc = condition_train_config(tcfg, cond in verdict, P.verdict_step_frac)
            if robot not in refine:
                tc = coarse_only_config(tc)
            for k in range(n_seeds(P, robot, cond)):
                out.append(
                    kt.Job(
                        robot,
                        cond,
                        str(data[robot]),
                        str(image_dir(data[robot], inpainted, robot, cond, "train")),
                        str(checkpoint_path(model_dir, robot, cond, k)),
                        cfg_kw,
                        replace(tc, seed=P.seed + k),
                        P.max_train_images,
                        P.max_val_images,
                        fill_masks=P.fill_jitter > 0,
                        reuse=P.reuse_models,
                        time_limit_s=P.time_limit_s,
                        val_images=str(image_dir(data[robot], inpainted, robot, cond, "val")),
                        seed_index=k,
                    )
                )
    return out


def check_alike(job_list: list[kt.Job], results: list[dict], heads: list[str]) -> None:
    """ValueError unless the headline conditions of each robot, at each seed index, were
    trained alike: the same settings but the seed (steps, schedule, batches, rate), the same
    number of training images, and as many steps done as planned."""
    groups: dict[tuple, list] = {}
    for j, r in zip(job_list, results, strict=True):
        if j.condition in heads:
            groups.setdefault((j.robot, j.seed_index), []).append((j, r))
    for (robot, k), members in groups.items():
        ref_j, ref_r = members[0]
        for j, r in members[1:]:
            diff = {
                f: (getattr(ref_j.tcfg, f), getattr(j.tcfg, f))
                for f in asdict(j.tcfg)
                if getattr(ref_j.tcfg, f) != getattr(j.tcfg, f)
            }
            for f in ("n_images", "steps_planned", "steps_done", "schedule"):
                if r[f] != ref_r[f]:
                    diff[f] = (ref_r[f], r[f])
            if j.max_train_images != ref_j.max_train_images:
                diff["max_train_images"] = (ref_j.max_train_images, j.max_train_images)
            if diff:
                raise ValueError(
                    f"{robot} seed {k}: {ref_j.condition} and {j.condition} were not trained "
                    f"alike ({ref_j.condition}, {j.condition}): {diff}"
                )


def fairness_table(results: list[dict]):
    """Per training: images, steps, schedule, seconds, images read, and how many of them
    were paired clean renders of a labelled configuration (the audit; 0 for every condition
    but ``clean``)."""
    import pandas as pd

    rows = [
        {
            "robot": r["robot"],
            "condition": condition_label(r["condition"]),
            "seed": r["seed"],
            "images": r["n_images"],
            "steps": r["steps_done"],
            "schedule": r["schedule"],
            "train_s": r["train_s"],
            "coarse_s": r["coarse_s"],
            "images_read": r["n_read"],
            "labelled_clean_read": r["labelled_clean_reads"],
            "reused": r["reused"],
        }
        for r in results
    ]
    return pd.DataFrame(rows).set_index(["robot", "condition", "seed"])


def learned_protocol(results: list[dict]) -> str:
    """``"unpaired"`` when no ``learned`` training (or reuse, which reads the same images)
    read a paired clean render of a labelled configuration, ``"paired"`` when one did,
    ``"not trained"`` without one. Its inpainter's own reads are notebook 03's to audit."""
    runs = [r for r in results if r["condition"] == "learned"]
    if not runs:
        return "not trained"
    return "paired" if any(r["labelled_clean_reads"] for r in runs) else "unpaired"


def train_all(job_list: list[kt.Job], workers: int):
    """(models, histories, wall seconds, results): every job run ``workers`` at a time
    (:func:`kpwork.keypoint_train.run_jobs`), then each checkpoint loaded for its robot;
    both dicts keyed by (robot, condition, seed index)."""
    t0 = time.perf_counter()
    results = kt.run_jobs(job_list, workers)
    wall_s = time.perf_counter() - t0
    key = lambda r: (r["robot"], r["condition"], r["seed_index"])  # noqa: E731
    models = {key(r): dt.Detector.load(r["checkpoint"], robot=r["robot"]) for r in results}
    histories = {key(r): r["history"] for r in results}
    return models, histories, wall_s, results


def first_seed(by_run: dict) -> dict:
    """{(robot, condition): value} of seed index 0 from a dict keyed (robot, condition, k)."""
    return {(r, c): v for (r, c, k), v in by_run.items() if k == 0}
