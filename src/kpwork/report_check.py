"""Check the rendered reports in a real headless browser: ``python -m kpwork.report_check``.

``make check-reports`` (``PROFILE=smoke`` for the smoke reports) loads ``index.html`` and
the stage reports of the reports folder in headless Chromium (Debian's ``chromium``, or
``$KPWORK_CHROMIUM``) and checks the DOM the browser built:

- a stage report: the results block (``#kp-results``, a table with a row per metric) and the
  parameters table (``#kp-params``) are there, the results before the first code cell; no
  stderr block (``data-mime-type="application/vnd.jupyter.stderr"``), no progress bar,
  warning or library banner in the page's text; no parameters cell shown; every code cell's
  source is folded (a closed ``<details class="kp-code">``); every ``<img>`` loaded (the
  browser decoded it: ``naturalWidth`` > 0);
- the index: its table has rows, every link to a local page resolves, every ``<img>`` loaded;
- both: the file is readable by others (0644), and so is every file and folder of the
  reports folder (folders 0755), ``.partial/`` excepted.

The page is loaded from a copy in a temporary folder, with a ``<base>`` pointing at the
reports folder (relative links resolve as they do for a reader) and a script that marks each
image loaded or not once the page's ``load`` event has fired. Without a browser the command
says so and exits 0 (``--require-browser`` makes that an error): CI machines may lack one.
The checks of the DOM are plain functions over HTML text (:func:`check_report`,
:func:`check_index`), unit-tested on small pages without a browser.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

#: text that must not appear in a rendered page: progress bars, warnings, library banners
NOISE = (
    (re.compile(r"\d+%\|"), "a progress bar"),
    (re.compile(r"\d+/\d+ \[\d+:\d+"), "a progress bar"),
    (re.compile(r"IProgress not found"), "tqdm's widget warning"),
    (re.compile(r"pybullet build time"), "pybullet's build banner"),
    (re.compile(r"\w+Warning: "), "a Python warning"),
    (re.compile(r"\[IPKernelApp\]|\bWARNING \|"), "a kernel log line"),
)

_PROBE = """<script>
window.addEventListener('load', function () {
  var imgs = document.images;
  for (var i = 0; i < imgs.length; i++) {
    var ok = imgs[i].complete && imgs[i].naturalWidth > 0;
    imgs[i].setAttribute('data-kp-loaded', ok ? '1' : '0');
  }
  var d = document.createElement('div');
  d.id = 'kp-probe';
  d.setAttribute('data-images', String(imgs.length));
  document.body.appendChild(d);
});
</script>"""


def find_browser() -> str | None:
    """``$KPWORK_CHROMIUM``, else the first of :data:`BROWSERS` on the PATH, else None."""
    env = os.environ.get("KPWORK_CHROMIUM")
    if env:
        return shutil.which(env) or (env if Path(env).exists() else None)
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def probe_copy(page: Path, folder: Path) -> Path:
    """A copy of ``page`` in ``folder`` with a ``<base>`` at the page's own folder and the
    image probe before ``</body>``."""
    text = page.read_text(encoding="utf-8")
    base = f'<base href="{page.resolve().parent.as_uri()}/">'
    text, n = re.subn(r"<head([^>]*)>", lambda m: f"<head{m.group(1)}>{base}", text, count=1)
    if not n:
        text = base + text
    i = text.rfind("</body>")
    text = text[:i] + _PROBE + text[i:] if i >= 0 else text + _PROBE
    out = folder / page.name
    out.write_text(text, encoding="utf-8")
    return out


def dump_dom(browser: str, page: Path, timeout: float = 180) -> str:
    """The DOM headless Chromium built from ``page`` (with the probe), serialised."""
    with tempfile.TemporaryDirectory(prefix="kpwork-check-") as tmp:
        tmp = Path(tmp)
        copy = probe_copy(page, tmp)
        cmd = [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-extensions",
            "--allow-file-access-from-files",
            f"--user-data-dir={tmp / 'profile'}",
            "--virtual-time-budget=15000",
            "--dump-dom",
            copy.as_uri(),
        ]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if res.returncode != 0 or "<html" not in res.stdout.lower():
            raise RuntimeError(
                f"{Path(browser).name} failed on {page} (exit "
                f"{res.returncode}): {res.stderr.strip()[-800:]}"
            )
        return res.stdout


def _soup(dom: str):
    from bs4 import BeautifulSoup

    return BeautifulSoup(dom, "html.parser")


def _images(soup, probed: bool) -> list[str]:
    problems = []
    if probed and soup.find(id="kp-probe") is None:
        return ["the page never finished loading (the probe did not run)"]
    for i, img in enumerate(soup.find_all("img")):
        src = str(img.get("src", ""))
        name = src[:40] + ("..." if len(src) > 40 else "")
        if not src:
            problems.append(f"image {i} has no src")
        elif probed and img.get("data-kp-loaded") != "1":
            problems.append(f"image {i} ({name}) did not load")
    return problems


def _text(soup) -> str:
    for tag in soup(["script", "style"]):
        tag.decompose()
    return soup.get_text(" ")


def check_report(dom: str, probed: bool = True) -> list[str]:
    """What is wrong with a stage report's DOM (empty: nothing). ``probed``: the DOM comes
    from :func:`dump_dom`, with each image marked loaded or not."""
    soup = _soup(dom)
    problems = []
    results = soup.find(id="kp-results")
    if results is None:
        problems.append("no results block (#kp-results)")
    else:
        table = results.find("table")
        if table is None or len(table.find_all("tr")) < 2:
            problems.append("the results block has no table of metrics")
        first_code = soup.select_one(".jp-CodeCell")
        if (
            first_code is not None
            and first_code.sourceline is not None
            and results.sourceline is not None
            and first_code.sourceline < results.sourceline
        ):
            problems.append("the results block comes after a code cell")
    params = soup.find(id="kp-params")
    if params is None or params.find("table") is None:
        problems.append("no parameters table (#kp-params)")
    n = len(soup.select("[data-mime-type='application/vnd.jupyter.stderr']"))
    if n:
        problems.append(f"{n} stderr block(s)")
    for tag in ("parameters", "injected-parameters"):
        if soup.select(f".jp-CodeCell.celltag_{tag}"):
            problems.append(f"the {tag} cell is shown")
    for area in soup.select(".jp-CodeCell .jp-InputArea"):
        det = area.find_parent("details")
        if det is None or "kp-code" not in (det.get("class") or []):
            problems.append("a code cell's source is not folded")
            break
        if det.has_attr("open"):
            problems.append("a code cell's source is unfolded by default")
            break
    problems += _images(soup, probed)
    text = _text(soup)
    for pat, what in NOISE:
        m = pat.search(text)
        if m:
            problems.append(f"{what} in the page: {text[max(0, m.start() - 30) : m.end() + 30]!r}")
    return problems


def check_index(dom: str, folder: Path | None = None, probed: bool = True) -> list[str]:
    """What is wrong with the index's DOM; ``folder``: where its relative links must resolve."""
    soup = _soup(dom)
    problems = []
    table = soup.find("table")
    rows = [tr for t in soup.find_all("table") for tr in t.find_all("tr") if tr.find("td")]
    if table is None or not rows:
        problems.append("the index has no table of metrics")
    if folder is not None:
        for a in soup.find_all("a", href=True):
            href = str(a["href"]).split("#")[0]
            if not href or re.match(r"^[a-z]+:", href):
                continue
            if not (folder / href).exists():
                problems.append(f"link {href} does not resolve")
    problems += _images(soup, probed)
    return problems


