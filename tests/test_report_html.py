"""kpwork.report_html: the page opens with the question and the results, the params appear once
as a table, code is folded, stderr and banners are left out; the executed notebook is not
changed."""

import base64
import copy
import subprocess
import sys

import nbformat
import pytest
from bs4 import BeautifulSoup

from kpwork import report_html as rh

# a 1x1 PNG
PNG = base64.b64encode(
    bytes.fromhex(
        "89504e470d0a1a0a0000000d4948445200000001000000010806000000"
        "1f15c4890000000d49444154789c6360f8cfc0000003010100c9fe92ef"
        "0000000049454e44ae426082"
    )
).decode()


def _stream(name, text):
    return nbformat.v4.new_output("stream", name=name, text=text)


def _executed():
    nb = nbformat.v4.new_notebook()
    params_cell = nbformat.v4.new_code_cell(
        "seed = 0\nn_views = 40\nladder = [1, 2]\nout = 'a'", metadata={"tags": ["parameters"]}
    )
    injected = nbformat.v4.new_code_cell(
        "# Parameters\nseed = 0\nn_views = 6\n", metadata={"tags": ["injected-parameters"]}
    )
    work = nbformat.v4.new_code_cell("print('found 6 of 6 views')")
    work.outputs = [
        _stream("stderr", "/x/tqdm/auto.py:21: TqdmWarning: IProgress not found.\n"),
        _stream("stdout", "stage 01 | profile smoke\n"),
        _stream("stderr", "pybullet build time: Jan 29 2025 23:17:20\n"),
        _stream("stderr", "\rrender:  50%|#####     | 3/6 [00:01<00:01,  2.1it/s]"),
        _stream("stdout", "pybullet build time: Jan 29 2025 23:17:20\nfound 6 of 6 views\n"),
        nbformat.v4.new_output("display_data", data={"image/png": PNG, "text/plain": "fig"}),
        nbformat.v4.new_output(
            "display_data",
            data={
                "application/vnd.jupyter.widget-view+json": {"model_id": "x"},
                "text/plain": "  0%|          | 0/6",
            },
        ),
    ]
    nb.cells = [
        nbformat.v4.new_markdown_cell("# 01 · Camera calibration\n\nHow well?"),
        params_cell,
        injected,
        work,
        nbformat.v4.new_markdown_cell("## Metrics"),
    ]
    return nb


DOC = {
    "stage": "01_camera_calibration",
    "profile": "smoke",
    "git_commit": "abcdef1234567890",
    "elapsed_s": 12.5,
    "metrics": {"fx_rel_err": 0.0001, "fy_rel_err": 0.5, "other": None},
}
PARAMS = {"seed": 0, "n_views": 6, "ladder": [1, 2], "out": "a"}


@pytest.fixture
def executed():
    return _executed()


@pytest.fixture(scope="module")
def page():
    """The rendered page of the notebook above (rendered once: nbconvert takes seconds)."""
    return rh.to_html(_executed(), DOC, PARAMS, "params/smoke/x.yaml", "01_camera_calibration")


def _page(text):
    return BeautifulSoup(text, "html.parser")


def test_the_page_opens_with_the_question_then_results_then_params(page):
    soup = _page(page)
    order = [
        el.name if el.name == "h1" else el.get("id") or "code"
        for el in soup.select("h1, #kp-results, #kp-params, .jp-CodeCell")
    ]
    assert order[:3] == ["h1", "kp-results", "kp-params"], order
    assert soup.find("h1").get_text().startswith("01 · Camera calibration")
    rows = soup.select("#kp-results tr")[1:]
    cells = {r.find_all("td")[0].get_text(): r.find_all("td") for r in rows}
    assert set(cells) == {"fx_rel_err", "fy_rel_err", "other"}
    assert cells["fx_rel_err"][3].get_text() == "yes"  # target <= 0.002
    assert cells["fy_rel_err"][3].get_text() == "no"
    assert cells["other"][1].get_text() == "n/a"
    assert "<= 0.002" in cells["fx_rel_err"][2].get_text()


def test_params_once_as_a_table_changed_values_bold(page):
    soup = _page(page)
    assert not soup.select(".celltag_parameters, .celltag_injected-parameters")
    assert "n_views = 40" not in soup.get_text() and "n_views = 6" not in soup.get_text()
    keys = [td.get_text() for td in soup.select("#kp-params td.key")]
    assert keys == ["seed", "n_views", "ladder", "out"]
    changed = soup.select("#kp-params td.changed")
    assert [td.get_text() for td in changed] == ["6"]  # the notebook's default was 40
    assert changed[0]["title"] == "notebook default: 40"
    assert "1, 2" in soup.select_one("#kp-params").get_text()
    assert "params/smoke/x.yaml" in soup.select_one("#kp-params").get_text()


def test_code_is_folded_and_noise_left_out(page):
    soup = _page(page)
    areas = soup.select(".jp-CodeCell .jp-InputArea")
    assert len(areas) == 1
    det = areas[0].find_parent("details")
    assert "kp-code" in det["class"] and not det.has_attr("open")
    assert soup.select_one("#kp-toggle-code") is not None
    text = soup.get_text()
    for noise in ("IProgress", "pybullet build time", "50%|", "0/6"):
        assert noise not in text
    assert not soup.select("[data-mime-type='application/vnd.jupyter.stderr']")
    assert "found 6 of 6 views" in text and "stage 01 | profile smoke" in text
    assert len(soup.find_all("img")) == 1


def test_the_executed_notebook_is_not_changed(executed):
    before = copy.deepcopy(executed)
    rh.to_html(executed, DOC, PARAMS)
    assert executed == before


def test_many_metrics_show_the_anchored_ones_first(executed):
    doc = dict(DOC, metrics={**DOC["metrics"], **{f"m{i}": float(i) for i in range(30)}})
    soup = BeautifulSoup(rh.results_html(doc), "html.parser")
    first, full = soup.find_all("table")
    assert first.find_parent("details") is None and full.find_parent("details") is not None
    assert [r.td.get_text() for r in first.find_all("tr")[1:]] == ["fx_rel_err", "fy_rel_err"]
    assert len(full.find_all("tr")) == 1 + 33
    assert "all 33 metrics" in soup.find("summary").get_text()


def test_no_metrics_file_says_so(executed):
    soup = BeautifulSoup(rh.to_html(executed, None, PARAMS), "html.parser")
    assert "wrote no metrics file" in soup.select_one("#kp-results").get_text()


def test_notebook_defaults_reads_the_parameters_cell(executed):
    assert rh.notebook_defaults(executed) == {
        "seed": 0,
        "n_views": 40,
        "ladder": [1, 2],
        "out": "a",
    }


def test_kernel_args_give_tqdm_auto_the_terminal_bar():
    """The exec line papermill's kernel runs makes tqdm.auto's class a terminal bar (whether or
    not ipywidgets is installed)."""
    (arg,) = rh.KERNEL_ARGS
    line = arg.split("=", 1)[1]
    code = (
        f"{line}\nimport tqdm.std, tqdm.auto\n"
        "assert issubclass(tqdm.auto.tqdm, tqdm.std.tqdm)\n"
        "assert 'notebook' not in [c.__module__ for c in tqdm.auto.tqdm.__mro__]\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
