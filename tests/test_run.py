"""kpwork.run: only a complete run leaves a report; a failed, terminated or killed one leaves
nothing a reader or make would take for a result.

The runner is driven with a small notebook of its own (standing in for a stage's, with the
params of 06) whose cells sleep, write the metrics file as ``Stage.finish`` does, or fail, as
``KPWORK_TEST_MODE`` says; one test runs stage 05 with params that make it fail."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest
import yaml

from kpwork import params, run

STEM = "06_solvepnp_failure"  # its smoke params are valid; the notebook is ours

_CELLS = [
    "import os, time\nfrom pathlib import Path\nmode = os.environ['KPWORK_TEST_MODE']",
    "if mode == 'sleep':\n"
    "    Path(os.environ['KPWORK_TEST_MARK']).write_text(str(os.getpid()))\n"
    "    time.sleep(300)",
    "from kpwork.fileio import atomic_write_text, reports_dir\n"  # where Stage.finish writes
    "mdir = os.environ.get('KPWORK_METRICS_DIR')\n"
    f"atomic_write_text((Path(mdir) if mdir else reports_dir() / 'metrics') / '{STEM}.json',"
    " '{\"metrics\": {}}')\n"
    "print('metrics written')",
    "if mode == 'fail':\n    raise RuntimeError('the cell after the metrics failed')",
    "if mode == 'sleep_after':\n"
    "    Path(os.environ['KPWORK_TEST_MARK']).write_text(str(os.getpid()))\n"
    "    time.sleep(300)",
]


@pytest.fixture
def notebook(tmp_path, monkeypatch):
    nb = nbformat.v4.new_notebook(
        metadata={
            "kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"},
            "language_info": {"name": "python"},
        }
    )
    nb.cells = [nbformat.v4.new_code_cell("seed = 0", metadata={"tags": ["parameters"]})]
    nb.cells += [nbformat.v4.new_code_cell(c) for c in _CELLS]
    path = tmp_path / "stand_in.ipynb"
    nbformat.write(nb, path)
    monkeypatch.setattr(run, "notebook_path", lambda stem: path)
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path / "reports"))
    return path


def _old_report(rdir: Path) -> None:
    """What an earlier complete run, an earlier failure and earlier runners left."""
    (rdir / "metrics").mkdir(parents=True)
    (rdir / "figures").mkdir()
    for p in (
        f"{STEM}.ipynb",
        f"{STEM}.html",
        f"metrics/{STEM}.json",
        f"figures/{STEM}_a.png",
        f"{STEM}.failed.ipynb",
        f".{STEM}.x1y2z3.ipynb",
        "figures/01_other_a.png",
        "metrics/01_other.json",
    ):
        (rdir / p).write_text("old")
    (rdir / run.PARTIAL / STEM).mkdir(parents=True)
    (rdir / run.PARTIAL / STEM / f"{STEM}.ipynb").write_text("old")


def _report(rdir: Path) -> list[str]:
    """The stage's files a reader or make would take for its result."""
    names = [f"{STEM}.ipynb", f"{STEM}.html", f"metrics/{STEM}.json"]
    return [n for n in names if (rdir / n).exists()]


def test_a_complete_run_replaces_the_report_and_leaves_nothing_partial(
    notebook, tmp_path, monkeypatch
):
    monkeypatch.setenv("KPWORK_TEST_MODE", "ok")
    rdir = tmp_path / "reports"
    _old_report(rdir)
    out = run.run_stage(STEM, "smoke")
    assert out == rdir / f"{STEM}.ipynb" and _report(rdir) == [
        f"{STEM}.ipynb",
        f"{STEM}.html",
        f"metrics/{STEM}.json",
    ]
    assert json.loads((rdir / "metrics" / f"{STEM}.json").read_text()) == {"metrics": {}}
    assert (
        "metrics written" in out.read_text()
        and "metrics written" in (rdir / f"{STEM}.html").read_text()
    )
    for p in (out, rdir / f"{STEM}.html", rdir / "metrics" / f"{STEM}.json"):
        assert p.stat().st_mode & 0o777 == 0o644, p
    # the old run's figure, failure and leftovers are gone; other stages' files are not
    assert not (rdir / "figures" / f"{STEM}_a.png").exists()
    assert not (rdir / f"{STEM}.failed.ipynb").exists()
    assert not list(rdir.glob(f".{STEM}.*")) and not (rdir / run.PARTIAL / STEM).exists()
    assert (rdir / "figures" / "01_other_a.png").exists()
    assert (rdir / "metrics" / "01_other.json").exists()


def test_a_failed_run_leaves_its_notebook_as_failed_and_no_report(notebook, tmp_path, monkeypatch):
    import papermill as pm

    monkeypatch.setenv("KPWORK_TEST_MODE", "fail")
    rdir = tmp_path / "reports"
    _old_report(rdir)
    with pytest.raises(pm.PapermillExecutionError, match="the cell after the metrics failed"):
        run.run_stage(STEM, "smoke")
    assert _report(rdir) == []  # neither this run's metrics nor the old run's report
    failed = (rdir / f"{STEM}.failed.ipynb").read_text()
    assert "metrics written" in failed and "the cell after the metrics failed" in failed
    assert not (rdir / run.PARTIAL / STEM).exists() and not list(rdir.glob(f".{STEM}.*"))
    assert (rdir / "metrics" / "01_other.json").exists()