def check_permissions(folder: Path) -> list[str]:
    """Files of ``folder`` not readable by others, folders not open to them (``.partial/``,
    the runs in progress, excepted)."""
    problems = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = [d for d in dirnames if d != ".partial"]
        d = Path(dirpath)
        if stat.S_IMODE(d.stat().st_mode) & 0o055 != 0o055:
            problems.append(f"{d}: mode {stat.S_IMODE(d.stat().st_mode):04o}, want 0755")
        for f in filenames:
            p = d / f
            mode = stat.S_IMODE(p.lstat().st_mode)
            if not stat.S_ISLNK(p.lstat().st_mode) and mode & 0o044 != 0o044:
                problems.append(f"{p}: mode {mode:04o}, want 0644")
    return problems


def main(argv: list[str] | None = None) -> int:
    from .fileio import reports_dir

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--reports",
        default=None,
        help="the reports folder (default: $KPWORK_REPORTS, else reports/)",
    )
    ap.add_argument(
        "--stage",
        action="append",
        default=None,
        help="a stage report to check (repeatable; default: every <stem>.html)",
    )
    ap.add_argument(
        "--require-browser", action="store_true", help="fail, not skip, when no browser is found"
    )
    a = ap.parse_args(argv)
    folder = Path(a.reports) if a.reports else reports_dir("default")
    browser = find_browser()
    if browser is None:
        msg = (
            f"kpwork: check-reports skipped: no headless browser found ({', '.join(BROWSERS)}"
            "; or set KPWORK_CHROMIUM). On Debian: apt-get install chromium"
        )
        print(msg, file=sys.stderr)
        return 1 if a.require_browser else 0
    index = folder / "index.html"
    stems = a.stage or sorted(p.stem for p in folder.glob("[0-9][0-9]_*.html"))
    if not index.exists() and not stems:
        print(
            f"kpwork: no reports in {folder}: run make reproduce (or make smoke) first",
            file=sys.stderr,
        )
        return 1
    failed = 0
    pages = ([(index, "index")] if index.exists() else []) + [
        (folder / f"{s}.html", "report") for s in stems
    ]
    if not index.exists():
        print(f"FAIL {index}: missing (make index)")
        failed += 1
    for page, kind in pages:
        if not page.exists():
            print(f"FAIL {page}: missing")
            failed += 1
            continue
        try:
            dom = dump_dom(browser, page)
        except (RuntimeError, subprocess.TimeoutExpired) as e:
            print(f"FAIL {page}: {e}")
            failed += 1
            continue
        problems = check_index(dom, folder) if kind == "index" else check_report(dom)
        n_img = len(_soup(dom).find_all("img"))
        if problems:
            failed += 1
            print(f"FAIL {page}:" + "".join(f"\n  - {p}" for p in problems))
        else:
            print(f"ok   {page} ({n_img} images loaded)")
    perms = check_permissions(folder)
    if perms:
        failed += 1
        print(
            f"FAIL permissions in {folder}:"
            + "".join(f"\n  - {p}" for p in perms[:20])
            + (f"\n  ... and {len(perms) - 20} more" if len(perms) > 20 else "")
        )
    else:
        print(f"ok   {folder}: files readable by others, folders 0755")
    print(
        f"kpwork: check-reports: {len(pages) + 1 - failed} of {len(pages) + 1} checks passed "
        f"({Path(browser).name})"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
