"""The HTML report of one executed stage notebook, as a reviewer reads it.

:func:`to_html` renders a copy of the executed notebook (the ``.ipynb`` beside the report
keeps every output) so that the page opens with the notebook's question and its results:

1. the notebook's first markdown cell (its title and question);
2. a **Results** block (``<section id="kp-results">``) generated from the metrics file the
   run wrote: each metric beside its target and paper figure (``assets/anchors.yaml``);
3. a **Parameters** block (``<section id="kp-params">``): the effective params as one compact
   table, values that differ from the notebook's parameters cell (the default profile) in
   bold. The notebook's ``parameters`` cell and papermill's ``injected-parameters`` cell are
   left out of the page;
4. the notebook's other cells, each code cell's source folded in a ``<details>`` element
   (one click shows it; a button unfolds all), its outputs shown.

Left out of the page, kept in the ``.ipynb``: every stderr stream (tqdm's progress bars,
warnings, pybullet's build banner; the runner echoes them on its terminal as they come),
stdout lines of known library banners, and widget outputs (no widget state is saved).

The template is a string here (a Jinja ``DictLoader``), not a file under ``assets/``: every
stage depends on the package's assets (``kpwork.deps``), and a change to how reports look
must not rerun the experiments. No notebook imports this module, for the same reason.
"""

from __future__ import annotations

import ast
import copy
import html
import re

#: arguments for the kernel papermill starts: tqdm.auto takes its terminal bar (written to the
#: kernel's stderr, which the runner echoes on its terminal) instead of the Jupyter widget it
#: picks when ipywidgets is installed, which in a papermill run would draw on no screen. In
#: JupyterLab the widget stays.
KERNEL_ARGS = [
    "--IPKernelApp.exec_lines=import tqdm.autonotebook as _a, tqdm.std as _s; "
    "_a.tqdm, _a.trange = _s.tqdm, _s.trange; del _a, _s",
]

#: stdout lines that are library banners, not results (stderr is dropped whole)
BANNERS = (re.compile(r"^pybullet build time: .*$\n?", re.M),)

#: outputs of these types hold nothing a static page can show
_WIDGET_MIME = "application/vnd.jupyter.widget-view+json"

_TAGS_HIDDEN = {"parameters", "injected-parameters"}

#: a stage with more metrics than this shows its anchored ones first and folds the full list
MAX_SHOWN = 20

TEMPLATE = r"""{%- extends 'lab/index.html.j2' -%}
{% block extra_css %}
{{ super() }}
<style>
details.kp-code > summary { cursor: pointer; color: #666; font-size: 0.85em;
  font-family: var(--jp-code-font-family, monospace); margin: 0.2em 0 0.2em 0.5em; }
details.kp-code[open] > summary { margin-bottom: 0.4em; }
.kp-toolbar { position: sticky; top: 0; z-index: 10; text-align: right; padding: 0.3em 1em; }
.kp-toolbar button { font-size: 0.85em; }
section.kp-block { margin: 0.5em 0 1.5em 0; padding: 0 1em;
  font-family: var(--jp-content-font-family); font-size: var(--jp-content-font-size1); }
section.kp-block h2 { font-size: var(--jp-content-font-size4); font-weight: 500; }
section.kp-block table { border-collapse: collapse; font-size: 0.9em; }
section.kp-block td, section.kp-block th { border: 1px solid #ccc; padding: 2px 8px;
  text-align: left; vertical-align: top; }
section.kp-block td.num { text-align: right; font-family: var(--jp-code-font-family, monospace); }
section.kp-block .ok { background: #d8f5d0; }
section.kp-block .bad { background: #f8d0d0; }
table.kp-params td.key { color: #444; }
table.kp-params td.changed { font-weight: bold; }
</style>
{% endblock extra_css %}
{%- block body_header -%}
{{ super() }}
<div class="kp-toolbar"><button type="button" id="kp-toggle-code">show all code</button></div>
{%- endblock body_header -%}
{% block footer_js %}
{{ super() }}
<script>
document.getElementById('kp-toggle-code').addEventListener('click', function () {
  var all = Array.from(document.querySelectorAll('details.kp-code'));
  var open = !all.every(function (d) { return d.open; });
  all.forEach(function (d) { d.open = open; });
  this.textContent = open ? 'hide all code' : 'show all code';
});
</script>
{% endblock footer_js %}
{% block rawcell scoped %}
{%- if cell.metadata.get('kpwork') == 'blocks' -%}
{{ cell.source }}
{%- else -%}
{{ super() }}
{%- endif -%}
{% endblock rawcell %}
{% block input_group -%}
<details class="kp-code"><summary>code</summary>
{{ super() }}
</details>
{%- endblock input_group %}
"""


def _exporter():
    import jinja2
    from nbconvert import HTMLExporter

    return HTMLExporter(
        template_name="lab",
        template_file="kpwork_report.html.j2",
        extra_loaders=[jinja2.DictLoader({"kpwork_report.html.j2": TEMPLATE})],
        exclude_input_prompt=True,
        exclude_output_prompt=True,
    )


def notebook_defaults(nb) -> dict:
    """The values of the notebook's tagged ``parameters`` cell (literal assignments only)."""
    for cell in nb.cells:
        if cell.cell_type == "code" and "parameters" in cell.metadata.get("tags", []):
            out = {}
            for node in ast.parse(cell.source).body:
                if (
                    isinstance(node, ast.Assign)
                    and len(node.targets) == 1
                    and isinstance(node.targets[0], ast.Name)
                ):
                    try:
                        out[node.targets[0].id] = ast.literal_eval(node.value)
                    except ValueError:
                        continue
            return out
    return {}


