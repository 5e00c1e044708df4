"""Keypoint sets of a dataset, as notebook 04 trains and scores detectors on them.

A *condition* names where the training images come from:

* ``markers`` - the raw marker images of stage 02;
* ``clean`` - the paired clean renders (an oracle no real experiment has);
* ``telea``, ``ns``, ``learned`` - the marker images inpainted by stage 03.

Training labels are always the seed-000 label files (detected marker centres), as a user would
have them (:func:`load_labelled`); evaluation reads the *clean* images against the true
projections of the 3D marker centres, for the keypoints whose marker was found
(:func:`load_truth`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..fileio import remake_hint
from .config import DatasetError
from .reading import load_manifest, read_gray, read_rgb


def read_mask(path: str | Path) -> np.ndarray:
    """(H, W) uint8 inpainting mask (255 inside) of a dataset image."""
    return read_gray(path, "mask")


CONDITIONS = ("markers", "telea", "ns", "learned", "paired_exemplar", "clean")


def image_dir(dataset: Path, inpainted_root: Path, robot: str, condition: str, split: str) -> Path:
    if condition in ("markers", "clean"):
        return Path(dataset) / split / condition
    if condition in ("telea", "ns", "learned", "paired_exemplar"):
        return Path(inpainted_root) / robot / condition / split / "images"
    raise DatasetError(f"unknown training condition {condition!r}; one of {CONDITIONS}")


def check_images(images: Path) -> None:
    """DatasetError naming the stage and make target when the image folder ``images`` does
    not exist; an inpainted dataset's (``<root>/<split>/images``) is checked against its
    manifest (a paired dataset's own folders are checked with it by ``load_manifest``)."""
    images = Path(images)
    root = images.parent.parent
    inpainted = images.name == "images"
    if not images.is_dir():
        stage = "03_inpainting" if inpainted else "02_synthetic_pairs"
        raise DatasetError(f"no images at {images}: {remake_hint(stage, _profile())} makes them")
    if inpainted:
        load_manifest(root)  # checks its files


def _profile() -> str | None:
    return os.environ.get("KPWORK_PROFILE")


def load_labelled(dataset: Path, images: Path, split: str, limit: int | None = None):
    """Images of a split with their seed-000 labels.

    Returns ((N, H, W, 3) uint8, (N, K, 2) pixels, (N, K) bool visible). The dataset, and
    the inpainted dataset ``images`` lies in, are checked against their manifests first
    (:func:`kpwork.datasets.check_intact`); DatasetError names a missing folder's stage."""
    man = load_manifest(dataset)
    check_images(images)
    recs = man["images"][split][:limit]
    imgs, uv, vis = [], [], []
    for r in recs:
        n = f"{r['id']:06d}"
        lab = json.loads((Path(dataset) / split / "labels" / f"{n}.json").read_text())
        kp = np.array([k[0] for k in lab["keypoints"]], float)  # (K, 3)
        imgs.append(read_rgb(Path(images) / f"{n}.png"))
        uv.append(kp[:, :2])
        vis.append(kp[:, 2] > 0)
    if not imgs:
        raise DatasetError(f"{dataset}: split {split!r} has no images")
    return np.stack(imgs), np.stack(uv), np.stack(vis)


def load_masks(dataset: Path, split: str, limit: int | None = None) -> np.ndarray:
    """(N, H, W) bool: the inpainting masks of a split's images, in :func:`load_labelled`'s
    order (the same ``limit``)."""
    man = load_manifest(dataset)
    out = [
        read_mask(Path(dataset) / split / "mask" / f"{r['id']:06d}.png") > 0
        for r in man["images"][split][:limit]
    ]
    if not out:
        raise DatasetError(f"{dataset}: split {split!r} has no images")
    return np.stack(out)


def footprint_radius(dataset: Path, split: str = "train") -> np.ndarray:
    """(K,) per keypoint, the largest distance from a label to the edge of its marker's
    inpainting mask (the marker's detected corners scaled by the dataset's ``mask_scale``
    about its centre) over the split: what a hole-mode detector must blank out."""
    man = load_manifest(dataset)
    scale = float(man["identity"]["config"]["mask_scale"])
    K = len(man["keypoint_names"])
    r = np.zeros(K)
    for rec in man["images"][split]:
        for k, m in enumerate(rec["markers"]):
            if m["detected"]:
                c = np.asarray(m["corners_px"], float)
                r[k] = max(r[k], scale * np.linalg.norm(c - np.asarray(m["uv"]), axis=1).max())
    if not (r > 0).all():
        raise DatasetError(f"{dataset}: split {split!r} has a keypoint never detected: {r}")
    return r


def load_truth(dataset: Path, split: str, limit: int | None = None):
    """Clean images of a split and the truth: (images, uv_true (N, K, 2), visible (N, K),
    robot bounding box (N, 2) w, h, image ids, records)."""
    man = load_manifest(dataset)
    recs = man["images"][split][:limit]
    imgs = np.stack(
        [read_rgb(Path(dataset) / split / "clean" / f"{r['id']:06d}.png") for r in recs]
    )
    uv = np.array([[m["uv_true"] for m in r["markers"]] for r in recs], float)
    vis = np.array([[m["detected"] for m in r["markers"]] for r in recs], bool)
    wh = np.array([r["robot_bbox_xywh"][2:] for r in recs], float)
    return imgs, uv, vis, wh, [r["id"] for r in recs], recs


def truth_coco(dataset: Path, split: str, recs: list[dict]) -> dict:
    """The split's COCO dict with the keypoints replaced by the true projections."""
    coco = json.loads((Path(dataset) / split / "coco.json").read_text())
    by_id = {r["id"]: r for r in recs}
    coco["images"] = [i for i in coco["images"] if i["id"] in by_id]
    coco["annotations"] = [a for a in coco["annotations"] if a["image_id"] in by_id]
    for a in coco["annotations"]:
        kps = []
        for m in by_id[a["image_id"]]["markers"]:
            kps += [m["uv_true"][0], m["uv_true"][1], 2] if m["detected"] else [0, 0, 0]
        a["keypoints"] = kps
    return coco
