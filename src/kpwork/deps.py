"""Which files of the package a stage notebook depends on: the kpwork modules it imports,
followed through the package's own imports, and the package's assets.

``python src/kpwork/deps.py notebooks/04_train_keypoints.py`` prints them, one line, paths
relative to the repository root; the Makefile makes each stage depend on exactly these, so an
edit to a module that a stage never imports does not rerun it. It reads the notebook's
jupytext source (``.py``, percent format: its magics are comments, so it parses as Python),
which ``make`` brings the ``.ipynb`` up to date from, or the ``.ipynb`` itself.

Standard library only (``ast``, ``json``): the Makefile runs it with the system Python before
the virtual environment exists. ``modulefinder`` would import-resolve the whole dependency
tree (numpy, torch) to find the few package modules that matter here.
"""

from __future__ import annotations

import ast
import json
import sys
from pathlib import Path

PACKAGE = "kpwork"


def _imported(tree: ast.AST, current: str | None) -> set[str]:
    """Names of the package's modules that ``tree`` imports; ``current`` is the dotted name of
    the module it is (for relative imports), None for a notebook."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == PACKAGE or a.name.startswith(PACKAGE + "."):
                    out.add(a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                if current is None:
                    continue
                parts = current.split(".")[: -node.level]
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base != PACKAGE and not base.startswith(PACKAGE + "."):
                continue
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)  # a submodule, or a name
    return out


def _module_file(src: Path, name: str) -> Path | None:
    rel = Path(*name.split("."))
    for p in (src / rel.with_suffix(".py"), src / rel / "__init__.py"):
        if p.is_file():
            return p
    return None


def notebook_code(path: Path) -> str:
    """The code cells of a notebook, IPython magics and shell lines left out; a ``.py`` (the
    notebook's jupytext percent-format source) is its code as it is."""
    if Path(path).suffix == ".py":
        return Path(path).read_text()
    nb = json.loads(Path(path).read_text())
    lines = []
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            src = cell["source"]
            src = "".join(src) if isinstance(src, list) else src
            lines += [ln for ln in src.splitlines() if not ln.lstrip().startswith(("%", "!"))]
    return "\n".join(lines)


def module_files(code: str, src: Path) -> list[Path]:
    """The package's module files that ``code`` imports, directly or through them (the
    package's ``__init__`` always), sorted."""
    todo = {PACKAGE} | _imported(ast.parse(code), None)
    seen: dict[str, Path] = {}
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        f = _module_file(src, name)
        if f is None:  # a name imported from a module, not a module
            continue
        seen[name] = f
        parent = name.rsplit(".", 1)[0]
        if parent != name:
            todo.add(parent)
        current = name + ".__init__" if f.name == "__init__.py" else name
        todo |= _imported(ast.parse(f.read_text()), current) - set(seen)
    return sorted(seen.values())


def stage_files(notebook: Path, root: Path) -> list[Path]:
    """Module files (:func:`module_files`) and the package's assets, relative to ``root``: of
    the parameter schemas (``assets/schema/<stem>.yaml``) only the notebook's own, so that a
    key added to one stage does not rerun the others."""
    src = root / "src"
    mods = module_files(notebook_code(notebook), src)
    schema_dir = src / PACKAGE / "assets" / "schema"
    assets = sorted(
        p
        for p in (src / PACKAGE / "assets").rglob("*")
        if p.is_file() and (p.parent != schema_dir or p.stem == Path(notebook).stem)
    )
    return [p.relative_to(root) for p in mods + assets]


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: deps.py notebooks/<stem>.py (or .ipynb)", file=sys.stderr)
        return 2
    nb = Path(argv[0]).resolve()
    root = Path(__file__).resolve().parents[2]
    print(" ".join(str(p) for p in stage_files(nb, root)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
