"""Figures, tables and the metrics contract; the index of every stage beside the papers.

A notebook opens a :class:`Stage` in its setup cell and closes it with :meth:`Stage.finish`,
which writes ``reports/metrics/<stem>.json``:
``{"stage", "profile", "git_commit", "params", "elapsed_s", "metrics": {name: number}}``.
:func:`build_index` collects those files into ``reports/index.html`` with each metric beside
its paper anchor and target from ``assets/anchors.yaml``.
"""

from __future__ import annotations

import contextlib
import html
import json
import math
import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np
import yaml

from .fileio import atomic_write_bytes, atomic_write_text, repo_root, reports_dir
from .params import Params

_ANCHORS = Path(__file__).parent / "assets" / "anchors.yaml"


def git_commit() -> str:
    """The checkout's commit (``+dirty`` when tracked files differ), or ``unknown``."""
    try:
        root = repo_root()
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout
        return (sha + ("+dirty" if dirty.strip() else "")) if sha else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def profile() -> str:
    """The profile the runner set (``KPWORK_PROFILE``), else ``interactive``."""
    return os.environ.get("KPWORK_PROFILE", "interactive")


class Stage:
    """Bookkeeping of one notebook run: timing, figures, metrics file."""

    def __init__(self, stem: str, params: Params) -> None:
        self.stem = stem
        self.params = params
        self.t0 = time.perf_counter()
        self.commit = git_commit()
        self.figures: list[Path] = []

    def describe(self) -> str:
        """One paragraph of provenance for the setup cell's output."""
        import cv2
        import scipy

        return (
            f"stage {self.stem} | profile {profile()} | commit {self.commit} | "
            f"python {platform.python_version()} | numpy {np.__version__} | "
            f"scipy {scipy.__version__} | opencv {cv2.__version__} | params from "
            f"{self.params.source}"
        )

    def figure(self, fig, name: str) -> Path:
        """Save a matplotlib figure as ``reports/figures/<stem>_<name>.png``."""
        import io

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
        path = atomic_write_bytes(
            reports_dir() / "figures" / f"{self.stem}_{name}.png", buf.getvalue()
        )
        self.figures.append(path)
        return path

    def finish(self, metrics: dict[str, float]) -> dict:
        """Write the metrics file atomically and return its content.

        A metric is a number (a non-finite one is written as ``None``) or a short string that
        names a choice (``motor_rate_source``); the doc records the machine that measured them
        (:func:`kpwork.verify.machine`: float figures may differ in their last digits on a CPU
        with other vector instructions)."""
        from .verify import machine

        clean = {}
        for k, v in metrics.items():
            if isinstance(v, str):
                clean[k] = v
                continue
            v = float(v)
            clean[k] = v if math.isfinite(v) else None
        doc = {
            "stage": self.stem,
            "profile": profile(),
            "git_commit": self.commit,
            "machine": machine(),
            "params": self.params.as_dict(),
            "elapsed_s": round(time.perf_counter() - self.t0, 3),
            "peak_rss_mib": peak_rss_mib(),
            "metrics": clean,
        }
        doc["metrics"]["elapsed_s"] = doc["elapsed_s"]
        # kpwork.run names a folder of its own (the run in progress): the metrics file,
        # what make takes for the stage being done, appears only when the whole run has
        mdir = os.environ.get("KPWORK_METRICS_DIR")
        atomic_write_text(
            (Path(mdir) if mdir else reports_dir() / "metrics") / f"{self.stem}.json",
            json.dumps(doc, indent=2),
        )
        return doc


def peak_rss_mib() -> dict[str, int]:
    """The peak resident memory so far of this process (the notebook's kernel) and of the
    largest of its finished child processes (the stage's workers), in MiB: what a machine
    must hold for the stage.

    The process's own peak is the kernel's ``VmHWM`` where ``/proc`` has it: ``ru_maxrss``
    carries over the resident size of the process that forked it (Linux keeps the larger of
    the pre-``exec`` image and the new one), so a kernel started from a big parent would read
    the parent's size. ``ru_maxrss`` (KiB on Linux) is the fallback, and the only source for
    children."""
    import resource

    def mib(who: int) -> int:
        return round(resource.getrusage(who).ru_maxrss / 1024)

    process = mib(resource.RUSAGE_SELF)
    try:
        with open("/proc/self/status") as f:
            hwm = [int(line.split()[1]) for line in f if line.startswith("VmHWM:")]
        if hwm:
            process = round(hwm[0] / 1024)
    except OSError:
        pass
    return {"process": process, "largest_child": mib(resource.RUSAGE_CHILDREN)}


