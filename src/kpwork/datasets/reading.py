"""Reading a dataset: sealed splits, images, the manifest and the check that every file is
the one it lists, per-marker tables."""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

import cv2
import numpy as np

from ..fileio import atomic_write_text, remake_hint
from .config import SPLITS, DatasetError, _file_sha

_SEALED: set[str] = set()
_RECORDERS: list[list[str]] = []


@contextlib.contextmanager
def sealed(*splits: str):
    """Inside the block, reading an image of any of ``splits`` raises DatasetError: the code
    that makes a choice by looking at results (checkpoints, defaults, settings) runs inside
    ``sealed("test")``, so the test split is read only by the final evaluation."""
    added = set(splits) - _SEALED
    seal(*splits)
    try:
        yield
    finally:
        unseal(*added)


def seal(*splits: str) -> None:
    """:func:`sealed` for a notebook, whose choices span several cells: ``seal("test")``
    before them, :func:`unseal` before the final evaluation."""
    unknown = set(splits) - set(SPLITS)
    if unknown:
        raise DatasetError(f"seal: unknown splits {sorted(unknown)}; splits are {SPLITS}")
    _SEALED.update(splits)


def unseal(*splits: str) -> None:
    _SEALED.difference_update(splits)


@contextlib.contextmanager
def recording():
    """Inside the block, every image path this module reads (:func:`read_gray`,
    :func:`read_rgb`) is appended, as a string, to the list it yields: the audit that shows
    which files a pipeline touched (the ``learned`` condition must read no paired clean
    render of a labelled configuration)."""
    seen: list[str] = []
    _RECORDERS.append(seen)
    try:
        yield seen
    finally:
        _RECORDERS.remove(seen)


def unpaired_paths(path: str | Path) -> list[Path]:
    """The marker-free images of a dataset's ``unpaired`` split, in id order: the only clean
    pixels a fair inpainter may learn from. DatasetError when the dataset has none."""
    d = Path(path) / "unpaired" / "images"
    files = sorted(d.glob("*.png"))
    if not files:
        raise DatasetError(
            f"{path}: no unpaired split ({d} holds no images); make it with notebook 02 "
            "and n_unpaired > 0"
        )
    return files


def check_unsealed(path: str | Path) -> None:
    """DatasetError when ``path`` lies in a folder named after a split sealed by
    :func:`sealed` (a dataset's ``<split>/`` folders, an inpainted dataset's too)."""
    for seen in _RECORDERS:
        seen.append(str(path))
    hit = _SEALED.intersection(Path(path).parts)
    if hit:
        raise DatasetError(
            f"{path}: the {sorted(hit)[0]} split is sealed here (a choice is "
            "being made; only the final evaluation reads it)"
        )


def read_gray(path: str | Path, what: str = "image") -> np.ndarray:
    """(H, W) uint8 from an image file (a mask, a segmentation); a clear error naming
    ``what`` if it cannot be read."""
    check_unsealed(path)
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise DatasetError(f"cannot read {what} {path}")
    return img


