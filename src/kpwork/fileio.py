"""Atomic file writes and the workbook's path roots.

Every output of a stage goes through these helpers so that a crash never leaves a
half-written file that a later stage would accept: content is written to a temporary file in
the destination folder and renamed into place (``os.replace`` is atomic on POSIX).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

# The make target that runs each stage (the Makefile's names; tests/test_faults.py checks the
# two agree), so that an error about a stage's missing or broken output says how to remake it.
MAKE_TARGETS = {
    "01_camera_calibration": "calibration",
    "02_synthetic_pairs": "pairs",
    "03_inpainting": "inpaint",
    "04_train_keypoints": "keypoints",
    "05_pose_recovery": "pose",
    "06_solvepnp_failure": "solvepnp",
    "07_control_simulation": "control",
    "08_operator_localisation": "operator",
    "09_keypoint_discovery": "discovery",
}


def remake_hint(stem: str, profile: str | None = None) -> str:
    """``"stage 02_synthetic_pairs (`make pairs PROFILE=smoke`)"``: who makes an output and
    the command that remakes it."""
    target = MAKE_TARGETS.get(stem)
    if target is None:
        return f"stage {stem}"
    prof = f" PROFILE={profile}" if profile else ""
    return f"stage {stem} (`make {target}{prof}`)"


def repo_root() -> Path:
    """The workbook's root folder (holds ``pyproject.toml``).

    ``KPWORK_ROOT`` overrides it; otherwise the checkout that holds this package (editable
    install), else the nearest parent of the current directory with a ``pyproject.toml``.
    Relative paths in params are resolved against it, so a notebook opened in JupyterLab from
    ``notebooks/`` reads the same files as one executed by ``make`` from the root.
    """
    env = os.environ.get("KPWORK_ROOT")
    if env:
        return Path(env).resolve()
    here = Path(__file__).resolve().parents[2]
    if (here / "pyproject.toml").exists() and (here / "src" / "kpwork").exists():
        return here
    for p in [Path.cwd(), *Path.cwd().parents]:
        if (p / "pyproject.toml").exists():
            return p
    return Path.cwd()


def resolve(path: str | os.PathLike) -> Path:
    """Absolute path; a relative one is taken relative to :func:`repo_root`."""
    p = Path(path)
    return p if p.is_absolute() else repo_root() / p


def reports_dir(profile: str | None = None) -> Path:
    """Where executed notebooks, figures and metrics go: ``KPWORK_REPORTS`` when set (the
    Makefile and the runner set it), else ``reports/`` for the default profile,
    ``reports/<profile>/`` for another, and ``reports/interactive/`` for a notebook run by
    hand in JupyterLab, so that such a run never stands in for a stage ``make`` ran."""
    env = os.environ.get("KPWORK_REPORTS")
    if env:
        return resolve(env)
    if profile is None:
        return resolve("reports/interactive")
    return resolve("reports" if profile == "default" else f"reports/{profile}")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = resolve(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            os.fchmod(f.fileno(), 0o644)  # mkstemp's 0600 would hide reports from others
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Build a folder under a temporary name; on success it replaces ``path`` whole.

    On an exception the temporary folder is removed and ``path`` is left as it was.
    """
    path = resolve(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    tmp.chmod(0o755)  # mkdtemp's 0700 would hide the data from others
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if path.exists():
        old = path.with_name(f".{path.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(path, old)
    os.replace(tmp, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