#: what an anchor is (``kind`` in anchors.yaml, whose header documents the schema)
ANCHOR_KINDS = ("comparable", "context", "workbook")
#: the kinds whose target is judged pass/fail: a comparable paper figure, or the workbook's own
#: bar where the seed reports nothing; a context anchor is shown, never judged
JUDGED_KINDS = ("comparable", "workbook")
SEEDS = ("000", "001", "002", "003", "004")
_ANCHOR_KEYS = {"seed", "source", "kind", "reason", "paper", "target", "target_from"}
_TARGET_OPS = ("<=", ">=", "<", ">", "==")


class AnchorError(ValueError):
    """anchors.yaml does not follow its schema; the message names the stage and metric."""


def _parse_target(target: str) -> tuple[str, float]:
    op, _, num = str(target).strip().partition(" ")
    if op not in _TARGET_OPS:
        raise ValueError(f"operator {op!r} not one of {', '.join(_TARGET_OPS)}")
    return op, float(num)


def validate_anchors(doc, path: Path | str = _ANCHORS) -> dict:
    """``doc`` (anchors.yaml as loaded) if every entry follows the schema in the file's
    header, else :class:`AnchorError` naming the file, the stage and the metric."""
    name = Path(path).name
    if not isinstance(doc, dict):
        raise AnchorError(f"{name}: expected a mapping of stages, got {type(doc).__name__}")
    for stage, metrics in doc.items():
        if not isinstance(metrics, dict):
            raise AnchorError(f"{name}: stage {stage}: expected a mapping of metrics")
        for metric, spec in metrics.items():
            where = f"{name}: stage {stage}, metric {metric}"
            if not isinstance(spec, dict):
                raise AnchorError(f"{where}: expected a mapping, got {spec!r}")
            unknown = sorted(set(spec) - _ANCHOR_KEYS)
            if unknown:
                raise AnchorError(f"{where}: unknown field(s) {', '.join(unknown)}")
            missing = [
                k
                for k in ("seed", "source", "kind", "reason")
                if not str(spec.get(k) or "").strip()
            ]
            if missing:
                raise AnchorError(f"{where}: missing {', '.join(missing)}")
            seed, kind = str(spec["seed"]), spec["kind"]
            if seed not in (*SEEDS, "none"):
                raise AnchorError(
                    f"{where}: unknown seed {spec['seed']!r} (one of {', '.join(SEEDS)}, or none)"
                )
            if kind not in ANCHOR_KINDS:
                raise AnchorError(
                    f"{where}: unknown kind {kind!r} (one of {', '.join(ANCHOR_KINDS)})"
                )
            if seed == "none" and kind != "workbook":
                raise AnchorError(
                    f"{where}: kind {kind} needs a seed (seed none is for workbook quantities)"
                )
            if kind != "workbook" and not str(spec.get("paper") or "").strip():
                raise AnchorError(f"{where}: a {kind} anchor needs the paper's figure")
            if spec.get("target") is not None:
                try:
                    _parse_target(spec["target"])
                except ValueError as e:
                    raise AnchorError(f"{where}: target {spec['target']!r}: {e}") from None
    return doc


def anchors(path: Path | str | None = None) -> dict:
    """anchors.yaml (or ``path``), validated: ``{stage: {metric: spec}}``."""
    path = Path(path or _ANCHORS)
    with open(path) as f:
        return validate_anchors(yaml.safe_load(f) or {}, path)


def anchor_counts(a: dict | None = None) -> dict[str, int]:
    """How many anchors of each kind: ``anchors_comparable``, ``anchors_context``,
    ``anchors_workbook``."""
    a = anchors() if a is None else a
    out = {f"anchors_{k}": 0 for k in ANCHOR_KINDS}
    for metrics in a.values():
        for spec in metrics.values():
            out[f"anchors_{spec['kind']}"] += 1
    return out


