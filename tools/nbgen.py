"""Shared pieces of the notebook generators ``tools/make_notebook_<nn>.py``.

Each generator lists its cells (markdown between short code cells) and calls :func:`write`;
the tagged parameters cell always holds the default profile's values.
"""
from pathlib import Path

import nbformat as nbf
import yaml

ROOT = Path(__file__).resolve().parents[1]
md = nbf.v4.new_markdown_cell
code = nbf.v4.new_code_cell


def params_cell(stem: str):
    """The tagged ``parameters`` cell with the values of ``params/default/<stem>.yaml``."""
    defaults = yaml.safe_load((ROOT / "params" / "default" / f"{stem}.yaml").read_text())
    src = f"# Parameters (papermill overrides these from params/<profile>/{stem}.yaml)\n"
    src += "".join(f"{k} = {v!r}\n" for k, v in defaults.items())
    c = code(src.rstrip())
    c.metadata["tags"] = ["parameters"]
    return c


def write(stem: str, cells: list) -> None:
    """Write ``notebooks/<stem>.ipynb`` (no outputs, with the kernel papermill needs)."""
    for i, c in enumerate(cells):  # stable ids: regenerating an unchanged notebook changes nothing
        c["id"] = f"{stem[:2]}-{i:03d}"
    nb = nbf.v4.new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    nbf.write(nb, ROOT / "notebooks" / f"{stem}.ipynb")
    print("wrote", ROOT / "notebooks" / f"{stem}.ipynb")
