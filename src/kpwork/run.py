"""Execute one stage notebook: validate its params, run it with papermill, render HTML.

``python -m kpwork.run 01_camera_calibration --profile default``

The YAML is validated before a kernel starts, so a typo stops the run at once with a message
naming the key, the value and the file, and nothing on disk changes.

What a run leaves in the reports folder (``reports/``, ``reports/<profile>/`` or
``$KPWORK_REPORTS``): only a complete run leaves ``<stem>.ipynb``, ``<stem>.html`` and
``metrics/<stem>.json`` (the file ``make`` takes for the stage being done).

- **Starting**, a run withdraws the stage's previous report: ``<stem>.ipynb``,
  ``<stem>.html``, ``metrics/<stem>.json`` and ``figures/<stem>_*.png`` are deleted, since
  the run is about to replace the data they describe; a run that then fails cannot leave an
  older run's report standing as its result. It also empties ``.partial/<stem>/`` and deletes
  the hidden ``.<stem>.*.ipynb`` that runners before this one left on a kill.
- **While it runs**, papermill writes the executed notebook, cell by cell, to
  ``.partial/<stem>/<stem>.ipynb``, a hidden folder no report or reader looks in. The
  kernel's stderr (tqdm's progress bars, warnings) is echoed on the runner's stderr as it
  comes; the executed notebook keeps it, the HTML leaves it out.
- **A complete run**: the notebook's last cell writes its metrics file into
  ``.partial/<stem>/`` (``KPWORK_METRICS_DIR``, set for the kernel); the runner renders the
  HTML there
  (:mod:`kpwork.report_html`: the question, a results block from the metrics file, the params
  as one table, code folded), then moves into place the HTML, the notebook and, last, the
  metrics file (files 0644, the reports, figures and metrics folders 0755). It deletes an
  older ``<stem>.failed.ipynb``.
- **A failed run** (an error in a cell, ``KeyboardInterrupt``, ``SIGTERM`` or ``SIGHUP``,
  which the runner turns into ``KeyboardInterrupt`` while the notebook runs) moves the
  executed notebook, up to the failing cell, to ``<stem>.failed.ipynb`` for debugging (never
  rendered to HTML) and deletes any metrics file the kernel wrote. Figures it saved before it
  failed stay in ``figures/``, shown in that notebook.
- **A run killed outright** (``SIGKILL``) cleans nothing: its notebook stays in
  ``.partial/<stem>/`` until the stage's next run, its kernel exits within a second of losing
  its parent (ipykernel's parent poller) and the kernel's workers with the kernel
  (:mod:`kpwork.parallel`). Its metrics file, if the last cell ran, is in ``.partial/``
  too, so ``make`` never takes a killed run for a finished stage.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

from . import params as params_mod
from .fileio import atomic_write_text, repo_root, reports_dir

#: the folder, inside the reports folder, that holds each stage's run in progress
PARTIAL = ".partial"


def notebook_path(stem: str) -> Path:
    """The notebook a stage runs: ``notebooks/<stem>.ipynb``."""
    return repo_root() / "notebooks" / f"{stem}.ipynb"


def _unlink(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        path.unlink()


def _withdraw(rdir: Path, stem: str) -> Path:
    """Delete the stage's previous report and its run leftovers; return an empty partial
    folder for this run."""
    for p in (rdir / f"{stem}.ipynb", rdir / f"{stem}.html", rdir / "metrics" / f"{stem}.json"):
        _unlink(p)
    for p in (rdir / "figures").glob(f"{stem}_*.png"):
        _unlink(p)
    for p in rdir.glob(f".{stem}.*.ipynb"):  # the temporary notebooks of earlier runners
        _unlink(p)
    part = rdir / PARTIAL / stem
    shutil.rmtree(part, ignore_errors=True)
    part.mkdir(parents=True, exist_ok=True)
    return part


@contextlib.contextmanager
def _signals_interrupt():
    """While the notebook runs, SIGTERM and SIGHUP raise KeyboardInterrupt (as Ctrl-C does), so
    a terminated run cleans up like a failed one; the handlers are restored afterwards. Only
    the main thread can take signals; elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")

    old = {s: signal.signal(s, interrupt) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def run_stage(stem: str, profile: str = "default", params_file: str | Path | None = None) -> Path:
    """Run ``notebooks/<stem>.ipynb``; returns the path of the executed notebook."""
    import nbformat
    import papermill as pm

    from . import report_html

    P = params_mod.load(stem, params_file, profile=profile)  # raises ParamsError first
    root = repo_root()
    nb_in = notebook_path(stem)
    if not nb_in.exists():
        raise FileNotFoundError(f"no notebook {nb_in}")
    rdir = reports_dir(profile)
    rdir.mkdir(parents=True, exist_ok=True)
    os.environ["KPWORK_PROFILE"] = profile
    os.environ["KPWORK_REPORTS"] = str(rdir)
    part = _withdraw(rdir, stem)
    tmp = part / f"{stem}.ipynb"
    metrics = rdir / "metrics" / f"{stem}.json"
    tmp_metrics = part / f"{stem}.json"  # the notebook's last cell writes it here
    failed = rdir / f"{stem}.failed.ipynb"
    old_mdir = os.environ.get("KPWORK_METRICS_DIR")
    os.environ["KPWORK_METRICS_DIR"] = str(part)
    try:
        with _signals_interrupt():
            # the kernel's stderr (tqdm's bars, warnings) is echoed here as it comes: progress
            # belongs on the terminal, and the report leaves it out (kpwork.report_html)
            pm.execute_notebook(
                str(nb_in),
                str(tmp),
                parameters=P.as_dict(),
                cwd=str(root),
                kernel_name="python3",
                progress_bar=False,
                log_output=False,
                stderr_file=sys.stderr,
                extra_arguments=report_html.KERNEL_ARGS,
            )
        nb = nbformat.read(tmp, as_version=4)
        doc = json.loads(tmp_metrics.read_text()) if tmp_metrics.exists() else None
        body = report_html.to_html(nb, doc, P.as_dict(), _shown_path(P.source, root), stem)
    except BaseException:
        _unlink(metrics)
        with contextlib.suppress(FileNotFoundError):
            tmp.chmod(0o644)
            os.replace(tmp, failed)
        shutil.rmtree(part, ignore_errors=True)
        raise
    finally:
        if old_mdir is None:
            os.environ.pop("KPWORK_METRICS_DIR", None)
        else:
            os.environ["KPWORK_METRICS_DIR"] = old_mdir
    html = atomic_write_text(part / f"{stem}.html", body)
    os.replace(html, rdir / f"{stem}.html")
    out = rdir / f"{stem}.ipynb"
    tmp.chmod(0o644)
    os.replace(tmp, out)
    if tmp_metrics.exists():
        metrics.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp_metrics, metrics)
    _unlink(failed)
    shutil.rmtree(part, ignore_errors=True)
    for d in (rdir, rdir / "figures", rdir / "metrics"):  # readable by others, whatever the umask
        with contextlib.suppress(OSError):
            d.chmod(0o755)
    return out