def anchor_source(spec: dict) -> str:
    """Where an anchor comes from, in words: ``seed 002 Table 4.1``."""
    if not spec:
        return ""
    seed = str(spec.get("seed", ""))
    return spec.get("source", "") if seed in ("", "none") else f"seed {seed} {spec['source']}"


def judge(value: float | None, spec: dict) -> bool | None:
    """Whether ``value`` meets the anchor's target, or None where nothing is judged: no
    target, no value, or a context anchor (a paper figure under other conditions)."""
    if not spec or spec.get("kind") not in JUDGED_KINDS:
        return None
    return check_target(value, spec.get("target"))


def check_target(value: float | None, target: str | None) -> bool | None:
    """Whether ``value`` meets a target such as ``"<= 0.002"`` or ``">= 0.95"``."""
    if value is None or not target:
        return None
    op, x = _parse_target(target)
    return {"<=": value <= x, ">=": value >= x, "<": value < x, ">": value > x, "==": value == x}[
        op
    ]


def comparison_table(doc: dict):
    """DataFrame of one stage's metrics beside their anchors (for the notebook's last cell).
    ``meets`` is judged for comparable and workbook anchors only; a context anchor's row has
    ``meets`` None (its paper figure is not a target)."""
    import pandas as pd

    a = anchors().get(doc["stage"], {})
    rows = []
    for k, v in doc["metrics"].items():
        spec = a.get(k, {})
        rows.append(
            {
                "metric": k,
                "value": v,
                "kind": spec.get("kind"),
                "target": spec.get("target"),
                "meets": judge(v, spec),
                "paper": spec.get("paper"),
                "source": anchor_source(spec) or None,
                "reason": spec.get("reason"),
            }
        )
    return pd.DataFrame(rows)


def _verify_module():
    """:mod:`kpwork.verify`, imported by name: only the index uses it, and a static import
    here would make every stage depend on verify.py (``kpwork.deps`` follows the imports of
    report.py, which every notebook imports), rerunning them all when it changes."""
    import importlib

    return importlib.import_module("kpwork.verify")


def _verify_rows(doc: dict, refs: dict) -> tuple[dict, str | None]:
    """The reference comparison of one metrics doc: ``{metric: verify.Row}`` and an error
    text when its reference cannot be read (the index still shows the run)."""
    verify = _verify_module()
    prof, stage = doc.get("profile", ""), doc["stage"]
    if prof not in refs:
        try:
            d = verify.reference_dir(prof)
            refs[prof] = verify.load_reference(d) if prof and d.is_dir() else {}
        except verify.VerifyError as e:
            refs[prof] = e
    if isinstance(refs[prof], Exception):
        return {}, str(refs[prof])
    rows = verify.compare_stage(stage, doc, refs[prof].get(stage))
    return {r.metric: r for r in rows}, None


def _verify_cells(row, error: str | None) -> str:
    """The reference, tolerance and pass cells of one index row."""
    verify = _verify_module()
    if row is None:
        return f"<td></td><td></td><td class='bad'>{html.escape(error or '')}</td>"
    cls = "" if row.status in ("timing", "not compared") else ("ok" if row.ok else "bad")
    verdict = ("pass" if row.status == "pass" else row.status) if row.ok else f"FAIL ({row.status})"
    return (
        f"<td>{verify.fmt(row.reference)}</td><td>{html.escape(row.tolerance)}</td>"
        f"<td class='{cls}'>{html.escape(verdict)}</td>"
    )


