"""Notebook 03 (inpainting): its setup from params, the training patches of a paired dataset,
the training, inpainted datasets, scores, figures and metrics.

An inpainted dataset mirrors its source: ``<out>/<split>/images/000000.png`` (the marker image
with the markers inpainted away), the source's ``labels/`` and ``coco.json`` copied, and a
``manifest.json`` naming the source, the method, the model's checksum and every file's
checksum. It is written to a hidden partial folder and renamed when complete. Two methods
fill with a trained net (``NET_METHODS``): ``learned``, trained on the unpaired split alone
(:mod:`.fair`), and ``paired_exemplar``, the upper bound that learns from the paired clean
renders, which no real rig has.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm.auto import tqdm

from ... import exemplar as ex
from ... import inpaint as ip
from ... import markers as mk
from ... import parallel as par
from ...datasets import DatasetError, load_manifest, read_gray, read_mask, read_rgb
from ...fileio import atomic_write_bytes, atomic_write_text

NET_METHODS = ("learned", "paired_exemplar")
# how tables and figure titles name each method
LABELS = {"paired_exemplar": "paired_exemplar (upper bound: paired clean renders)"}


def label(method: str) -> str:
    """A method's name in tables and figure titles (``paired_exemplar`` says it is the upper
    bound that needs paired clean photos at labelled poses, which no real rig has)."""
    return LABELS.get(method, method)


def fill_splits(man: dict) -> list[str]:
    """The splits of a paired dataset's manifest that an inpainter fills: every labelled
    split with images (the ``unpaired`` split has no markers to remove)."""
    return [s for s, recs in man["images"].items() if s != "unpaired" and len(recs)]


def mask_scale(man: dict) -> float:
    """The ``mask_scale`` a paired dataset's masks were made with (from its manifest)."""
    return float(man["identity"]["config"]["mask_scale"])


def record_marker_map(rec: dict, shape_hw, ids, mask_scale: float) -> np.ndarray:
    """:func:`kpwork.markers.marker_map` of a dataset record's detected markers, the ones its
    inpainting mask was made from."""
    return mk.marker_map(shape_hw, record_markers(rec), ids, mask_scale)


def record_markers(rec: dict) -> list:
    """[(id, (4, 2) corners px)] of a dataset record's detected markers, the ones its
    inpainting mask was made from."""
    return [(m["id"], m["corners_px"]) for m in rec["markers"] if m["detected"]]


def exemplar_bank(
    path: str | Path, split: str = "train", limit: int | None = None, **kw
) -> ex.ExemplarBank:
    """The :class:`kpwork.exemplar.ExemplarBank` of a paired dataset's split: its clean
    renders with their detected markers, each keyed ``"<split>/<id>"`` (what
    :func:`record_map` excludes when it fills an image of that split)."""
    path = Path(path)
    bank = ex.ExemplarBank(**kw)
    for r in load_manifest(path)["images"][split][:limit]:
        bank.add(
            read_rgb(path / split / "clean" / f"{r['id']:06d}.png"),
            record_markers(r),
            key=f"{split}/{r['id']}",
        )
    if not len(bank):
        raise DatasetError(f"{path}: split {split!r} has no detected marker for an exemplar bank")
    return bank


def record_exemplar_map(
    bank: ex.ExemplarBank, rec: dict, split: str, image: np.ndarray, mask: np.ndarray
) -> np.ndarray:
    """:func:`kpwork.inpaint.exemplar_map` of ``bank``'s fill of a record's marker image,
    the record's own configuration excluded (a training image is filled leave-one-out)."""
    m = np.asarray(mask) > 0
    fill, done = bank.fill(
        image, m, record_markers(rec), exclude=f"{split}/{rec['id']}", covered=True
    )
    return ip.exemplar_map(fill, done | ~m)  # a masked pixel without an exemplar reads 0


def record_map(
    cfg: ip.NetConfig,
    rec: dict,
    split: str,
    image: np.ndarray,
    mask: np.ndarray,
    bank: ex.ExemplarBank | None = None,
    mask_scale: float | None = None,
):
    """The map a net that reads one needs (``cfg.map_channels``) for a record's marker image
    ``image`` and mask, (H, W, C) float32, or None for a net that reads none: the exemplar
    map of ``bank``'s fill (the record's own configuration excluded, so a training image is
    filled leave-one-out), or the marker map at ``mask_scale``."""
    if cfg.exemplar:
        if bank is None:
            raise DatasetError("an exemplar-reading inpainter needs its dataset's exemplar bank")
        return record_exemplar_map(bank, rec, split, image, mask)
    if cfg.marker_ids:
        return record_marker_map(rec, np.asarray(mask).shape, cfg.marker_ids, mask_scale)
    return None