def read_rgb(path: str | Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an image file; a clear error if it cannot be read."""
    check_unsealed(path)
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(f"cannot read image {path}")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


# the folder names of stage 03's datasets; "paired_exemplar" is the upper bound that learns
# from the paired clean renders, which no real rig has
INPAINTED_METHODS = ("telea", "ns", "learned", "paired_exemplar")


def _made_by(path: Path, man: dict | None = None) -> str:
    """The stage that writes the dataset folder ``path``: 03 for an inpainted copy (its
    manifest names a method; a folder named after one), else 02."""
    if man is not None:
        return "03_inpainting" if "method" in man.get("identity", {}) else "02_synthetic_pairs"
    return "03_inpainting" if Path(path).name in INPAINTED_METHODS else "02_synthetic_pairs"


def _hint(path: Path, man: dict | None = None) -> str:
    return remake_hint(_made_by(path, man), os.environ.get("KPWORK_PROFILE"))


def load_manifest(path: str | Path, verify: bool = True) -> dict:
    """The manifest of a dataset folder, its files checked against it (:func:`check_intact`).

    DatasetError names the folder, the stage that makes it and its make target when there is
    no manifest, it is not valid JSON (a truncated write) or a file differs from it.
    """
    path = Path(path)
    p = path / "manifest.json"
    if not p.exists():
        raise DatasetError(
            f"{path} is not a finished dataset (no manifest.json); {_hint(path)} makes it"
        )
    try:
        man = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(
            f"cannot read the manifest {p} ({type(e).__name__}: {e}); {_hint(path)} remakes it"
        ) from e
    if not isinstance(man, dict) or not ("images" in man or "files" in man):
        raise DatasetError(f"{p} is not a dataset manifest; {_hint(path)} remakes it")
    if verify:
        check_intact(path, man)
    return man


def manifest_files(man: dict) -> dict[str, str]:
    """{relative path: SHA-256} of every file a manifest lists (a paired dataset's per-image
    ``files``, an inpainted one's top-level ``files``)."""
    if "files" in man:
        return dict(man["files"])
    out = {}
    for recs in man["images"].values():
        for r in recs:
            out.update(r["files"])
    return out


def stamp_path(path: str | Path) -> Path:
    """Where :func:`check_intact` keeps the stamp of a dataset folder: beside it (hidden), so
    the folder's own files stay what its stage wrote."""
    path = Path(path)
    return path.parent / f".{path.name}.verified.json"


def _stat_key(st: os.stat_result) -> list[int]:
    # a replaced file has a new inode, an edited one a new mtime (and mostly size)
    return [st.st_size, st.st_mtime_ns, st.st_ino]


def check_intact(path: str | Path, man: dict | None = None) -> None:
    """DatasetError naming the files of ``path`` that are missing or differ from its manifest,
    the stage that made them and the command that remakes them.

    Cheap on a second look: a file whose size, mtime and inode match the stamp of the last
    check that hashed it (:func:`stamp_path`, valid for the same manifest file) is taken as
    verified; any other file is hashed. The stamp is rewritten after a clean check.
    """
    path = Path(path)
    if man is None:
        man = load_manifest(path, verify=False)
    files = manifest_files(man)
    man_key = _stat_key((path / "manifest.json").stat())
    sp = stamp_path(path)
    try:
        stamp = json.loads(sp.read_text())
        known = stamp["files"] if stamp.get("manifest") == man_key else {}
    except (OSError, ValueError, KeyError, TypeError):
        known = {}
    seen, missing, differ = {}, [], []
    for rel, sha in files.items():
        f = path / rel
        try:
            key = _stat_key(f.stat())
        except FileNotFoundError:
            missing.append(rel)
            continue
        if known.get(rel) != key and _file_sha(f) != sha:
            differ.append(rel)
            continue
        seen[rel] = key
    if missing or differ:
        parts = [
            f"{len(x)} {what} ({', '.join(sorted(x)[:5])}{', ...' if len(x) > 5 else ''})"
            for x, what in ((missing, "missing"), (differ, "changed since it was made"))
            if x
        ]
        raise DatasetError(
            f"dataset {path}: {' and '.join(parts)} of {len(files)} files its "
            f"manifest lists; {_hint(path, man)} made it and remakes it"
        )
    if seen != known:
        with contextlib.suppress(OSError):  # a read-only copy is checked in full each time
            atomic_write_text(sp, json.dumps({"manifest": man_key, "files": seen}))


def verify(path: str | Path) -> list[str]:
    """Files whose checksum differs from the manifest (empty when the dataset is intact);
    every file is hashed."""
    path = Path(path)
    man = load_manifest(path, verify=False)
    bad = []
    for rel, sha in manifest_files(man).items():
        f = path / rel
        if not f.exists() or _file_sha(f) != sha:
            bad.append(rel)
    return sorted(set(bad))


def marker_tables(mans: dict[str, dict]):
    """:func:`marker_table` of several datasets, with a ``robot`` column."""
    import pandas as pd

    return pd.concat([marker_table(m).assign(robot=r) for r, m in mans.items()], ignore_index=True)


def marker_table(man: dict, splits=None):
    """One row per (image, marker) with truth, detection and label error (pandas DataFrame)."""
    import pandas as pd

    rows = []
    for s, recs in man["images"].items():
        if splits is not None and s not in splits:
            continue
        for r in recs:
            for m in r.get("markers", []):  # the unpaired split has none
                rows.append(
                    {
                        "split": s,
                        "image": r["id"],
                        "marker": m["name"],
                        "detected": m["detected"],
                        "eligible": m["eligible"],
                        "refined": m["refined"],
                        "err_px": m["err_px"],
                        "err_1x_px": m["err_1x_px"],
                        "corner_mean_offset_px": m["corner_mean_offset_px"],
                        "side_px": m["side_px"],
                        "normal_deg": m["normal_deg"],
                        "visible_frac": m["visible_frac"],
                        "u_true": m["uv_true"][0],
                        "v_true": m["uv_true"][1],
                    }
                )
    return pd.DataFrame(rows)
