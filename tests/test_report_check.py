"""kpwork.report_check: the checks of a report's and the index's DOM, on small pages (no
browser), the permissions check, the probe copy and the skip without a browser; one test loads
a page in headless Chromium where it is installed."""

import base64
import os

import pytest

from kpwork import report_check as rc

PNG = base64.b64encode(
    bytes.fromhex(
        "89504e470d0a1a0a0000000d4948445200000001000000010806000000"
        "1f15c4890000000d49444154789c6360f8cfc0000003010100c9fe92ef"
        "0000000049454e44ae426082"
    )
).decode()

RESULTS = (
    "<section id='kp-results'><table><tr><th>metric</th></tr><tr><td>fx</td></tr>"
    "</table></section><section id='kp-params'><table><tr><td>seed</td></tr></table>"
    "</section>"
)
CODE = (
    "<div class='jp-Cell jp-CodeCell {tag}'><details class='kp-code'{open}><summary>code"
    "</summary><div class='jp-InputArea'>x = 1</div></details>{out}</div>"
)
IMG = f"<img src='data:image/png;base64,{PNG}' data-kp-loaded='1'>"
PROBE = "<div id='kp-probe' data-images='1'></div>"


def _page(head=RESULTS, code=None, tail=PROBE):
    code = CODE.format(tag="", open="", out=IMG) if code is None else code
    return f"<html><body><main><h1>01</h1>\n{head}\n{code}\n{tail}</main></body></html>"


def test_a_good_page_passes():
    assert rc.check_report(_page()) == []


@pytest.mark.parametrize(
    "page, problem",
    [
        (_page(head=""), "no results block"),
        (
            _page(
                head="<section id='kp-results'><p>x</p></section><section id='kp-params'><table>"
                "</table></section>"
            ),
            "no table of metrics",
        ),
        (
            _page(
                head="<section id='kp-params'><table></table></section>",
                tail=RESULTS.split("<section id='kp-params'>")[0] + PROBE,
            ),
            "after a code cell",
        ),
        (_page(head=RESULTS.split("<section id='kp-params'>")[0]), "no parameters table"),
        (
            _page(
                code=CODE.format(
                    tag="",
                    open="",
                    out="<div data-mime-type='application/vnd.jupyter.stderr'>oops</div>",
                )
            ),
            "stderr block",
        ),
        (
            _page(code=CODE.format(tag="celltag_injected-parameters", open="", out="")),
            "injected-parameters cell is shown",
        ),
        (
            _page(code="<div class='jp-CodeCell'><div class='jp-InputArea'>x</div></div>"),
            "not folded",
        ),
        (_page(code=CODE.format(tag="", open=" open", out="")), "unfolded by default"),
        (_page(code=CODE.format(tag="", open="", out=IMG.replace("'1'", "'0'"))), "did not load"),
        (_page(tail=""), "never finished loading"),
        (
            _page(
                code=CODE.format(
                    tag="", open="", out="<pre>render:  50%|#####  | 3/6 [00:01<00:01</pre>"
                )
            ),
            "progress bar",
        ),
        (
            _page(code=CODE.format(tag="", open="", out="<pre>pybullet build time: Jan 1</pre>")),
            "build banner",
        ),
        (
            _page(code=CODE.format(tag="", open="", out="<pre>x.py:3: UserWarning: y</pre>")),
            "Python warning",
        ),
    ],
)
def test_each_problem_is_named(page, problem):
    problems = rc.check_report(page)
    assert any(problem in p for p in problems), problems


def test_without_the_probe_images_need_only_a_source():
    assert rc.check_report(_page(tail=""), probed=False) == []
    bad = _page(code=CODE.format(tag="", open="", out="<img alt='x'>"), tail="")
    assert rc.check_report(bad, probed=False) == ["image 0 has no src"]


