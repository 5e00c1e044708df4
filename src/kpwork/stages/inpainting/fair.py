"""Notebook 03's fair protocol: the training data of the ``learned`` inpainter, which reads no
clean render of a labelled configuration.

It reads the ``unpaired`` split (marker-free renders at other configurations, nothing else)
and, of the labelled training split, the masks and the detected marker centres only: the
masks give the shapes (:func:`kpwork.inpaint.mask_blobs`), the centres where markers sit
(:class:`kpwork.inpaint.MaskPlacer`). ``paired_exemplar`` (:func:`.sections.training_data`)
is the upper bound that reads the paired clean renders.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ... import inpaint as ip
from ...datasets import DatasetError, load_manifest, read_mask, read_rgb, unpaired_paths


def real_mask_shapes(path: str | Path, split: str = "train", limit: int | None = None):
    """(blobs, centres) of a paired dataset's labelled ``split``: each region of its images'
    inpainting masks (:func:`kpwork.inpaint.mask_blobs`) and the (N, 2) px centres of its
    detected markers. Reads the masks and the manifest's marker labels, no image."""
    path = Path(path)
    recs = load_manifest(path)["images"][split][:limit]
    masks = [read_mask(path / split / "mask" / f"{r['id']:06d}.png") for r in recs]
    centres = [m["uv"] for r in recs for m in r["markers"] if m["detected"]]
    blobs = ip.mask_blobs(masks)
    if not blobs or not centres:
        raise DatasetError(f"{path}: split {split!r} has no marker mask to take shapes from")
    return blobs, np.asarray(centres, float)


