"""The package's layout rules (docs/design.md, "Layout"): no module above 600 lines, every
module with a test file, stage modules imported by nothing in the library."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "src" / "kpwork"
MODULES = sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)
TESTS = {p.stem for p in (ROOT / "tests").glob("test_*.py")}


def _dotted(p: Path) -> str:
    rel = p.relative_to(PKG.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _dotted(p))
def test_no_module_is_above_600_lines(path):
    n = len(path.read_text().splitlines())
    assert n <= 600, f"{path.relative_to(ROOT)} has {n} lines: split it along its sections"


def _test_names(name: str) -> set[str]:
    """The test files that count for module ``kpwork.<name>``: ``test_<last>``, for a stage
    ``test_stage_<last>``, for a subpackage's module also its package's ``test_<pkg>*``."""
    parts = name.split(".")[1:]
    if parts[:1] == ["stages"]:
        return {f"test_stage_{parts[1]}"} if len(parts) > 1 else set()
    return {f"test_{parts[-1]}", *(f"test_{p}" for p in parts[:-1])}


@pytest.mark.parametrize(
    "path",
    [p for p in MODULES if p.name != "__init__.py" or p.parent != PKG],
    ids=lambda p: _dotted(p),
)
def test_every_module_has_a_test_file(path):
    name = _dotted(path)
    if path.name == "__init__.py" and not (path.read_text().strip().count("\n") > 30):
        pytest.skip("a package's re-exports")
    want = _test_names(name)
    if path.name == "deps.py" or not want:
        want = want or {"test_deps"}
    found = {t for t in TESTS for w in want if t == w or t.startswith(w + "_")}
    assert found, f"{name} has no test file (one of {sorted(want)} in tests/)"


def test_the_library_does_not_import_stage_modules():
    for path in MODULES:
        name = _dotted(path)
        if name.startswith("kpwork.stages"):
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            mods = []
            if isinstance(node, ast.ImportFrom):
                mods = [node.module or ""] + [a.name for a in node.names]
            elif isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            assert not any("stages" in m.split(".") for m in mods), (
                f"{name} imports a stage module: the library must not depend on a stage"
            )


def test_design_md_names_every_module():
    """docs/design.md's module tables name every module of the package (a package's
    submodules inside its row), so the design stays the map of the code."""
    text = (ROOT / "docs" / "design.md").read_text()
    missing = []
    for path in MODULES:
        parts = [p for p in path.relative_to(PKG).with_suffix("").parts if p != "__init__"]
        if any(p != "stages" and f"`{p}`" not in text and f"`{p}(" not in text for p in parts):
            missing.append(".".join(parts))
    assert not missing, f"docs/design.md does not name {missing}: add them to its tables"