def test_a_rendered_report_passes(tmp_path):
    """kpwork.report_html's page of a small notebook passes every check but the browser's."""
    import nbformat

    from kpwork import report_html

    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("print(1)")
    cell.outputs = [
        nbformat.v4.new_output("stream", name="stderr", text="50%|## | 1/2 [00:01"),
        nbformat.v4.new_output("display_data", data={"image/png": PNG}),
    ]
    nb.cells = [
        nbformat.v4.new_markdown_cell("# 06 · Title"),
        nbformat.v4.new_code_cell("seed = 1", metadata={"tags": ["parameters"]}),
        cell,
    ]
    doc = {"stage": "06_solvepnp_failure", "profile": "smoke", "metrics": {"a": 1.0}}
    page = report_html.to_html(nb, doc, {"seed": 2})
    assert rc.check_report(page, probed=False) == []


def test_index_links_must_resolve(tmp_path):
    (tmp_path / "01_a.html").write_text("x")
    page = (
        "<html><body><table><tr><th>stage</th></tr><tr><td><a href='01_a.html'>01</a>"
        "</td><td><a href='02_b.html#x'>02</a></td><td><a href='https://e.org'>e</a></td>"
        f"</tr></table>{PROBE}</body></html>"
    )
    assert rc.check_index(page, tmp_path) == ["link 02_b.html does not resolve"]
    assert rc.check_index("<html><body><p>no metrics</p>" + PROBE + "</body></html>") == [
        "the index has no table of metrics"
    ]


def test_permissions(tmp_path):
    (tmp_path / "figures").mkdir(mode=0o755)
    (tmp_path / "figures").chmod(0o755)
    ok = tmp_path / "figures" / "a.png"
    ok.write_bytes(b"x")
    ok.chmod(0o644)
    tmp_path.chmod(0o755)
    (tmp_path / ".partial").mkdir(mode=0o700)  # runs in progress are not checked
    (tmp_path / ".partial" / "x.ipynb").write_text("x")
    (tmp_path / ".partial" / "x.ipynb").chmod(0o600)
    assert rc.check_permissions(tmp_path) == []
    ok.chmod(0o600)
    (tmp_path / "metrics").mkdir()
    (tmp_path / "metrics").chmod(0o700)
    problems = rc.check_permissions(tmp_path)
    assert len(problems) == 2
    assert any("a.png: mode 0600" in p for p in problems)
    assert any("metrics: mode 0700" in p for p in problems)


def test_probe_copy_points_at_the_reports_folder(tmp_path):
    page = tmp_path / "r" / "01_a.html"
    page.parent.mkdir()
    page.write_text(
        "<html><head><title>t</title></head><body><img src='figures/x.png'></body></html>"
    )
    out = rc.probe_copy(page, tmp_path)
    text = out.read_text()
    assert out.parent == tmp_path
    assert f'<head><base href="{page.parent.resolve().as_uri()}/">' in text
    assert text.index("kp-probe") < text.index("</body>")


def test_no_browser_skips_with_a_message(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("KPWORK_CHROMIUM", str(tmp_path / "no-such-browser"))
    assert rc.find_browser() is None
    assert rc.main(["--reports", str(tmp_path)]) == 0
    assert "check-reports skipped: no headless browser" in capsys.readouterr().err
    assert rc.main(["--reports", str(tmp_path), "--require-browser"]) == 1


@pytest.mark.skipif(rc.find_browser() is None, reason="no chromium installed")
def test_in_the_browser_images_are_marked(tmp_path):
    """A real load: a decodable image is marked loaded, a missing file not."""
    folder = tmp_path / "reports"
    folder.mkdir()
    page = folder / "01_x.html"
    page.write_text(
        f"<html><head></head><body><img src='data:image/png;base64,{PNG}'>"
        "<img src='figures/missing.png'></body></html>"
    )
    dom = rc.dump_dom(rc.find_browser(), page, timeout=120)
    problems = rc.check_index(
        dom.replace("<body>", "<body><table><tr><td>x</td></tr></table>"), folder
    )
    assert problems == ["image 1 (figures/missing.png) did not load"], problems
    assert os.listdir(folder) == ["01_x.html"]  # the copy went elsewhere; the page is as it was
    assert page.read_text().count("kp-probe") == 0