def unpaired_split(path: str | Path, n_val: int, limit: int | None = None):
    """(training images, validation images) of a dataset's ``unpaired`` split, (H, W, 3)
    uint8 each: the last ``n_val`` images (at most a fifth) held out for the training's
    validation curve, at most ``limit`` of the others for training."""
    files = unpaired_paths(path)
    if len(files) < 2:
        raise DatasetError(f"{path}: the unpaired split needs >= 2 images, has {len(files)}")
    n_val = max(1, min(n_val, len(files) // 5))
    train_files, val_files = files[:-n_val][:limit], files[-n_val:]
    return [read_rgb(f) for f in train_files], [read_rgb(f) for f in val_files]


def placer(P, blobs, centres) -> ip.MaskPlacer:
    """The :class:`kpwork.inpaint.MaskPlacer` of notebook 03's params."""
    return ip.MaskPlacer(blobs, centres, P.placement, P.placement_jitter_px)


def fair_training_data(P, src: dict[str, Path], rng: np.random.Generator, progress: bool = True):
    """The ``learned`` inpainter's :class:`.sections.TrainingData`: per robot, patches of
    its unpaired training images with ``placed_masks_per_image`` marker-shaped masks each
    (:func:`kpwork.inpaint.placed_patches`), shapes and centres from its labelled training
    split (:func:`real_mask_shapes`); validation patches from the held-out unpaired images
    (one each, about a placed mask). Draws from ``rng`` robot by robot, training then
    validation."""
    from .sections import TrainingData, patch_size

    size = patch_size(P)
    t0 = time.perf_counter()
    patches, masks, val, n_images = [], [], [], {}
    for r, d in src.items():
        blobs, centres = real_mask_shapes(d, "train", P.max_train_images)
        pl = placer(P, blobs, centres)
        train_imgs, val_imgs = unpaired_split(d, 64, P.max_train_images)
        p, m = ip.placed_patches(train_imgs, pl, size, rng, P.placed_masks_per_image)
        patches.append(p)
        masks.append(m)
        val.append(ip.placed_patches(val_imgs, pl, size, rng, 1)[0])
        n_images[r] = len(train_imgs)
    data = TrainingData(
        np.concatenate(patches),
        np.concatenate(masks),
        None,
        np.concatenate(val),
        0.0,
        {},
    )
    data.n_unpaired = n_images
    if progress:
        print(
            f"learned (unpaired): {n_images} training images, {len(data.patches)} patches with "
            f"placed masks ({P.placement}), {len(data.val_patches)} validation patches of "
            f"{size}x{size} in {time.perf_counter() - t0:.0f} s"
        )
    return data


def placed_examples(data, rng: np.random.Generator, n: int = 8) -> list[np.ndarray]:
    """``n`` random training patches of ``data`` with their own (placed) masks drawn white."""
    pick = rng.integers(0, len(data.patches), n)
    return [np.where(data.masks[i][..., None], 255, data.patches[i]).astype(np.uint8) for i in pick]


def validation_scores(
    src: Path, model, split: str = "val", limit: int = 40, ring_px: int = 4, bank=None
):
    """Mean :func:`kpwork.inpaint.region_metrics` of ``model``'s fills of the first ``limit``
    masked images of a labelled ``split`` against their clean renders: the evaluation that
    chooses the placement (never the test split). A net that reads the exemplar map
    (``paired_exemplar``) needs ``bank`` (:func:`.fills.exemplar_bank`)."""
    import pandas as pd

    from .fills import record_map

    src = Path(src)
    rows = []
    for r in load_manifest(src)["images"][split][:limit]:
        n = f"{r['id']:06d}.png"
        mask = read_mask(src / split / "mask" / n) > 0
        if not mask.any():
            continue
        img = read_rgb(src / split / "markers" / n)
        mmap = record_map(model.cfg, r, split, img, mask, bank) if model.cfg.exemplar else None
        fill = ip.inpaint(img, mask, "learned", model, marker_map=mmap)
        rows.append(ip.region_metrics(fill, read_rgb(src / split / "clean" / n), mask, ring_px))
    return pd.DataFrame(rows).mean()


def _with(P, **changes):
    """Params ``P`` with ``changes`` (a study's variants of the notebook's params)."""
    from ... import params

    return params.validate("03_inpainting", {**P.as_dict(), **changes}, P.source)


def placement_study(
    P, src: dict[str, Path], modes=None, steps: int | None = None, limit=40, paired=None
):
    """Per placement mode, the ``learned`` net trained on its placed masks (``steps``
    steps, default the params'; nothing saved) and scored on the first ``limit`` images of
    each robot's validation split (:func:`validation_scores`): a DataFrame, one row per
    (placement, robot). What chose ``placement``; the test split is never read. With
    ``paired``, a ``paired_exemplar`` checkpoint, its rows too (placement
    ``paired_exemplar``), with each robot's exemplar bank."""
    import pandas as pd

    from ...datasets import sealed
    from .sections import net_config, train_config

    rows = []
    with sealed("test"):
        for mode in modes or ip.PLACEMENTS:
            Pm = _with(P, placement=mode, **({} if steps is None else {"train_steps": steps}))
            data = fair_training_data(Pm, src, np.random.default_rng([Pm.seed, 1]), False)
            t0 = time.perf_counter()
            model, _ = ip.train(
                data.patches,
                data.val_patches,
                net_config(Pm, paired=False),
                train_config(Pm),
                progress=False,
                patch_masks=data.masks,
            )
            train_s = time.perf_counter() - t0
            for r, d in src.items():
                sc = validation_scores(d, model, "val", limit, Pm.ring_px)
                rows.append({"placement": mode, "robot": r, "train_s": train_s, **sc.to_dict()})
        if paired is not None:  # a checkpoint, or "train": the same steps on the pairs
            from .fills import exemplar_bank
            from .sections import training_data

            t0 = time.perf_counter()
            if paired == "train":
                Pp = _with(P, **({} if steps is None else {"train_steps": steps}))
                pd_ = training_data(Pp, src, np.random.default_rng(Pp.seed), False)
                pm, _ = ip.train(
                    pd_.patches,
                    pd_.val_patches,
                    net_config(Pp),
                    train_config(Pp),
                    progress=False,
                    patch_masks=pd_.masks,
                    patch_maps=pd_.maps,
                )
                del pd_
            else:
                pm = ip.LearnedInpainter.load(paired)
            train_s = time.perf_counter() - t0
            for r, d in src.items():
                sc = validation_scores(d, pm, "val", limit, P.ring_px, exemplar_bank(d))
                rows.append(
                    {"placement": "paired_exemplar", "robot": r, "train_s": train_s} | sc.to_dict()
                )
    return pd.DataFrame(rows)


if __name__ == "__main__":  # the placement study of docs/findings/fair-inpainting.md
    import argparse

    from ... import params
    from ...fileio import resolve

    ap = argparse.ArgumentParser(description=placement_study.__doc__.split("\n")[0])
    ap.add_argument("--profile", default="default")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--limit", type=int, default=40)
    ap.add_argument("--max-train-images", type=int, default=None)
    ap.add_argument("--modes", default=",".join(ip.PLACEMENTS))
    ap.add_argument("--dataset-root", default=None)
    ap.add_argument("--robots", default=None, help="comma-separated, e.g. panda,excavator")
    ap.add_argument(
        "--paired", default=None, help="a paired_exemplar checkpoint to score too, or 'train'"
    )
    a = ap.parse_args()
    P = params.load("03_inpainting", profile=a.profile)
    if a.max_train_images:
        P = _with(P, max_train_images=a.max_train_images)
    if a.dataset_root:
        P = _with(P, dataset_root=a.dataset_root)
    if a.robots:
        P = _with(P, robots=a.robots.split(","))
    src = {r: resolve(P.dataset_root) / r for r in P.robots}
    res = placement_study(P, src, a.modes.split(","), a.steps, a.limit, a.paired)
    cols = ["placement", "robot", "train_s", "psnr_mask_db", "psnr_mask_small_db", "ssim_mask"]
    print(res[cols + ["l1_mask"]].round(3).to_string())