def training_patches(
    path: str | Path,
    split: str,
    size: int,
    rng: np.random.Generator,
    random_per_image: int = 2,
    limit: int | None = None,
    with_masks: bool = False,
    map_ids=(),
    map_scale: float = 1.0,
    bank: ex.ExemplarBank | None = None,
):
    """(N, size, size, 3) uint8 patches of a split's *clean* images: one around each labelled
    marker (where the masks will be) and ``random_per_image`` around random robot pixels.
    With ``with_masks`` also the same crops of each image's own inpainting mask ((N, size,
    size) bool; the clean render is the truth under it). With ``map_ids`` (and
    ``with_masks``) also the crops' marker maps (:func:`record_marker_map`) area-downscaled
    by ``map_scale``: (N, s, s, 2 + len(map_ids)) float16; with ``bank`` instead, the
    exemplar maps of the split's marker images (:func:`record_exemplar_map`), (N, s, s, 4)."""
    path = Path(path)
    man = load_manifest(path)
    recs = man["images"][split][:limit]
    imgs, centres, masks = [], [], []
    for r in recs:
        n = f"{r['id']:06d}.png"
        imgs.append(read_rgb(path / split / "clean" / n))
        if with_masks:
            masks.append(read_mask(path / split / "mask" / n))
        c = [m["uv"] for m in r["markers"] if m["detected"]]
        seg = read_gray(path / split / "seg" / n, "segmentation")
        ys, xs = np.nonzero(seg == 1)
        if len(xs):
            pick = rng.integers(0, len(xs), random_per_image)
            c += [[float(xs[i]), float(ys[i])] for i in pick]
        centres.append(np.array(c, float).reshape(-1, 2))
    if not map_ids and bank is None:
        return ip.extract_patches(imgs, centres, size, rng, masks=masks if with_masks else None)
    if not with_masks:
        raise DatasetError("training_patches: a map (map_ids or bank) needs with_masks")
    patches, pmasks, origins = ip.extract_patches(
        imgs, centres, size, rng, masks=masks, origins=True
    )
    scale = mask_scale(man)
    maps, at = [], 0
    for n, r in enumerate(recs):  # an image's full-size map at a time (12 MB each)
        if bank is not None:  # filled from the marker image, as inference will
            marked = read_rgb(path / split / "markers" / f"{r['id']:06d}.png")
            full = record_exemplar_map(bank, r, split, marked, masks[n])
        else:
            full = record_marker_map(r, imgs[n].shape[:2], map_ids, scale)
        while at < len(origins) and origins[at][0] == n:  # the crops come in image order
            _, x, y = origins[at]
            maps.append(
                ip.downscale_map(full[y : y + size, x : x + size], map_scale).astype(np.float16)
            )
            at += 1
    return patches, pmasks, np.stack(maps)


def _file_sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class _Job:
    def __init__(
        self, src: str, method: str, model_path: str | None, radius_px: float, out: str
    ) -> None:
        import torch

        torch.set_num_threads(1)
        cv2.setNumThreads(1)
        self.src, self.out = Path(src), Path(out)
        self.method, self.radius = method, radius_px
        self.model = ip.LearnedInpainter.load(model_path, "cpu") if method in NET_METHODS else None
        self.recs, self.mask_scale, self.bank = {}, None, None
        if self.model is not None and self.model.cfg.map_channels:  # it reads the markers
            man = load_manifest(self.src)
            self.mask_scale = mask_scale(man)
            self.recs = {(s, r["id"]): r for s, rs in man["images"].items() for r in rs}
            if self.model.cfg.exemplar:
                self.bank = exemplar_bank(self.src)

    def run(self, split: str, idx: int) -> tuple[str, str, float]:
        n = f"{idx:06d}.png"
        img = read_rgb(self.src / split / "markers" / n)
        mask = read_mask(self.src / split / "mask" / n)
        t0 = time.perf_counter()
        mmap = None
        if self.mask_scale is not None:
            mmap = record_map(
                self.model.cfg,
                self.recs[(split, idx)],
                split,
                img,
                mask,
                self.bank,
                self.mask_scale,
            )
        how = "learned" if self.method in NET_METHODS else self.method
        out = ip.inpaint(img, mask, how, self.model, self.radius, marker_map=mmap)
        dt = time.perf_counter() - t0
        ok, buf = cv2.imencode(
            ".png", cv2.cvtColor(out, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1]
        )
        rel = f"{split}/images/{n}"
        atomic_write_bytes(self.out / rel, buf.tobytes())
        return rel, hashlib.sha256(buf.tobytes()).hexdigest(), dt


def _run_item(job: _Job, item: tuple) -> tuple[str, str, float]:
    return job.run(*item)


