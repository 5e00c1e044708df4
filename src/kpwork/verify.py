"""Compare a run's metrics with the committed reference run: ``make verify``.

``python -m kpwork.verify --profile smoke`` reads every ``<reports>/metrics/<stem>.json`` of the
last run in that profile and ``reference/<profile>/<stem>.json``, prints one row per metric
(stage, metric, reference, now, tolerance, pass) and exits 1 when any row fails, 0 when all
pass. ``--update --why "..."`` writes the reference of every stage that fails from the current
metrics instead (``--stage STEM``: that stage whatever it holds).

A reference file::

    {"stage": "01_camera_calibration", "profile": "smoke",
     "git_commit": "<commit of the run the values come from>", "date": "2025-01-31",
     "why": "<why the reference last changed>",
     "metrics": {"fx_rel_err": {"value": 0.0012, "tol_abs": 1e-09, "tol_rel": 1e-06},
                 "elapsed_s": {"value": 12.3, "check": false,
                               "note": "timing: reported, not compared"}}}

A metric passes when ``|now - ref| <= tol_abs + tol_rel * |ref|``; ``None`` (a non-finite
figure, see :meth:`kpwork.report.Stage.finish`) and NaN equal only ``None`` and NaN. A string
metric (a named choice) passes when it is equal. Timing metrics (:func:`is_timing`) measure
the machine, not the method: they are shown, never compared. Tolerance policy: a new metric
gets ``DEFAULT_TOL_ABS`` and ``DEFAULT_TOL_REL``, which ask for the same figure up to float
round-off; a metric known to move between runs of the same code gets a wider tolerance by
editing its entry, and ``--update`` keeps each entry's ``tol_abs``, ``tol_rel``, ``check``,
``tol_rel_xm``, ``check_xm`` and ``note``.

Another machine: the reference and each metrics doc record the machine that made them
(:func:`machine`: architecture and the vector instructions that numpy, OpenCV and torch
dispatch their kernels on). Where the run's machine is not the reference's, a figure is held
to ``tol_abs_xm`` + ``tol_rel_xm`` x |ref| (per entry; ``DEFAULT_TOL_ABS_XM`` and
``DEFAULT_TOL_REL_XM`` otherwise), and an entry with ``check_xm: false`` (a figure that a
last-digit change upstream sends elsewhere, such as a detector retrained on inpainted images
that moved by 1e-4) is shown, not compared. The defaults come from a measurement: the smoke
and default references, made on an AVX-512 CPU, against the same commit on an AVX2 CPU
(docs/findings/reproducibility.md). On an AVX-512 CPU the libraries are capped at AVX2
(:mod:`kpwork.isa`): its smoke figures are an AVX2 CPU's to the last bit, but it still reads
as another machine (its string ends in ``capped-at-avx2``), since longer trainings there moved.
A metric of the reference absent from the run,
a metric of the run absent from the reference, and a stage present on one side only fail.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from . import isa
from .fileio import atomic_write_text, repo_root, resolve

DEFAULT_TOL_ABS = 1e-9
DEFAULT_TOL_REL = 1e-6
# on another machine (docstring): the largest relative move measured between an AVX-512 and an
# AVX2 CPU was 3.2e-4 (03's learned fills), for every figure not downstream of a retraining
DEFAULT_TOL_ABS_XM = 1e-9
DEFAULT_TOL_REL_XM = 1e-3
TIMING_NOTE = "timing: reported, not compared"
# a metric that the reference lists and the run does not (or the other way round)
_ABSENT = object()


class VerifyError(ValueError):
    """A metrics or reference file that cannot be read or has the wrong shape."""


# a name ending in _s whose seconds are simulated or computed, not measured on the machine
# (filter_delay_s, vs_rise_s) or a rate (speed_deg_s): compared like any figure
_NOT_WALL_CLOCK = {
    "delay",
    "rise",
    "settling",
    "peak",
    "steady",
    "sim",
    "deg",
    "rad",
    "m",
    "cm",
    "mm",
    "px",
}


def is_timing(name: str) -> bool:
    """Whether a metric name is a wall-clock measurement of this machine.

    Timing: a name ending in ``_s`` (``elapsed_s``, ``train_s``, ``exemplar_s``) unless a word
    of it says the seconds are simulated or a rate (``filter_delay_s``, ``speed_deg_s``); any
    ``ms`` word (``solve_ms_p99``, ``passes_ms_clean_configured``); ``per_s`` and ``per_frame``
    (``pairs_per_s_panda``, ``inpaint_images_per_s_ns``, ``infer_ms_per_frame``);
    ``loop_hz`` (``loop_hz_pid``); an ``fps`` word (``pipeline_fps``); ``train_s``
    (``train_s_markers``); ``pair_time`` (``pair_time_s_panda``). A reference entry's
    ``check`` overrides this either way.
    """
    w = name.split("_")
    pairs = set(zip(w, w[1:], strict=False))
    return (
        (w[-1] == "s" and not _NOT_WALL_CLOCK & set(w[:-1]))
        or "ms" in w
        or "fps" in w
        or bool(
            pairs
            & {("per", "s"), ("per", "frame"), ("loop", "hz"), ("train", "s"), ("pair", "time")}
        )
    )


def machine() -> str:
    """The machine as the figures see it: ``"x86_64 avx2 fma avx sse4_2"``, the architecture
    and the vector instruction sets that numpy, OpenCV and torch dispatch on, followed by
    ``capped-at-avx2`` where :mod:`kpwork.isa` holds them to AVX2 (:func:`kpwork.isa.machine`)."""
    return isa.machine()


def _num(v) -> float | None:
    """A metric value as float, ``None`` for None and NaN."""
    if v is None or isinstance(v, bool):
        return None if v is None else float(v)
    v = float(v)
    return None if math.isnan(v) else v


def passes(ref, now, tol_abs: float = DEFAULT_TOL_ABS, tol_rel: float = DEFAULT_TOL_REL) -> bool:
    """``|now - ref| <= tol_abs + tol_rel * |ref|``; None/NaN equal only None/NaN; a string
    equals only itself."""
    if isinstance(ref, str) or isinstance(now, str):
        return ref == now
    ref, now = _num(ref), _num(now)
    if ref is None or now is None:
        return ref is None and now is None
    if ref == now:  # also +-inf against itself
        return True
    return abs(now - ref) <= tol_abs + tol_rel * abs(ref)


@dataclass(frozen=True)
class Row:
    """One metric of one stage: the reference, the run, the tolerance and the verdict."""

    stage: str
    metric: str
    reference: object  # float | None | _ABSENT
    now: object  # float | None | _ABSENT
    tol_abs: float | None  # None: not compared
    tol_rel: float | None
    ok: bool
    status: str  # pass | moved | timing | not compared | missing | not in reference | ...

    @property
    def tolerance(self) -> str:
        """The allowed difference as text: ``±2.1e-06`` or ``not compared``."""
        if self.tol_abs is None:
            return "not compared"
        ref = (
            _num(self.reference)
            if self.reference is not _ABSENT and not isinstance(self.reference, str)
            else None
        )
        return f"±{self.tol_abs + self.tol_rel * abs(ref or 0.0):.3g}"


def fmt(v) -> str:
    """A value for the table: ``-`` when absent, ``n/a`` for None/NaN, else 6 digits."""
    if v is _ABSENT:
        return "-"
    if isinstance(v, str):
        return v
    v = _num(v)
    return "n/a" if v is None else f"{v:.6g}"


# ---------------------------------------------------------------------- files
def reference_dir(profile: str) -> Path:
    """``reference/<profile>`` in the checkout."""
    return repo_root() / "reference" / profile


def default_metrics_dir(profile: str) -> Path:
    """Where the runner writes a profile's metrics: ``$KPWORK_REPORTS/metrics`` when set (the
    Makefile sets it per profile), else ``reports/metrics`` for the default profile and
    ``reports/<profile>/metrics`` for the others (the Makefile's ``REPORTS``)."""
    env = os.environ.get("KPWORK_REPORTS")
    if env:
        return resolve(env) / "metrics"
    return resolve("reports" if profile == "default" else f"reports/{profile}") / "metrics"


def _read_json(path: Path) -> dict:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise VerifyError(f"cannot read {path}: {e}") from e
    if not isinstance(doc, dict) or not isinstance(doc.get("metrics"), dict):
        raise VerifyError(f"{path} has no 'metrics' object")
    return doc


def _read_dir(folder: Path, what: str) -> dict[str, dict]:
    folder = Path(folder)
    if not folder.is_dir():
        raise VerifyError(f"no {what} folder {folder}")
    docs = {}
    for p in sorted(folder.glob("*.json")):
        doc = _read_json(p)
        if doc.get("stage", p.stem) != p.stem:
            raise VerifyError(f"{p} names stage {doc.get('stage')!r}, not {p.stem!r}")
        docs[p.stem] = doc
    return docs


def load_metrics(folder: Path, profile: str | None = None) -> dict[str, dict]:
    """Every ``<stem>.json`` metrics doc of a folder, by stem; a doc of another profile is
    an error (it would be compared with the wrong reference)."""
    docs = _read_dir(folder, "metrics")
    for stem, doc in docs.items():
        if profile is not None and doc.get("profile") != profile:
            raise VerifyError(
                f"{Path(folder) / (stem + '.json')} is a run of profile "
                f"{doc.get('profile')!r}, not {profile!r}"
            )
    return docs


def check_reference(doc: dict, source: str) -> dict:
    """Raise :class:`VerifyError` naming ``source`` and the metric when an entry is malformed."""
    for name, e in doc["metrics"].items():
        if not isinstance(e, dict) or "value" not in e:
            raise VerifyError(f"{source}: metric {name!r} needs an object with a 'value'")
        for k in ("tol_abs", "tol_rel", "tol_abs_xm", "tol_rel_xm"):
            t = e.get(k, 0.0)
            if isinstance(t, bool) or not isinstance(t, int | float) or not t >= 0:
                raise VerifyError(
                    f"{source}: metric {name!r} has {k}={t!r}; a tolerance is a number >= 0"
                )
        for k in ("check", "check_xm"):
            if not isinstance(e.get(k, True), bool):
                raise VerifyError(f"{source}: metric {name!r} has {k}={e[k]!r}; true or false")
    return doc


def load_reference(folder: Path) -> dict[str, dict]:
    """Every ``reference/<profile>/<stem>.json`` of a folder, by stem, checked."""
    docs = _read_dir(folder, "reference")
    return {s: check_reference(d, str(Path(folder) / f"{s}.json")) for s, d in docs.items()}


def read_reference_file(path: Path) -> dict:
    """One reference file, checked (errors name the file)."""
    if not Path(path).exists():
        raise VerifyError(f"no reference file {path}")
    return check_reference(_read_json(path), str(path))


# ---------------------------------------------------------------------- comparison
def _checked(name: str, entry: dict) -> bool:
    return bool(entry.get("check", not is_timing(name)))


def compare_stage(stage: str, doc: dict | None, ref: dict | None) -> list[Row]:
    """Rows of one stage: every metric of the reference, then those only the run has.

    ``doc`` is the run's metrics doc (``None``: the stage did not run), ``ref`` the reference
    doc (``None``: no reference for it). A missing side fails every row it would have had,
    timing rows excepted. A run on another machine than the reference's is held to the
    cross-machine tolerances (module docstring); its rows say "other machine".
    """
    if doc is None and ref is None:
        return []
    now = doc["metrics"] if doc is not None else {}
    refm = ref["metrics"] if ref is not None else {}
    other = (
        doc is not None and ref is not None and doc.get("machine", machine()) != ref.get("machine")
    )
    rows = []
    for name, e in refm.items():
        if not _checked(name, e) or (other and not e.get("check_xm", True)):
            v = now.get(name, _ABSENT)
            if _checked(name, e):
                status = "not compared (other machine)"
            else:
                status = "timing" if is_timing(name) else "not compared"
            rows.append(
                Row(
                    stage,
                    name,
                    e["value"],
                    v,
                    None,
                    None,
                    True,
                    status if doc is not None else "stage not run",
                )
            )
            continue
        if other:
            ta = float(e.get("tol_abs_xm", max(DEFAULT_TOL_ABS_XM, e.get("tol_abs", 0.0))))
            tr = float(e.get("tol_rel_xm", max(DEFAULT_TOL_REL_XM, e.get("tol_rel", 0.0))))
        else:
            ta = float(e.get("tol_abs", DEFAULT_TOL_ABS))
            tr = float(e.get("tol_rel", DEFAULT_TOL_REL))
        if name not in now:
            rows.append(
                Row(
                    stage,
                    name,
                    e["value"],
                    _ABSENT,
                    ta,
                    tr,
                    False,
                    "missing" if doc is not None else "stage not run",
                )
            )
            continue
        ok = passes(e["value"], now[name], ta, tr)
        status = "pass" if ok else "moved"
        rows.append(
            Row(
                stage,
                name,
                e["value"],
                now[name],
                ta,
                tr,
                ok,
                f"{status}, other machine" if other else status,
            )
        )
    for name, v in now.items():
        if name in refm:
            continue
        if is_timing(name):
            rows.append(Row(stage, name, _ABSENT, v, None, None, True, "timing"))
        else:
            rows.append(
                Row(
                    stage,
                    name,
                    _ABSENT,
                    v,
                    None,
                    None,
                    False,
                    "not in reference" if ref is not None else "no reference",
                )
            )
    return rows


def compare(
    docs: dict[str, dict], refs: dict[str, dict], stages: list[str] | None = None
) -> list[Row]:
    """Rows of every stage on either side (or of ``stages`` only), in stem order."""
    names = sorted(set(docs) | set(refs)) if stages is None else list(stages)
    return [r for s in names for r in compare_stage(s, docs.get(s), refs.get(s))]


def format_table(rows: list[Row], failures_only: bool = False) -> str:
    """Fixed-width text table: stage, metric, reference, now, tolerance, pass."""
    shown = [r for r in rows if not (failures_only and r.ok)]
    head = ("stage", "metric", "reference", "now", "tolerance", "pass")
    cells = [head] + [
        (
            r.stage,
            r.metric,
            fmt(r.reference),
            fmt(r.now),
            r.tolerance,
            ("ok" if r.status == "pass" else r.status.replace("pass, ", "ok, "))
            if r.ok
            else f"FAIL ({r.status})",
        )
        for r in shown
    ]
    w = [max(len(c[i]) for c in cells) for i in range(len(head))]
    lines = ["  ".join(c[i].ljust(w[i]) for i in range(len(head))).rstrip() for c in cells]
    lines.insert(1, "  ".join("-" * x for x in w))
    n_bad = sum(not r.ok for r in rows)
    lines.append(
        f"{len(rows)} metrics, {n_bad} failed" if n_bad else f"{len(rows)} metrics, all pass"
    )
    return "\n".join(lines)


# ---------------------------------------------------------------------- update
def reference_from(doc: dict, old: dict | None, why: str, date: str | None = None) -> dict:
    """A reference doc holding ``doc``'s metric values; each entry of ``old`` keeps its
    tolerances, ``check`` and ``note`` (only ``value`` changes); new metrics get the policy's
    defaults, timing metrics ``check: false``."""
    if not why or not why.strip():
        raise VerifyError("a reference update needs a reason (--why)")
    oldm = (old or {}).get("metrics", {})
    metrics = {}
    for name, v in doc["metrics"].items():
        prev = oldm.get(name)
        v = v if isinstance(v, str) else _num(v)
        if prev is not None:
            entry = {k: x for k, x in prev.items() if k != "value"}
            metrics[name] = {"value": v, **entry}
        elif is_timing(name):
            metrics[name] = {"value": v, "check": False, "note": TIMING_NOTE}
        else:
            metrics[name] = {"value": v, "tol_abs": DEFAULT_TOL_ABS, "tol_rel": DEFAULT_TOL_REL}
    return {
        "stage": doc["stage"],
        "profile": doc.get("profile"),
        "git_commit": doc.get("git_commit", "unknown"),
        "machine": doc.get("machine", machine()),
        "date": date or dt.datetime.now(dt.timezone.utc).date().isoformat(),
        "why": why.strip(),
        "metrics": metrics,
    }


def update(
    docs: dict[str, dict], ref_dir: Path, why: str, stages: list[str] | None = None
) -> list[Path]:
    """Write ``ref_dir/<stem>.json`` from the metrics docs; returns the files written.

    Without ``stages``, only the stages whose run fails verification (a figure moved, a metric
    came or went, no reference yet) are written, so an update names the stages it changes;
    ``stages`` writes those whatever they hold. Existing tolerances are kept
    (:func:`reference_from`).
    """
    ref_dir = Path(ref_dir)
    missing = [s for s in stages or [] if s not in docs]
    if missing:
        raise VerifyError(f"no metrics for {missing} to update the reference from")
    written = []
    for s in sorted(docs) if stages is None else list(stages):
        path = ref_dir / f"{s}.json"
        old = read_reference_file(path) if path.exists() else None
        if stages is None and old is not None and all(r.ok for r in compare_stage(s, docs[s], old)):
            continue
        new = reference_from(docs[s], old, why)
        atomic_write_text(path, json.dumps(new, indent=2) + "\n")
        written.append(path)
    return written


# ---------------------------------------------------------------------- CLI
def main(argv: list[str] | None = None) -> int:
    from .params import PROFILES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default", choices=PROFILES)
    ap.add_argument(
        "--metrics",
        default=None,
        help="folder of <stem>.json metrics (default: the runner's reports folder)",
    )
    ap.add_argument("--reference", default=None, help="folder (default: reference/<profile>)")
    ap.add_argument("--stage", action="append", default=None, help="only this stage (repeatable)")
    ap.add_argument("--failures", action="store_true", help="print only the failing rows")
    ap.add_argument(
        "--update",
        action="store_true",
        help="write the reference from the current metrics (keeps tolerances)",
    )
    ap.add_argument("--why", default=None, help="reason recorded with --update (required)")
    a = ap.parse_args(argv)
    mdir = resolve(a.metrics) if a.metrics else default_metrics_dir(a.profile)
    rdir = resolve(a.reference) if a.reference else reference_dir(a.profile)
    try:
        docs = load_metrics(mdir, a.profile)
        if a.update:
            if not a.why or not a.why.strip():
                print(
                    'kpwork.verify: --update needs --why "<why the figures changed>"',
                    file=sys.stderr,
                )
                return 2
            written = update(docs, rdir, a.why, a.stage)
            for p in written:
                print(f"kpwork.verify: wrote {p}")
            if not written:
                print(
                    f"kpwork.verify: every stage of {mdir} matches {rdir}; nothing written "
                    "(--stage STEM rewrites one anyway)"
                )
            return 0
        refs = load_reference(rdir) if rdir.is_dir() else {}
    except VerifyError as e:
        print(f"kpwork.verify: {e}", file=sys.stderr)
        return 2
    rows = compare(docs, refs, a.stage)
    print(f"metrics {mdir}\nreference {rdir}")
    print(format_table(rows, a.failures))
    bad = [r for r in rows if not r.ok]
    if not refs:
        print(
            f"kpwork.verify: no reference in {rdir}; write it from this run with "
            f'python -m kpwork.verify --profile {a.profile} --update --why "..."',
            file=sys.stderr,
        )
    elif bad:
        print(
            f"kpwork.verify: {len(bad)} metric(s) differ from the reference. If the change is "
            f"meant, update it in the same commit: python -m kpwork.verify --profile "
            f'{a.profile} --update --why "..."',
            file=sys.stderr,
        )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
