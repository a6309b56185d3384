"""``report.html`` (``activeslam.reporting.html``) and the report's account of what it left out,
on a synthetic sweep with job folders: two problems, two optimizers, three seeds, one failed
job and one infeasible (``inf``) cost.

The page is checked twice: with the standard library's ``html.parser`` (always: nothing loaded
from outside, every figure embedded as a PNG, every table of ``report.md`` a sortable table with
the same headings), and in a real headless Chromium through Selenium where both are installed
(``pip install selenium``; Debian's ``chromium`` and ``chromium-driver``): the page loads, the
figures decode, and a click on a heading sorts its table.
"""

from __future__ import annotations

import base64
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from activeslam.reporting import report

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("html_sweep")
    rows = []
    for scen in ("fig1", "fig11"):
        for opt in ("random", "cem"):
            for seed in range(3):
                job = root / f"{scen}-{opt}-{seed}"
                job.mkdir()
                final = 0.5 + 0.02 * seed**2 if opt == "random" else 0.3 + 0.01 * seed
                pd.DataFrame(
                    {"rollouts": [1.0, 50.0, 100.0], "best": [1.0, 0.7, final]}
                ).to_parquet(job / "history.parquet")
                rows.append(
                    {"status": "ok", "seed": seed, "scenario": scen, "optimizer": opt}
                    | {"cost_total": final, "run_dir": str(job), "job": job.name}
                )
    rows[1]["cost_total"] = np.inf  # fig1, random, seed 1: an infeasible plan
    rows.append(
        {"status": "failed", "seed": 3, "scenario": "fig1", "optimizer": "cem"}
        | {"error": "ValueError: boom", "job": "fig1-cem-3", "cost_total": np.nan}
    )
    pd.DataFrame(rows).to_parquet(root / "results.parquet")
    assert report.main([str(root)]) == 0
    return root


class _Page(HTMLParser):
    """Collects the tags, attributes and table headings of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.tables: list[list[str]] = []
        self.h2: list[str] = []
        self._in: str | None = None
        self._text = ""

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "table":
            self.tables.append([])
        if tag in ("th", "h2"):
            self._in, self._text = tag, ""

    def handle_endtag(self, tag):
        if tag == self._in == "th":
            self.tables[-1].append(self._text)
        elif tag == self._in == "h2":
            self.h2.append(self._text)
        if tag == self._in:
            self._in = None

    def handle_data(self, data):
        if self._in:
            self._text += data


def _md_tables(text: str) -> list[list[str]]:
    lines = text.splitlines()
    return [
        [
            c.strip().replace("\\|", "|").replace("`", "")
            for c in line.strip().strip("|").split(" | ")
        ]
        for line, below in zip(lines, lines[1:], strict=False)
        if line.startswith("|") and below.startswith("|---")
    ]


def test_the_html_page_is_self_contained_and_has_every_table_and_figure(sweep):
    text = (sweep / "report.md").read_text()
    page = _Page()
    page.feed((sweep / "report.html").read_text())
    # nothing from outside the page: no link, no script or image source but inline data
    assert not [a for t, a in page.tags if t == "link" or (t == "script" and "src" in a)]
    images = [a["src"] for t, a in page.tags if t == "img"]
    assert len(images) == text.count("](report_figures/") >= 2
    for src in images:
        head, data = src.split(",", 1)
        assert head == "data:image/png;base64" and base64.b64decode(data).startswith(PNG)
    # every table of report.md, with its headings, sortable
    assert page.tables == [[h.replace("**", "") for h in t] for t in _md_tables(text)]
    assert all(a.get("class") == "sortable" for t, a in page.tags if t == "table")
    assert [ln[3:] for ln in text.splitlines() if ln.startswith("## ")] == page.h2
    assert "report_figures/" not in "".join(images)  # the page stands without its folder


def test_the_report_says_what_it_left_out_and_which_reference_it_used(sweep):
    text = (sweep / "report.md").read_text()
    section = text.split("## What this report used and left out")[1].split("\n## ")[0]
    assert "Jobs left out of every table: 1 failed (listed under Failures)." in section
    assert "`cost_total` 1 inf" in section
    assert "12 of 12 ok job(s) with a usable history" in section
    # two problems x one level against the reference; the inf seed is out of one comparison
    assert (
        "`optimizer` on `cost_total`: reference `random` (the default); 2 comparison(s), the "
        "Holm correction covering the 2 with a p-value; 1 seed value(s) left out" in section
    )
    table = pd.read_csv(sweep / "comparisons.csv").set_index("scenario")
    assert table.loc["fig1", "n"] == 2 and table.loc["fig11", "n"] == 3


def _browser():
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    driver_path = shutil.which("chromedriver")
    if driver_path is None or not (shutil.which("chromium") or shutil.which("chromium-browser")):
        pytest.skip("no headless browser (apt-get install chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    service = webdriver.ChromeService(executable_path=driver_path)
    return webdriver.Chrome(options=options, service=service)


def test_the_html_page_in_a_headless_browser(sweep):
    from selenium.webdriver.common.by import By

    driver = _browser()
    try:
        driver.get((sweep / "report.html").resolve().as_uri())
        tables = driver.find_elements(By.CSS_SELECTOR, "table.sortable")
        assert tables and all(t.get_attribute("data-sortable") == "ready" for t in tables)
        loaded = driver.execute_script(
            "return Array.from(document.images).map(i => i.complete && i.naturalWidth > 0)"
        )
        assert loaded and all(loaded)
        # the comparisons table: sort by the mean difference, then reverse
        table = next(t for t in tables if "mean difference [95% t]" in t.text)
        heads = table.find_elements(By.CSS_SELECTOR, "thead th")
        col = [h.text for h in heads].index("mean difference [95% t]")

        def column():
            cells = table.find_elements(By.CSS_SELECTOR, f"tbody tr td:nth-child({col + 1})")
            return [float(c.text.split()[0]) for c in cells]

        heads[col].click()
        assert column() == sorted(column()) and heads[col].get_attribute("aria-sort")
        heads[col].click()
        assert column() == sorted(column(), reverse=True)
    finally:
        driver.quit()


def test_the_converter_escapes_embeds_and_keeps_pipes_in_cells(tmp_path):
    """The quick tier's check of the page (the two above build a whole report)."""
    from activeslam.reporting.html import markdown_to_html

    (tmp_path / "f.png").write_bytes(PNG + b"rest")
    md = "\n".join(
        [
            "# T <x>",
            "",
            "a `c|d` and **b**",
            "",
            "| level | p |",
            "|---|---|",
            "| a\\|b | 0.5 |",
            "",
            "![fig](f.png)",
            "- item",
        ]
    )
    page = _Page()
    page.feed(markdown_to_html(md, tmp_path, "t"))
    assert page.tables == [["level", "p"]]
    (src,) = [a["src"] for t, a in page.tags if t == "img"]
    assert base64.b64decode(src.split(",", 1)[1]) == PNG + b"rest"
    html = markdown_to_html(md, tmp_path, "t")
    assert "<h1>T &lt;x&gt;</h1>" in html and "<td>a|b</td>" in html
    assert "<code>c|d</code>" in html and "<strong>b</strong>" in html and "<li>item</li>" in html