def inpaint_dataset(
    src: str | Path,
    out: str | Path,
    method: str,
    model_path: str | Path | None = None,
    radius_px: float = 3.0,
    workers: int = 2,
    overwrite: bool = False,
    progress: bool = True,
    splits=None,
) -> dict:
    """Write the inpainted copy of dataset ``src`` made with ``method``; returns its manifest.

    An existing ``out`` made from the same source, method and model is reused; one made
    otherwise is an error unless ``overwrite``.
    """
    src, out = Path(src), Path(out)
    sman = load_manifest(src)
    splits = list(splits or fill_splits(sman))
    net = method in NET_METHODS
    reads_bank = net and ip.LearnedInpainter.load(model_path, "cpu").cfg.exemplar
    ident = {
        "source": str(src),
        "source_hash": sman["params_hash"],
        "method": method,
        "radius_px": radius_px,
        "splits": splits,
        "model_sha256": _file_sha(Path(model_path)) if net else None,
        "windows_version": ip.WINDOWS_VERSION if net else None,
        "exemplar_bank": ex.SETTINGS if reads_bank else None,
    }
    if out.exists():
        old = (
            json.loads((out / "manifest.json").read_text())
            if (out / "manifest.json").exists()
            else {}
        )
        if old.get("identity") == ident:
            return old
        if not overwrite:
            raise DatasetError(
                f"inpainted dataset {out} exists with other inputs "
                f"({old.get('identity')} there, {ident} asked); set overwrite"
            )
    part = out.parent / f".{out.name}.partial"
    shutil.rmtree(part, ignore_errors=True)
    items = [(s, r["id"]) for s in splits for r in sman["images"][s]]
    # absolute: a Dask worker's current folder is not ours (data/ must be on a shared disk)
    args = (
        str(src.absolute()),
        method,
        None if model_path is None else str(Path(model_path).absolute()),
        radius_px,
        str(part.absolute()),
    )
    results = []
    t0 = time.perf_counter()
    bar = tqdm(total=len(items), desc=f"{method} {src.name}", disable=not progress)
    for res in par.imap_ordered(
        _run_item, items, workers=workers, init=_Job, initargs=args, chunksize=16
    ):
        results.append(res)
        bar.update()
    bar.close()
    files = {rel: sha for rel, sha, _ in results}
    for s in splits:
        shutil.copytree(src / s / "labels", part / s / "labels")
        shutil.copy2(src / s / "coco.json", part / s / "coco.json")
        for f in [*sorted((part / s / "labels").iterdir()), part / s / "coco.json"]:
            files[str(f.relative_to(part))] = _file_sha(f)
    man = {
        "identity": ident,
        "keypoint_names": sman["keypoint_names"],
        "wall_s": time.perf_counter() - t0,
        "inpaint_s_sum": float(sum(dt for *_, dt in results)),
        "files": files,
    }
    atomic_write_text(part / "manifest.json", json.dumps(man))
    if out.exists():
        shutil.rmtree(out)
    part.rename(out)
    return man


def score_split(
    src: str | Path,
    inpainted: dict[str, str | Path],
    split: str,
    ring_px: int = 4,
    limit: int | None = None,
):
    """Per-image quality of each method against the clean render (pandas DataFrame, one row
    per image and method): PSNR / SSIM / L1 inside the mask and in the ring outside it."""
    import pandas as pd

    src = Path(src)
    man = load_manifest(src)
    rows = []
    for r in man["images"][split][:limit]:
        n = f"{r['id']:06d}.png"
        gt = read_rgb(src / split / "clean" / n)
        mask = read_mask(src / split / "mask" / n)
        if not mask.any():
            continue
        for method, p in inpainted.items():
            pred = read_rgb(Path(p) / split / "images" / n)
            rows.append(
                {"image": r["id"], "method": method, **ip.region_metrics(pred, gt, mask, ring_px)}
            )
    return pd.DataFrame(rows)


def fill_offsets(
    src: str | Path, inpainted: dict[str, str | Path], split: str, limit: int | None = 60
) -> dict[str, tuple[float, float]]:
    """Per method, (dx, dy) pixels: how far its fill shows the clean render's content from
    where the clean render has it, over the split's first ``limit`` images with a mask
    (:func:`kpwork.inpaint.fill_offset`). A detector trained on a displaced fill learns
    the displacement."""
    src = Path(src)
    man = load_manifest(src)
    windows: dict[str, list] = {m: [] for m in inpainted}
    for r in man["images"][split]:
        if limit is not None and all(len(v) >= limit for v in windows.values()):
            break
        n = f"{r['id']:06d}.png"
        mask = read_mask(src / split / "mask" / n)
        if not mask.any():
            continue
        gt = read_rgb(src / split / "clean" / n)
        for method, p in inpainted.items():
            pred = read_rgb(Path(p) / split / "images" / n)
            windows[method].append(ip.fill_window(pred, gt, mask))
    return {m: ip.fill_offset(v) for m, v in windows.items()}