def test_bad_params_change_nothing(notebook, tmp_path, monkeypatch):
    rdir = tmp_path / "reports"
    _old_report(rdir)
    before = sorted(p.relative_to(rdir) for p in rdir.rglob("*"))
    values = yaml.safe_load(params.params_path(STEM, "smoke").read_text())
    values["sed"] = values.pop("seed")
    pfile = tmp_path / "typo.yaml"
    pfile.write_text(yaml.safe_dump(values))
    with pytest.raises(params.ParamsError, match="unknown key 'sed'"):
        run.run_stage(STEM, "smoke", pfile)
    assert sorted(p.relative_to(rdir) for p in rdir.rglob("*")) == before


_DRIVER = """
import sys
from pathlib import Path
import kpwork.run as run
run.notebook_path = lambda stem: Path({nb!r})
sys.exit(run.main([{stem!r}, "--profile", "smoke"]))
"""


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize(
    ("sig", "mode"),
    [(signal.SIGTERM, "sleep"), (signal.SIGKILL, "sleep"), (signal.SIGKILL, "sleep_after")],
)
def test_a_killed_run_leaves_no_report_and_no_kernel(notebook, tmp_path, sig, mode):
    """Killed before its metrics cell or after it (sleep_after): nothing make would take for
    a finished stage."""
    rdir = tmp_path / "reports"
    _old_report(rdir)
    mark = tmp_path / "kernel_pid"
    driver = tmp_path / "driver.py"
    driver.write_text(_DRIVER.format(nb=str(notebook), stem=STEM))
    env = dict(os.environ, KPWORK_TEST_MODE=mode, KPWORK_TEST_MARK=str(mark))
    child = subprocess.Popen(
        [sys.executable, str(driver)], env=env, stderr=subprocess.PIPE, text=True
    )
    kernel = None
    try:
        t0 = time.monotonic()
        while not mark.exists():
            assert child.poll() is None, f"the run ended early: {child.stderr.read()}"
            assert time.monotonic() - t0 < 180, "the kernel never reached the sleeping cell"
            time.sleep(0.2)
        time.sleep(0.2)
        kernel = int(mark.read_text())
        assert _alive(kernel)
        assert _report(rdir) == []  # the old report was withdrawn when the run started
        assert (rdir / run.PARTIAL / STEM / f"{STEM}.ipynb").exists()  # in progress, hidden
        child.send_signal(sig)
        _, err = child.communicate(timeout=60)
        t0 = time.monotonic()
        while _alive(kernel) and time.monotonic() - t0 < 15:
            time.sleep(0.1)
        assert not _alive(kernel), "the kernel outlived its run"
        assert _report(rdir) == [] and not list(rdir.glob(f".{STEM}.*"))
        if sig == signal.SIGTERM:  # cleaned up as a failure
            assert child.returncode == 130 and "interrupted (signal SIGTERM)" in err
            assert f"{STEM}.failed.ipynb" in err
            assert (rdir / f"{STEM}.failed.ipynb").read_text() != "old"
            assert not (rdir / run.PARTIAL / STEM).exists()
        else:  # no cleanup ran: the notebook stays hidden until the next run
            assert child.returncode == -signal.SIGKILL
            assert (rdir / run.PARTIAL / STEM / f"{STEM}.ipynb").read_text() != "old"
            # the metrics file, written or not, is not where make looks
            assert not (rdir / "metrics" / f"{STEM}.json").exists()
            assert (rdir / run.PARTIAL / STEM / f"{STEM}.json").exists() == (mode == "sleep_after")
    finally:
        child.kill()
        child.wait()
        if kernel is not None and _alive(kernel):
            os.kill(kernel, signal.SIGKILL)


@pytest.mark.notebook
def test_a_stage_whose_params_make_it_fail_leaves_no_report(tmp_path, monkeypatch):
    """Stage 05 pointed at a folder without cameras fails in its setup cell."""
    import papermill as pm

    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path / "reports"))
    stem = "05_pose_recovery"
    values = yaml.safe_load(params.params_path(stem, "smoke").read_text())
    values["calibration_dir"] = str(tmp_path / "no_cameras")
    pfile = tmp_path / "p.yaml"
    pfile.write_text(yaml.safe_dump(values))
    with pytest.raises(pm.PapermillExecutionError, match="no_cameras"):
        run.run_stage(stem, "smoke", pfile)
    rdir = tmp_path / "reports"
    assert not [
        p for p in (f"{stem}.ipynb", f"{stem}.html", f"metrics/{stem}.json") if (rdir / p).exists()
    ]
    assert "no_cameras" in (rdir / f"{stem}.failed.ipynb").read_text()
    assert not (rdir / run.PARTIAL / stem).exists()