def _shown_path(source, root: Path) -> str:
    """The params file as the report names it: relative to the checkout when inside it."""
    p = Path(str(source))
    try:
        return str(p.resolve().relative_to(root))
    except ValueError:
        return str(p)


def _left(a, t0: float) -> str:
    failed = reports_dir(a.profile) / f"{a.stem}.failed.ipynb"
    if failed.exists() and failed.stat().st_mtime >= t0:
        return f"the notebook as far as it ran: {failed}"
    return "no notebook was executed"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stem", help="notebook stem, e.g. 01_camera_calibration")
    ap.add_argument("--profile", default="default", choices=params_mod.PROFILES)
    ap.add_argument("--params", default=None, help="YAML instead of params/<profile>/<stem>.yaml")
    a = ap.parse_args(argv)
    t0 = time.time()
    try:
        out = run_stage(a.stem, a.profile, a.params)
    except params_mod.ParamsError as e:
        print(f"kpwork: bad parameters: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print(
            f"kpwork: stage {a.stem} interrupted ({e or 'SIGINT'}); {_left(a, t0)}", file=sys.stderr
        )
        return 130
    except Exception as e:  # papermill's error already carries the failing cell
        print(f"kpwork: stage {a.stem} failed: {e}\n{_left(a, t0)}", file=sys.stderr)
        return 1
    print(f"kpwork: {a.stem} ({a.profile}) -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