def comparison_crops(
    src: str | Path, inpainted: dict[str, str | Path], split: str, ids: list[int], size: int = 96
):
    """For each image id, crops around its first labelled marker: marker image, mask, each
    method, ground truth, and the |error| of the ``learned`` (or last) method x4; with titles."""
    src = Path(src)
    man = load_manifest(src)
    by_id = {r["id"]: r for r in man["images"][split]}
    imgs, titles = [], []
    for i in ids:
        r = by_id[i]
        n = f"{i:06d}.png"
        uv = next((m["uv"] for m in r["markers"] if m["detected"]), None)
        if uv is None:
            continue
        mk = read_rgb(src / split / "markers" / n)
        H, W = mk.shape[:2]
        x0 = int(np.clip(round(uv[0] - size / 2), 0, W - size))
        y0 = int(np.clip(round(uv[1] - size / 2), 0, H - size))
        win = (slice(y0, y0 + size), slice(x0, x0 + size))

        gt = read_rgb(src / split / "clean" / n)
        mask = read_mask(src / split / "mask" / n)
        row = [mk[win], np.repeat(mask[..., None], 3, 2)[win]]
        t = [f"{i}: markers", "mask"]
        fills = {}
        for method, p in inpainted.items():
            fills[method] = read_rgb(Path(p) / split / "images" / n)
            row.append(fills[method][win])
            t.append(label(method).replace(" (", "\n("))
        row.append(gt[win])
        t.append("clean (truth)")
        shown = "learned" if "learned" in fills else list(fills)[-1]
        err = np.clip(np.abs(fills[shown].astype(int) - gt.astype(int)).sum(-1) * 4, 0, 255)
        row.append(np.repeat(err[..., None], 3, 2).astype(np.uint8)[win])
        t.append(f"|{shown} - truth| x4")
        imgs += row
        titles += t
    return imgs, titles


def summarize(scores, robots_col: str = "robot") -> dict[str, float]:
    """Notebook 03's quality metrics: per method, means over images (all robots pooled, and
    per robot with a ``_<robot>`` suffix) of PSNR / SSIM / L1 in the mask and the ring, and
    of the mask's PSNR at quarter size (:func:`kpwork.inpaint.region_metrics`)."""
    out = {}
    cols = [
        "psnr_mask_db",
        "ssim_mask",
        "l1_mask",
        "psnr_ring_db",
        "ssim_ring",
        "l1_ring",
        "psnr_mask_small_db",
    ]
    for method, g in scores.groupby("method"):
        for c in cols:
            out[f"{c}_{method}"] = float(g[c].mean())
        for robot, gr in g.groupby(robots_col):
            for c in cols:
                out[f"{c}_{method}_{robot}"] = float(gr[c].mean())
    for m in NET_METHODS:
        if f"psnr_mask_db_{m}" in out and "psnr_mask_db_telea" in out:
            out[f"psnr_gain_{m}_over_telea_db"] = (
                out[f"psnr_mask_db_{m}"] - out["psnr_mask_db_telea"]
            )
    if "psnr_mask_db_learned" in out and "psnr_mask_db_paired_exemplar" in out:
        out["psnr_gap_paired_exemplar_over_learned_db"] = (
            out["psnr_mask_db_paired_exemplar"] - out["psnr_mask_db_learned"]
        )
    return out


def speed(
    src: str | Path, split: str, method: str, model=None, n: int = 20, radius_px: float = 3.0
) -> float:
    """Images per second of ``inpaint`` on ``n`` of a split's 640x480 marker images (reading
    and writing excluded; a model that reads the markers' map builds it inside the timing),
    after one warm-up call."""
    src = Path(src)
    man = load_manifest(src)
    recs = man["images"][split][:n]
    data = [
        (
            read_rgb(src / split / "markers" / f"{r['id']:06d}.png"),
            read_mask(src / split / "mask" / f"{r['id']:06d}.png"),
            r,
        )
        for r in recs
    ]
    reads = method in NET_METHODS and model.cfg.map_channels
    scale = mask_scale(man) if reads else None
    bank = (
        exemplar_bank(src, workers=os.cpu_count() or 1) if reads and model.cfg.exemplar else None
    )  # the model's memory, built before the clock starts

    def one(img, m, r):
        mmap = record_map(model.cfg, r, split, img, m, bank, scale) if reads else None
        how = "learned" if method in NET_METHODS else method
        ip.inpaint(img, m, how, model, radius_px, marker_map=mmap)

    one(*data[0])
    t0 = time.perf_counter()
    for d in data:
        one(*d)
    return len(data) / (time.perf_counter() - t0)
