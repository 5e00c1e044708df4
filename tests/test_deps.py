"""The files a stage depends on (kpwork.deps): what the Makefile reruns a stage for."""
import json
from pathlib import Path

from kpwork import deps

ROOT = Path(__file__).resolve().parents[1]


def _notebook(tmp_path: Path, code: str) -> Path:
    nb = {"cells": [{"cell_type": "markdown", "source": "import kpwork.detector"},
                    {"cell_type": "code", "source": ["%matplotlib inline\n", code]}]}
    p = tmp_path / "nb.ipynb"
    p.write_text(json.dumps(nb))
    return p


def _package(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    pkg = src / "kpwork"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("import os\n")
    (pkg / "a.py").write_text("from . import b\nfrom .sub.c import thing\n")
    (pkg / "b.py").write_text("import numpy\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "c.py").write_text("def thing():\n    from ..d import x\n")
    (pkg / "d.py").write_text("x = 1\n")
    (pkg / "unused.py").write_text("from . import a\n")
    return src


def test_imports_are_followed_through_relative_and_function_level_imports(tmp_path):
    src = _package(tmp_path)
    files = deps.module_files(deps.notebook_code(_notebook(tmp_path, "from kpwork import a")), src)
    names = sorted(str(f.relative_to(src)) for f in files)
    assert names == ["kpwork/__init__.py", "kpwork/a.py", "kpwork/b.py", "kpwork/d.py",
                     "kpwork/sub/__init__.py", "kpwork/sub/c.py"]  # not unused.py


def test_the_stages_depend_on_what_they_import_and_not_on_the_rest():
    nb = ROOT / "notebooks"
    s06 = {p.name for p in deps.stage_files(nb / "06_solvepnp_failure.ipynb", ROOT)}
    s04 = {p.name for p in deps.stage_files(nb / "04_train_keypoints.ipynb", ROOT)}
    assert {"pnp.py", "docking.py", "06_solvepnp_failure.yaml"} <= s06
    assert not {"detector.py", "inpaint.py", "torchkit.py", "control_sim.py"} & s06
    assert {"detector.py", "torchkit.py", "keypoint_stage.py"} <= s04  # torchkit through detector
    assert "control_sim.py" not in s04
    assert "04_train_keypoints.yaml" in s04 and "04_train_keypoints.yaml" not in s06  # own schema