def _fmt(v) -> str:
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _fmt_metric(v) -> str:
    return "n/a" if v is None else v if isinstance(v, str) else f"{v:.6g}"


def results_html(doc: dict | None, stem: str = "") -> str:
    """The Results block: every metric of the metrics file beside its target and paper figure;
    a short note where the run wrote no metrics file."""
    if not doc:
        return (
            "<section id='kp-results' class='kp-block'><h2>Results</h2><p>This run wrote "
            "no metrics file.</p></section>"
        )
    from . import report

    spec_of = report.anchors().get(doc.get("stage", stem), {})
    metrics = doc.get("metrics", {})

    def table(names) -> str:
        rows = []
        for k in names:
            v, spec = metrics[k], spec_of.get(k, {})
            ok = report.judge(v, spec)
            cls = {True: "ok", False: "bad", None: ""}[ok]
            meets = {True: "yes", False: "no", None: ""}[ok]
            rows.append(
                f"<tr><td>{html.escape(k)}</td><td class='num {cls}'>{_fmt_metric(v)}</td>"
                f"<td>{html.escape(str(spec.get('target') or ''))}</td>"
                f"<td class='{cls}'>{meets}</td>"
                f"<td>{html.escape(str(spec.get('paper') or ''))}</td>"
                f"<td>{html.escape(report.anchor_source(spec))}</td>"
                f"<td>{html.escape(str(spec.get('kind') or ''))}</td></tr>"
            )
        return (
            "<table><tr><th>metric</th><th>value</th><th>target</th><th>meets</th>"
            "<th>paper</th><th>source</th><th>kind</th></tr>" + "".join(rows) + "</table>"
        )

    anchored = [k for k in metrics if k in spec_of]
    if anchored and len(metrics) > MAX_SHOWN:  # the anchored ones first, every one folded
        tables = (
            table(anchored) + f"<details class='kp-all-metrics'><summary>all "
            f"{len(metrics)} metrics</summary>{table(metrics)}</details>"
        )
        which = "The metrics with a paper anchor or target; all of them below"
    else:
        tables, which = table(metrics), "Each metric"
    commit = str(doc.get("git_commit", ""))[:12]
    return (
        "<section id='kp-results' class='kp-block'><h2>Results</h2>"
        f"<p>Profile <b>{html.escape(str(doc.get('profile', '')))}</b>, commit "
        f"<code>{html.escape(commit)}</code>, {doc.get('elapsed_s', 0):.0f} s. {which}, "
        "beside its target and the paper's figure (src/kpwork/assets/anchors.yaml; green: "
        "meets the target, red: does not; context rows are not judged). The comparison "
        "with the committed reference run is in the <a href='index.html'>index</a>.</p>"
        + tables
        + "</section>"
    )


def params_html(
    params: dict, source: str = "", defaults: dict | None = None, per_row: int = 3
) -> str:
    """The Parameters block: ``per_row`` name/value pairs a row; a value that differs from
    ``defaults`` (the notebook's parameters cell) in bold."""
    defaults = defaults or {}
    cells = []
    for k, v in params.items():
        changed = k in defaults and defaults[k] != v
        title = f" title='notebook default: {html.escape(_fmt(defaults[k]))}'" if changed else ""
        cls = "num changed" if changed else "num"
        cells.append(
            f"<td class='key'>{html.escape(k)}</td>"
            f"<td class='{cls}'{title}>{html.escape(_fmt(v))}</td>"
        )
    rows = [
        "<tr>" + "".join(cells[i : i + per_row]) + "</tr>" for i in range(0, len(cells), per_row)
    ]
    src = f" from <code>{html.escape(str(source))}</code>" if source else ""
    return (
        "<section id='kp-params' class='kp-block'><h2>Parameters</h2>"
        f"<p>{len(params)} values{src}; bold: differs from the notebook's parameters cell "
        "(the default profile), whose value the cell's tooltip shows.</p>"
        "<table class='kp-params'>" + "".join(rows) + "</table></section>"
    )


def _clean_outputs(outputs: list) -> list:
    kept = []
    for out in outputs:
        if out.get("output_type") == "stream":
            if out.get("name") == "stderr":
                continue
            text = out.get("text", "")
            text = "".join(text) if isinstance(text, list) else text
            for pat in BANNERS:
                text = pat.sub("", text)
            if not text:
                continue
            out = copy.deepcopy(out)
            out["text"] = text
        elif _WIDGET_MIME in out.get("data", {}):
            continue
        kept.append(out)
    return kept


def report_notebook(
    nb, doc: dict | None = None, params: dict | None = None, source: str = "", stem: str = ""
):
    """A copy of the executed notebook ``nb`` as the report shows it (module docstring)."""
    import nbformat

    nb = copy.deepcopy(nb)
    defaults = notebook_defaults(nb)
    if params is None:
        params = (doc or {}).get("params") or {}
    cells = []
    for cell in nb.cells:
        if cell.cell_type == "code":
            if _TAGS_HIDDEN & set(cell.metadata.get("tags", [])):
                continue
            cell.outputs = _clean_outputs(cell.get("outputs", []))
        cells.append(cell)
    blocks = results_html(doc, stem) + "\n" + params_html(params, source, defaults)
    # the blocks escape every value they show; the template passes them through unsanitised
    head = nbformat.v4.new_raw_cell(blocks, metadata={"kpwork": "blocks"})
    at = 1 if cells and cells[0].cell_type == "markdown" else 0
    cells.insert(at, head)
    nb.cells = cells
    return nb


def to_html(
    nb, doc: dict | None = None, params: dict | None = None, source: str = "", stem: str = ""
) -> str:
    """The report page of the executed notebook ``nb`` (module docstring)."""
    body, _ = _exporter().from_notebook_node(report_notebook(nb, doc, params, source, stem))
    return body
