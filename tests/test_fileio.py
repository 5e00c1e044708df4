"""kpwork.fileio: atomic files and folders, where reports go, and who may read them."""

import stat

import pytest

from kpwork import fileio


def test_atomic_dir_replaces_whole_or_leaves_old(tmp_path):
    target = tmp_path / "out"
    with fileio.atomic_dir(target) as d:
        (d / "a.txt").write_text("1")
    assert (target / "a.txt").read_text() == "1"
    with pytest.raises(RuntimeError):
        with fileio.atomic_dir(target) as d:
            (d / "b.txt").write_text("half")
            raise RuntimeError("crash")
    assert sorted(p.name for p in target.iterdir()) == ["a.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no temporary left behind


def test_reports_go_where_the_profile_says_and_are_readable_by_others(tmp_path, monkeypatch):
    monkeypatch.delenv("KPWORK_REPORTS", raising=False)
    root = fileio.repo_root()
    assert fileio.reports_dir("default") == root / "reports"
    assert fileio.reports_dir("smoke") == root / "reports" / "smoke"
    assert fileio.reports_dir() == root / "reports" / "interactive"  # a notebook run by hand
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path / "r"))
    assert fileio.reports_dir("smoke") == tmp_path / "r"
    p = fileio.atomic_write_text(tmp_path / "a" / "x.json", "{}")
    assert stat.S_IMODE(p.stat().st_mode) == 0o644
    with fileio.atomic_dir(tmp_path / "d") as d:
        (d / "f").write_text("x")
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755
