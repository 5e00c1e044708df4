"""The files a stage depends on (kpwork.deps): what the Makefile reruns a stage for."""

import json
from pathlib import Path

from kpwork import deps

ROOT = Path(__file__).resolve().parents[1]


def _notebook(tmp_path: Path, code: str) -> Path:
    nb = {
        "cells": [
            {"cell_type": "markdown", "source": "import kpwork.detector"},
            {"cell_type": "code", "source": ["%matplotlib inline\n", code]},
        ]
    }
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
    assert names == [
        "kpwork/__init__.py",
        "kpwork/a.py",
        "kpwork/b.py",
        "kpwork/d.py",
        "kpwork/sub/__init__.py",
        "kpwork/sub/c.py",
    ]  # not unused.py


def test_the_stages_depend_on_what_they_import_and_not_on_the_rest():
    nb = ROOT / "notebooks"
    src = ROOT / "src" / "kpwork"

    def files(stem):
        return {
            str(p.relative_to("src/kpwork"))
            for p in deps.stage_files(nb / f"{stem}.ipynb", ROOT)
            if p.parts[:2] == ("src", "kpwork")
        }

    s06, s04 = files("06_solvepnp_failure"), files("04_train_keypoints")
    assert {
        "pnp.py",
        "docking/__init__.py",
        "docking/trials.py",
        "stages/__init__.py",
        "stages/solvepnp_failure/__init__.py",
        "stages/solvepnp_failure/sections.py",
        "assets/schema/06_solvepnp_failure.yaml",
    } <= s06
    assert not {p for p in s06 if p.startswith(("detector/", "inpaint/"))}
    assert not {"torchkit.py", "control_sim.py"} & s06
    # a split module: its package's __init__ and, through it, every submodule
    detector = {str(p.relative_to(src)) for p in (src / "detector").glob("*.py")}
    datasets = {str(p.relative_to(src)) for p in (src / "datasets").glob("*.py")}
    assert len(detector) > 1 and detector <= s04 and datasets <= s04
    assert {"torchkit.py", "stages/train_keypoints/__init__.py", "keypoint_train.py"} <= s04
    assert {
        str(p.relative_to(src)) for p in (src / "stages" / "train_keypoints").glob("*.py")
    } <= s04
    assert not {
        p for p in s04 if p.startswith(("control_sim/", "stages/inpainting/"))
    }  # not another stage's
    assert "assets/schema/04_train_keypoints.yaml" in s04
    assert "assets/schema/04_train_keypoints.yaml" not in s06  # its own schema only


def test_a_stage_module_imports_the_library_and_no_other_stage():
    import ast

    pkg = ROOT / "src" / "kpwork"
    for f in pkg.rglob("*.py"):
        in_stages = f.parent.name == "stages"
        for node in ast.walk(ast.parse(f.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            mod, names = node.module or "", {a.name for a in node.names}
            if in_stages:  # from .. import x (the library), never from .x or from . import x
                assert node.level != 1, f"{f.name} imports another stage"
            else:
                assert "stages" not in mod.split(".") and not (
                    "stages" in names and mod in ("", "kpwork")
                ), f"{f} imports a stage"
