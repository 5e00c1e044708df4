"""Generating a dataset: worker processes write records into a hidden ``.partial`` folder,
renamed into place with its manifest when complete; COCO labels; the speed benchmark."""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from .. import parallel as par
from ..camera import Camera
from ..fileio import atomic_write_bytes, atomic_write_text
from ..robots import RobotSpec
from .config import (
    FORMAT_VERSION,
    DatasetError,
    GenConfig,
    _sha256,
    dataset_identity,
    identity_hash,
)
from .configurations import config_distance, sample_configurations
from .image import _close_worker, _run_pair, _Worker


# ---------------------------------------------------------------------- the dataset
@dataclass
class Generated:
    """What :func:`generate` made or found: path, whether it was reused, timing."""

    path: Path
    reused: bool
    n_pairs: int
    timing: dict = field(default_factory=dict)


def generate(
    spec: RobotSpec,
    cfg: GenConfig,
    cam_true: Camera,
    cam_cal: Camera,
    out_dir: str | Path,
    workers: int = 2,
    overwrite: bool = False,
    progress: bool = True,
    chunk: int = 8,
    scheduler: str | None = None,
) -> Generated:
    """Generate (or reuse, or resume) the dataset ``out_dir`` for ``spec`` and ``cfg``.

    cam_true renders and gives the truth; cam_cal (the stage-01 calibration) is recorded for
    later stages and undistorts detected corners for the centre labels.
    An existing ``out_dir`` made with other params is an error unless ``overwrite``.
    The pairs render on ``workers`` local processes, or on the Dask cluster at ``scheduler``
    (None: ``$KPWORK_DASK_SCHEDULER``; ``""``: local), :mod:`kpwork.parallel`; the files are
    the same either way.
    """
    out_dir = Path(out_dir)
    ident = dataset_identity(spec, cfg, cam_true, cam_cal)
    h = identity_hash(ident)
    if out_dir.exists():
        man = out_dir / "manifest.json"
        try:
            old = json.loads(man.read_text()) if man.exists() else None
        except (UnicodeDecodeError, json.JSONDecodeError):
            old = None  # a truncated manifest: the folder is not a finished dataset
        if old is not None and old.get("params_hash") == h:
            tfile = out_dir / "timing.json"
            timing = json.loads(tfile.read_text()) if tfile.exists() else {}
            return Generated(out_dir, True, sum(len(v) for v in old["images"].values()), timing)
        if not overwrite:
            raise DatasetError(
                f"dataset folder {out_dir} exists with other params "
                f"({_diff(old.get('identity', {}) if old else {}, ident)}); set overwrite to "
                f"replace it, or choose another out_root"
            )
    partial = out_dir.parent / f".{out_dir.name}.partial"
    ident_path = partial / "identity.json"
    if partial.exists() and (
        not ident_path.exists() or json.loads(ident_path.read_text()).get("hash") != h
    ):
        shutil.rmtree(partial)
    partial.mkdir(parents=True, exist_ok=True)
    atomic_write_text(ident_path, json.dumps({"hash": h, "identity": ident}))

    qs = sample_configurations(spec, cam_true, cfg)
    todo = [
        (s, i, q.tolist())
        for s, Q in qs.items()
        for i, q in enumerate(Q)
        if not (partial / "records" / s / f"{i:06d}.json").exists()
    ]
    # absolute: a Dask worker's current folder is not ours (data/ must be on a shared disk)
    args = (spec, cfg, cam_true.to_dict(), cam_cal.to_dict(), str(partial.absolute()))
    t0 = time.perf_counter()
    recs = []
    bar = tqdm(total=len(todo), desc=f"{spec.name} pairs", disable=not progress)
    # one chunk or less is rendered here: a pool would only add its start-up
    for rec in par.imap_ordered(
        _run_pair,
        todo,
        workers=1 if len(todo) <= chunk else workers,
        init=_Worker,
        initargs=args,
        teardown=_close_worker,
        chunksize=chunk,
        scheduler=scheduler,
    ):
        recs.append(rec)
        bar.update()
    bar.close()
    wall = time.perf_counter() - t0
    timing = {
        "wall_s": wall,
        "pairs": len(todo),
        "workers": max(1, workers),
        "render_s_sum": float(sum(r.get("t_render_s", 0.0) for r in recs)),
        "pipeline_s_sum": float(sum(r.get("t_total_s", 0.0) for r in recs)),
    }
    _finalize(partial, out_dir, spec, cfg, ident, h, qs, timing)
    return Generated(out_dir, False, sum(len(q) for q in qs.values()), timing)


def _diff(old: dict, new: dict, prefix: str = "") -> str:
    """First differing key between two identity dicts, for the error message."""
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if a != b:
            if isinstance(a, dict) and isinstance(b, dict):
                return _diff(a, b, f"{prefix}{k}.")
            return f"{prefix}{k}: {a!r} there, {b!r} asked"
    return "no manifest"