def build_index(out: Path | None = None) -> Path:
    """Write ``reports/index.html``: every metric of every stage beside its paper anchor and
    its value in the committed reference run (``reference/<profile>/<stem>.json``, compared by
    :mod:`kpwork.verify`, as ``make verify`` does)."""
    rdir = reports_dir()
    out = out or rdir / "index.html"
    docs = []
    for p in sorted((rdir / "metrics").glob("*.json")):
        try:
            docs.append(json.loads(p.read_text()))
        except json.JSONDecodeError:
            continue
    a = anchors()
    refs: dict = {}
    rows = []
    for d in docs:
        stage_anchors = a.get(d["stage"], {})
        link = f'<a href="{html.escape(d["stage"])}.html">{html.escape(d["stage"])}</a>'
        vrows, verr = _verify_rows(d, refs)
        # metrics the reference lists and the run lacks get a row too: they fail verification
        names = [*d["metrics"], *(k for k in vrows if k not in d["metrics"])]
        for k in names:
            v = d["metrics"].get(k)
            spec = stage_anchors.get(k, {})
            kind = spec.get("kind", "")
            ok = judge(v, spec)
            cls = {True: "ok", False: "bad", None: "context" if kind == "context" else ""}[ok]
            val = (
                ("missing" if k not in d["metrics"] else "n/a")
                if v is None
                else v
                if isinstance(v, str)
                else f"{v:.6g}"
            )
            rows.append(
                f"<tr><td>{link}</td><td>{html.escape(k)}</td><td class='{cls}'>{val}</td>"
                f"{_verify_cells(vrows.get(k), verr or 'no reference')}"
                f"{_target_cell(spec)}"
                f"<td class='kind-{html.escape(kind)}'>{html.escape(kind)}</td>"
                f"<td>{html.escape(str(spec.get('paper', '')))}</td>"
                f"<td>{html.escape(anchor_source(spec))}</td>"
                f"<td>{html.escape(str(spec.get('reason', '')))}</td>"
                f"<td>{html.escape(d.get('profile', ''))}</td></tr>"
            )
    body = "\n".join(rows) or "<tr><td colspan=12>no metrics yet: run make reproduce</td></tr>"
    run_html = _run_summary(rdir)
    counts = anchor_counts(a)
    counts_html = (
        "<p>Anchors in anchors.yaml: <b id='anchors_comparable'>"
        f"{counts['anchors_comparable']}</b> comparable (anchors_comparable), "
        f"<b id='anchors_context'>{counts['anchors_context']}</b> context (anchors_context), "
        f"<b id='anchors_workbook'>{counts['anchors_workbook']}</b> workbook only "
        "(anchors_workbook).</p>"
    )
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>kpwork results</title>
<style>body{{font-family:sans-serif;margin:2em}} table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:4px 8px;text-align:left}} .ok{{background:#d8f5d0}}
.bad{{background:#f8d0d0}} .context{{font-style:italic}} .kind-context{{color:#666}}
</style></head><body>
<h1>kpwork: every metric beside the papers</h1>
<p>Each row is measured by the stage's notebook (link: its rendered report). Kind (from
src/kpwork/assets/anchors.yaml): <i>comparable</i>, the seed reports this quantity under our
conditions; <i>context</i>, the seed's figure is for other conditions or another quantity (real
robot against synthetic images, moving against static), shown beside ours and never judged;
<i>workbook</i>, the seed reports no figure and the target is the workbook's own bar. Green:
meets the target; red: does not; only comparable and workbook rows are judged.</p>
{counts_html}
<p>Reference, tolerance, verify: the committed reference run of the profile
(reference/&lt;profile&gt;/&lt;stem&gt;.json) and whether this run reproduces it within the
tolerance, as <code>make verify</code> checks; timings are shown, never compared.</p>
{run_html}
<table><tr><th>stage</th><th>metric</th><th>value</th><th>reference</th><th>tolerance</th>
<th>verify</th><th>target</th><th>kind</th><th>paper</th><th>source</th><th>reason</th>
<th>profile</th></tr>
{body}
</table></body></html>
"""
    atomic_write_text(out, page)
    return out


def _target_cell(spec: dict) -> str:
    """The target cell: the bar, the issue it comes from, and "not judged" for a context
    anchor's bar."""
    target = spec.get("target")
    if target is None:
        return "<td></td>"
    text = html.escape(str(target))
    if spec.get("target_from"):
        text += f" <small>({html.escape(str(spec['target_from']))})</small>"
    if spec.get("kind") == "context":
        text += " <small>(not judged: context)</small>"
    return f"<td>{text}</td>"


def _run_summary(rdir: Path) -> str:
    """A paragraph and table of the last ``make reproduce`` (``run.json``), or nothing."""
    try:
        run = json.loads((rdir / "run.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return ""
    stages = "".join(
        f"<tr><td>{html.escape(k)}</td><td>{v:.0f}</td></tr>"
        for k, v in run.get("stages_run", {}).items()
    )
    return (
        f"<p>The last <code>make reproduce</code> ({html.escape(run['profile'])} profile, "
        f"commit {html.escape(run['git_commit'][:12])}, started {html.escape(run['started'])}"
        f", {run['cpus']} CPUs) took <b>{run['wall_s']:.0f} s</b> of wall time; the stages "
        f"it ran took (s):</p><table><tr><th>stage</th><th>elapsed_s</th></tr>{stages}"
        "</table><p></p>"
    )


def record_run(started: float, out: Path | None = None) -> dict:
    """Write ``<reports>/run.json``: the wall time of the ``make reproduce`` that started at
    ``started`` (epoch seconds) and ends now, the stages it ran (metrics files written since)
    and their own ``elapsed_s``; :func:`build_index` shows it."""
    rdir = reports_dir()
    ran = {}
    for p in sorted((rdir / "metrics").glob("*.json")):
        if p.stat().st_mtime >= started:
            with contextlib.suppress(json.JSONDecodeError, KeyError):
                ran[p.stem] = json.loads(p.read_text())["elapsed_s"]
    doc = {
        "profile": profile_of(rdir),
        "git_commit": git_commit(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started)),
        "wall_s": round(time.time() - started, 1),
        "stages_run": ran,
        "cpus": os.cpu_count(),
        "machine": platform.processor() or platform.machine(),
    }
    atomic_write_text(out or rdir / "run.json", json.dumps(doc, indent=2))
    return doc


def profile_of(rdir: Path) -> str:
    """The profile whose reports ``rdir`` holds (the Makefile's layout: reports/ for default,
    reports/<profile>/ for the others)."""
    return rdir.name if rdir.parent.name == "reports" else "default"


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="write reports/index.html")
    ap.add_argument(
        "--started",
        type=float,
        default=None,
        help="epoch seconds a make reproduce started: record its wall time first",
    )
    a = ap.parse_args(argv)
    if a.started is not None:
        doc = record_run(a.started)
        print(
            f"kpwork: reproduce ({doc['profile']}) took {doc['wall_s']:.0f} s, "
            f"{len(doc['stages_run'])} stages run"
        )
    print(build_index())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


# ---------------------------------------------------------------------- figure helpers
def image_grid(
    images: list[np.ndarray],
    titles: list[str] | None = None,
    points: list[np.ndarray | None] | None = None,
    cols: int = 4,
    width_in: float = 14.0,
):
    """Matplotlib figure of images in a grid, optionally with (N, 2) pixel points on each."""
    import matplotlib.pyplot as plt

    n = len(images)
    cols = max(1, min(cols, n))
    rows = int(math.ceil(n / cols))
    h, w = images[0].shape[:2]
    fig, axes = plt.subplots(
        rows, cols, figsize=(width_in, width_in / cols * h / w * rows), squeeze=False
    )
    for ax in axes.ravel():
        ax.axis("off")
    for i, img in enumerate(images):
        ax = axes.ravel()[i]
        ax.imshow(img, cmap="gray" if img.ndim == 2 else None)
        if points is not None and points[i] is not None and len(points[i]):
            ax.plot(points[i][:, 0], points[i][:, 1], "r+", ms=4, mew=0.8)
        if titles:
            ax.set_title(titles[i], fontsize=8)
    fig.tight_layout()
    return fig


def line_plot(
    df,
    x: str,
    ys: list[str],
    xlabel: str,
    ylabel: str,
    title: str = "",
    logy: bool = False,
    ax=None,
):
    """Mean (line) and spread (min-max band) of columns ``ys`` of ``df`` grouped by ``x``."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 3.6))
    g = df.groupby(x)
    for y in ys:
        m = g[y].mean()
        ax.plot(m.index, m.values, "o-", label=y)
        ax.fill_between(m.index, g[y].min().values, g[y].max().values, alpha=0.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logy:
        ax.set_yscale("log")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax
