"""Each notebook is a pair, notebooks/NN_<name>.py (jupytext percent format, the source) and
notebooks/NN_<name>.ipynb (what papermill runs): the two hold the same cells, the tagged
parameters cell holds the default profile's values, and deps.py reads the same imports from
either form. (test_params.py checks that the .ipynb holds no outputs and that the parameters
cell's names are the params' keys.)"""

import ast
from pathlib import Path

import jupytext
import nbformat
import pytest
import yaml

from kpwork import deps, params

ROOT = Path(__file__).resolve().parents[1]
NB = ROOT / "notebooks"
STEMS = sorted(
    {p.stem for p in NB.glob("[0-9][0-9]_*.py")} | {p.stem for p in NB.glob("[0-9][0-9]_*.ipynb")}
)
HINT = (
    "after editing the .py: `make notebooks`; after editing the .ipynb outside JupyterLab's "
    "jupytext: `.venv/bin/jupytext --to py:percent {ipynb}`"
)


def _cells(nb) -> list[tuple[str, str, list]]:
    return [(c.cell_type, c.source, list(c.metadata.get("tags", []))) for c in nb.cells]


def pair_differences(py: Path, ipynb: Path) -> list[str]:
    """Where the cells of ``py`` and ``ipynb`` differ (type, source or tags), one line each."""
    a, b = _cells(jupytext.read(py)), _cells(nbformat.read(ipynb, as_version=4))
    out = [f"{py.name} has {len(a)} cells, {ipynb.name} {len(b)}"] if len(a) != len(b) else []
    for i, (ca, cb) in enumerate(zip(a, b, strict=False)):  # a count differs: above
        for what, x, y in zip(("type", "source", "tags"), ca, cb, strict=True):
            if x == y:
                continue
            if what == "source":  # the first line that differs
                xs, ys = x.splitlines() + [""], y.splitlines() + [""]
                n = next(k for k, (u, v) in enumerate(zip(xs, ys, strict=False)) if u != v)
                x, y = f"line {n + 1}: {xs[n]!r:.80}", repr(ys[n])[:80]
            out.append(f"cell {i}: {what} differs: {x} against {y}")
    return out


def test_every_notebook_is_a_pair():
    assert STEMS, "no notebooks found"
    for stem in STEMS:
        assert (NB / f"{stem}.py").is_file(), f"notebooks/{stem}.ipynb has no .py source"
        assert (NB / f"{stem}.ipynb").is_file(), (
            f"notebooks/{stem}.py has no .ipynb: `make notebooks` writes it"
        )


@pytest.mark.parametrize("stem", STEMS)
def test_py_and_ipynb_hold_the_same_cells(stem):
    py, ipynb = NB / f"{stem}.py", NB / f"{stem}.ipynb"
    diff = pair_differences(py, ipynb)
    hint = HINT.format(ipynb=ipynb.relative_to(ROOT))
    assert not diff, f"notebooks/{stem}.py and .ipynb disagree ({hint}):\n" + "\n".join(diff[:10])


@pytest.mark.parametrize("stem", STEMS)
def test_parameters_cell_holds_the_default_profile(stem):
    """One cell tagged ``parameters`` (papermill injects the profile's values after it); it
    assigns exactly params/default/<stem>.yaml's keys, in order, with their values, so a run in
    JupyterLab without papermill is the default run."""
    nb = jupytext.read(NB / f"{stem}.py")
    cells = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(cells) == 1 and cells[0].cell_type == "code", f"{stem}: one tagged parameters cell"
    values = {}
    for node in ast.parse(cells[0].source).body:
        assert isinstance(node, ast.Assign) and len(node.targets) == 1, (
            f"{stem}: the parameters cell holds only assignments"
        )
        values[node.targets[0].id] = ast.literal_eval(node.value)
    defaults = yaml.safe_load((ROOT / "params" / "default" / f"{stem}.yaml").read_text())
    assert list(values) == list(defaults)
    assert values == defaults
    # and word for word what `make params-cells` writes from the default profile
    assert cells[0].source == params.parameters_cell(stem), (
        f"{stem}: run `make params-cells` (the cell is written from params/default/{stem}.yaml)"
    )


def test_a_parameters_cell_is_rewritten_from_the_default_profile(tmp_path):
    stem = STEMS[0]
    nb = tmp_path / f"{stem}.py"
    text = (NB / f"{stem}.py").read_text()
    nb.write_text(text.replace("\nseed = 0\n", "\nseed = 7\n", 1))
    assert nb.read_text() != text
    assert params.write_parameters_cell(stem, nb) and nb.read_text() == text
    assert not params.write_parameters_cell(stem, nb)  # unchanged the second time


@pytest.mark.parametrize("stem", STEMS)
def test_deps_read_the_same_imports_from_either_form(stem):
    assert deps.stage_files(NB / f"{stem}.py", ROOT) == deps.stage_files(NB / f"{stem}.ipynb", ROOT)


def test_a_disagreeing_pair_is_found(tmp_path):
    """The pair check fails on an edit of either form: a changed line, a lost tag, a new cell."""
    stem = STEMS[0]
    nb = nbformat.read(NB / f"{stem}.ipynb", as_version=4)
    py = tmp_path / f"{stem}.py"
    py.write_text((NB / f"{stem}.py").read_text())
    ipynb = tmp_path / f"{stem}.ipynb"
    nbformat.write(nb, ipynb)
    assert pair_differences(py, ipynb) == []

    code = next(i for i, c in enumerate(nb.cells) if c.cell_type == "code" and not c.metadata)
    edited = nbformat.from_dict(nb)
    edited.cells[code].source += "\nx = 1"
    nbformat.write(edited, ipynb)
    assert [d for d in pair_differences(py, ipynb) if f"cell {code}: source" in d]

    untagged = nbformat.from_dict(nb)
    for c in untagged.cells:
        c.metadata.pop("tags", None)
    nbformat.write(untagged, ipynb)
    assert any("tags differs" in d for d in pair_differences(py, ipynb))

    nbformat.write(nb, ipynb)
    py.write_text(py.read_text() + "\n# %%\nprint('new cell')\n")
    n = len(nb.cells)
    assert pair_differences(py, ipynb)[0] == f"{py.name} has {n + 1} cells, {ipynb.name} {n}"