def _finalize(partial: Path, out_dir: Path, spec, cfg, ident, h, qs, timing) -> None:
    images, extra = {}, {}
    for s, Q in qs.items():
        recs = [
            json.loads((partial / "records" / s / f"{i:06d}.json").read_text())
            for i in range(len(Q))
        ]
        for r in recs:  # timings vary run to run; they go to timing.json, not the manifest
            r.pop("t_render_s", None)
            r.pop("t_total_s", None)
        images[s] = recs
        if s == "unpaired":  # no labels, so no COCO file
            continue
        coco = coco_dict(spec, recs, ident["camera_true"]["width"], ident["camera_true"]["height"])
        data = json.dumps(coco).encode()
        atomic_write_bytes(partial / s / "coco.json", data)
        for r in recs:
            r["files"][f"{s}/coco.json"] = _sha256(data)
    if "unpaired" in qs:
        # the one figure about the unpaired configurations kept: how near a labelled one the
        # nearest lies (the configurations themselves are not recorded)
        labelled = [Q for s, Q in qs.items() if s != "unpaired"]
        d = config_distance(qs["unpaired"], np.concatenate([np.zeros((0, spec.dof))] + labelled))
        extra["unpaired_min_config_dist_rad"] = float(d.min(initial=np.inf))
    T_cam_base = np.asarray(ident["camera"]["T_cam_world"]) @ spec.T_world_base
    T_cam_base_true = np.asarray(ident["camera_true"]["T_cam_world"]) @ spec.T_world_base
    manifest = {
        "format": FORMAT_VERSION,
        "params_hash": h,
        "identity": ident,
        "keypoint_names": spec.keypoint_names,
        "T_cam_base": T_cam_base.tolist(),
        "T_cam_base_true": T_cam_base_true.tolist(),
        "images": images,
        **extra,
    }
    atomic_write_text(partial / "manifest.json", json.dumps(manifest))
    atomic_write_text(partial / "timing.json", json.dumps(timing))
    shutil.rmtree(partial / "records")
    (partial / "identity.json").unlink()
    if out_dir.exists():
        trash = out_dir.parent / f".{out_dir.name}.old"
        shutil.rmtree(trash, ignore_errors=True)
        out_dir.rename(trash)
        partial.rename(out_dir)
        shutil.rmtree(trash)
    else:
        partial.rename(out_dir)


def coco_dict(spec: RobotSpec, recs: list[dict], width: int, height: int) -> dict:
    """COCO keypoints for one split: one robot instance per image, v = 2 when the marker was
    detected, (0, 0, 0) when not. ``area`` is the robot's pixel count (OKS scale)."""
    K = len(spec.markers)
    cat = {
        "id": 1,
        "name": spec.name,
        "supercategory": "robot",
        "keypoints": spec.keypoint_names,
        "skeleton": [[k + 1, k + 2] for k in range(K - 1)],
    }
    images, anns = [], []
    for r in recs:
        images.append(
            {"id": r["id"], "file_name": f"{r['id']:06d}.png", "width": width, "height": height}
        )
        kps = []
        for m in r["markers"]:
            kps += [m["uv"][0], m["uv"][1], 2] if m["detected"] else [0, 0, 0]
        anns.append(
            {
                "id": r["id"] + 1,
                "image_id": r["id"],
                "category_id": 1,
                "iscrowd": 0,
                "keypoints": kps,
                "num_keypoints": int(sum(m["detected"] for m in r["markers"])),
                "bbox": r["robot_bbox_xywh"],
                "area": float(r["robot_area_px"]),
            }
        )
    return {
        "info": {"description": f"kpwork synthetic {spec.name}"},
        "images": images,
        "annotations": anns,
        "categories": [cat],
    }


# ---------------------------------------------------------------------- reading


def benchmark(
    spec: RobotSpec, cfg: GenConfig, cam_true: Camera, cam_cal: Camera, n_pairs: int, workers: int
) -> dict:
    """Timing of a fresh ``n_pairs`` dataset like ``cfg``'s, generated into a temporary folder
    and deleted: the speed figures never depend on whether the real datasets were reused."""
    import dataclasses
    import tempfile

    bcfg = dataclasses.replace(cfg, splits={"train": int(n_pairs)}, seed=cfg.seed + 1000)
    with tempfile.TemporaryDirectory(prefix="kpwork-bench-") as tmp:
        # on this machine even when a Dask cluster renders the datasets: the figure is this
        # machine's speed, and a cluster's workers would not see this temporary folder
        g = generate(
            spec,
            bcfg,
            cam_true,
            cam_cal,
            Path(tmp) / spec.name,
            workers=workers,
            progress=False,
            scheduler="",
        )
    return g.timing
