"""Notebook 03's sections, in the notebook's order: configs from params, the training data,
train or reuse, the fills of every method, their tables and figures, and the metrics."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ... import inpaint as ip
from ... import params, report
from ...datasets import load_manifest
from ...fileio import resolve
from .fills import (  # noqa: F401
    comparison_crops,
    exemplar_bank,
    inpaint_dataset,
    summarize,
    training_patches,
)


# ====================================================================== the notebook's sections
def net_config(P, paired: bool = True) -> ip.NetConfig:
    """The network settings of notebook 03's params: ``paired_exemplar``'s (it reads the
    exemplar map with ``exemplar``) or, with ``paired=False``, the fair ``learned`` one's
    (the same net reading no map: its exemplars would come from paired renders)."""
    return params.build(ip.NetConfig, P, exemplar=P.exemplar and paired)


def train_config(P) -> ip.TrainConfig:
    """The learned inpainter's training settings of notebook 03's params (validation at
    every twelfth of the steps)."""
    return params.build(ip.TrainConfig, P, val_every=max(1, P.train_steps // 12))


def patch_size(P) -> int:
    """The side of a training patch: ``crop_px`` plus a margin for random shifts."""
    return P.crop_px + 16


@dataclass
class TrainingData:
    """A net's training and validation patches (all robots, in order): ``paired_exemplar``'s
    clean training renders with their real masks (:func:`training_data`), or ``learned``'s
    unpaired images with placed masks (:func:`.fair.fair_training_data`)."""

    patches: np.ndarray  # (N, S, S, 3) uint8 marker-free crops
    masks: np.ndarray  # (N, S, S) the crops of each patch's real or placed mask
    maps: np.ndarray | None  # (N, s, s, 4) exemplar maps with ``exemplar``, else None
    val_patches: np.ndarray  # (M, S, S, 3) uint8
    exemplar_s: float  # seconds for the exemplar banks and the maps (0 without ``exemplar``)
    n_markers: dict[str, int]  # per robot, the training markers of its exemplar bank
    n_unpaired: dict[str, int] = field(default_factory=dict)  # per robot, unpaired images read


def training_data(
    P, src: dict[str, Path], rng: np.random.Generator, progress: bool = True
) -> TrainingData:
    """Each robot's training patches (:func:`training_patches` of its ``train`` split, with
    masks, and with ``exemplar`` the maps its exemplar bank fills, both made before the
    training clock starts and timed as ``exemplar_s``), then each robot's validation
    patches (64 images of ``val``); every draw from ``rng`` in that order."""
    size = patch_size(P)
    t0 = time.perf_counter()
    banks = {r: exemplar_bank(d) for r, d in src.items()} if P.exemplar else {}
    tp = [
        training_patches(
            d,
            "train",
            size,
            rng,
            P.random_patches_per_image,
            P.max_train_images,
            with_masks=True,
            map_scale=P.net_scale,
            bank=banks.get(r),
        )
        for r, d in src.items()
    ]
    patches, masks = np.concatenate([t[0] for t in tp]), np.concatenate([t[1] for t in tp])
    maps = np.concatenate([t[2] for t in tp]) if P.exemplar else None
    exemplar_s = time.perf_counter() - t0 if P.exemplar else 0.0
    n_markers = {r: len(b) for r, b in banks.items()}
    if progress:
        print(
            {r: f"{n} training markers" for r, n in n_markers.items()},
            f"patches and maps in {exemplar_s:.0f} s",
        )
    del tp, banks
    val = np.concatenate([training_patches(d, "val", size, rng, 0, 64) for d in src.values()])
    if progress:
        print(f"{len(patches)} training patches, {len(val)} validation patches of {size}x{size}")
    return TrainingData(patches, masks, maps, val, exemplar_s, n_markers)


def mask_examples(
    data: TrainingData, size: int, rng: np.random.Generator, n: int = 8
) -> list[np.ndarray]:
    """``n`` random masks (:func:`kpwork.inpaint.random_mask`) drawn white over ``n`` random
    training patches: the masks drawn first, then the patches, from ``rng``."""
    masks = [ip.random_mask(rng, size) for _ in range(n)]
    picked = data.patches[rng.integers(0, len(data.patches), n)]
    return [
        np.where(m[..., None], 255, p).astype(np.uint8) for p, m in zip(picked, masks, strict=True)
    ]


def train_or_reuse(P, net_cfg: ip.NetConfig, data: TrainingData, model_path=None):
    """(model, history): an inpainter trained on ``data`` into ``model_path`` (default the
    params' ``model_path``), or with ``reuse_model`` its checkpoint when trained with these
    params on as many patches (:func:`kpwork.inpaint.load_trained`, an error naming what
    differs). Both nets train for ``train_steps`` steps alike."""
    from ... import torchkit as knn

    tcfg = train_config(P)
    model_path = resolve(P.model_path if model_path is None else model_path)
    if P.reuse_model:
        model = ip.load_trained(model_path, net_cfg, tcfg, len(data.patches))
        history = model.meta.get("history", [])
        print(
            f"reusing {model_path} (trained with these params; not retrained; rate: "
            f"{knn.trained_schedule(model.meta)})"
        )
    else:
        model, history = ip.train(
            data.patches,
            data.val_patches,
            net_cfg,
            tcfg,
            checkpoint=model_path,
            patch_masks=data.masks,
            patch_maps=data.maps,
            time_limit_s=P.time_limit_s,
        )
    print(
        f"{model.meta['steps_done']} of {model.meta['steps_planned']} steps in "
        f"{model.timing.get('train_s', float('nan')):.0f} s; checkpoint {model_path}"
    )
    return model, history


def training_figure(history: list[dict]):
    """(figure, validation rows): the batch loss in the mask against the step (means over 50
    steps) and the validation L1; the rows (``step``, ``val_l1_mask``) are empty for a reused
    checkpoint older than its history."""
    import pandas as pd

    hist = pd.DataFrame(history) if history else pd.DataFrame({"step": [], "l1_mask": []})
    ax = report.line_plot(
        hist.assign(step=hist.step // 50 * 50),
        "step",
        ["l1_mask"],
        "step",
        "L1 in mask (grey levels)",
        "training loss (batch) and validation",
    )
    val = (
        hist.dropna(subset=["val_l1_mask"])
        if "val_l1_mask" in hist
        else pd.DataFrame({"step": [], "val_l1_mask": []})
    )
    ax.plot(val.step, val.val_l1_mask, "ks-", label="validation")
    ax.legend(fontsize=8)
    return ax.figure, val


def model_paths(P) -> dict[str, Path]:
    """The checkpoint of each net method: ``learned`` at ``model_path``, ``paired_exemplar``
    at ``paired_model_path``."""
    return {"learned": resolve(P.model_path), "paired_exemplar": resolve(P.paired_model_path)}


def inpaint_all(P, src: dict[str, Path], methods: list[str]) -> dict[str, dict[str, Path]]:
    """{robot: {method: folder}}: every robot's dataset inpainted by every method
    (:func:`inpaint_dataset`) into ``<out_root>/<robot>/<method>``, each net method with its
    checkpoint (:func:`model_paths`)."""
    out = {r: {m: resolve(P.out_root) / r / m for m in methods} for r in src}
    paths = model_paths(P)
    for r, d in src.items():
        for m in methods:
            inpaint_dataset(
                d,
                out[r][m],
                m,
                paths.get(m),
                P.telea_radius_px,
                P.workers,
                P.overwrite,
            )
    return out


def offsets_table(offsets: dict[str, dict[str, tuple[float, float]]]):
    """One row per (robot, method): the fill's displacement (dx, dy) px."""
    import pandas as pd

    return pd.DataFrame(
        [
            {"robot": r, "method": m, "dx_px": d[0], "dy_px": d[1]}
            for r, o in offsets.items()
            for m, d in o.items()
        ]
    )


def comparison_panels(src: Path, out: dict[str, Path], split: str, n_show: int):
    """:func:`comparison_crops` of the first ``n_show`` images of ``split``."""
    ids = [rec["id"] for rec in load_manifest(src)["images"][split][:n_show]]
    return comparison_crops(src, out, split, ids)


def stage_metrics(
    scores,
    ips: dict[str, float],
    offsets: dict,
    model,
    exemplar_s: float,
    n_patches: int,
    n_methods: int,
    paired=None,
    extra: dict | None = None,
) -> dict[str, float]:
    """Notebook 03's metrics: :func:`summarize` of the scores, each method's images per
    second, each fill's offset per robot, the ``learned`` training's time, steps and
    patches (``train_s``, ``steps_*``, ``n_train_patches``) and, with ``paired`` (model,
    patches), the same of ``paired_exemplar`` suffixed ``_paired_exemplar``; ``extra``
    (strings allowed: ``learned_protocol``) added as it is."""
    metrics = summarize(scores)
    metrics.update({f"inpaint_images_per_s_{m}": v for m, v in ips.items()})
    for r, o in offsets.items():
        for m, (dx, dy) in o.items():
            metrics.update({f"fill_offset_x_px_{m}_{r}": dx, f"fill_offset_y_px_{m}_{r}": dy})
    metrics.update(
        train_s=model.timing.get("train_s", float("nan")),
        steps_planned=model.meta["steps_planned"],
        steps_done=model.meta["steps_done"],
        exemplar_s=exemplar_s,
        n_train_patches=n_patches,
        n_scored_images=len(scores) // n_methods,
    )
    if paired is not None:
        pm, pn = paired
        metrics.update(
            train_s_paired_exemplar=pm.timing.get("train_s", float("nan")),
            steps_planned_paired_exemplar=pm.meta["steps_planned"],
            steps_done_paired_exemplar=pm.meta["steps_done"],
            n_train_patches_paired_exemplar=pn,
        )
    metrics.update(extra or {})
    return metrics
