"""``mttjdt report``: the shipped results pages are what their CSVs give (a number typed by hand, or a CSV changed
without the page, fails here), and a page is rewritten from its CSVs with every number taken from them."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from mttjdt.cli import main
from mttjdt.errors import InputError
from mttjdt.studies.report import check_page, render_page

DOCS = Path(__file__).resolve().parents[2] / "docs"
SHIPPED = [DOCS / "errors.md", DOCS / "ablation" / "README.md", DOCS / "sweeps" / "README.md", DOCS / "speed.md",
           DOCS / "peers.md", DOCS / "class_by_track" / "README.md", DOCS / "studies.md", DOCS / "training.md",
           DOCS / "tracker_tuning" / "README.md", DOCS / "finetune" / "README.md",
           DOCS / "tiny_objects" / "README.md", DOCS / "learning_curve" / "README.md",
           DOCS.parent / "README.md"]


@pytest.mark.parametrize("page", SHIPPED, ids=lambda p: p.name)
def test_the_shipped_pages_are_written_by_their_csvs(page):
    assert check_page(page) == []


def _copy_errors_page(tmp_path: Path) -> Path:
    shutil.copytree(DOCS / "errors", tmp_path / "errors")
    page = tmp_path / "errors.md"
    shutil.copy(DOCS / "errors.md", page)
    return page


def test_a_changed_csv_makes_the_page_stale_and_report_rewrites_it(tmp_path, capsys):
    page = _copy_errors_page(tmp_path)
    meta_path = tmp_path / "errors" / "demo_val" / "errors.json"
    meta = json.loads(meta_path.read_text())
    meta["base"]["MOTA"] = 0.123456
    meta_path.write_text(json.dumps(meta))
    assert check_page(page) != []
    assert main(["report", "--check", str(page)]) == 1
    assert "stale" in capsys.readouterr().out
    assert main(["report", str(page)]) == 0
    text = page.read_text()
    assert "`demo_val`: MOTA 12.3%" in text
    assert main(["report", "--check", str(page)]) == 0
    # the text outside the block is kept as it was
    outside = DOCS.joinpath("errors.md").read_text().split("<!-- mttjdt report:")[0]
    assert text.startswith(outside)


def test_report_bad_pages(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("intro\n<!-- mttjdt report: errors a=none -->\nno end\n")
    with pytest.raises(InputError, match=r"p.md:2: .*not closed"):
        render_page(page)
    page.write_text("<!-- mttjdt report: nosuch a=x -->\n<!-- end of mttjdt report -->\n")
    with pytest.raises(InputError, match="unknown report generator"):
        render_page(page)
    page.write_text("<!-- mttjdt report: errors a=missing -->\n<!-- end of mttjdt report -->\n")
    with pytest.raises(InputError, match="errors.json"):
        render_page(page)
    page.write_text("no blocks here\n")
    assert render_page(page) == "no blocks here\n" and check_page(page) == []
    assert main(["report", str(tmp_path / "absent.md")]) == 2


def test_report_help_names_every_generator():
    from mttjdt.cli.report import GENERATOR_NAMES
    from mttjdt.studies.report import GENERATORS

    assert sorted(GENERATOR_NAMES) == sorted(GENERATORS)


@pytest.mark.parametrize("first", ["<!-- mttjdt report: Errors demo=x -->", "<!-- mttjdt report: errors demo = x -->"])
def test_a_block_marker_that_does_not_parse_is_an_error_not_skipped(tmp_path, first):
    """A generator named with digits (int8_rule) was once skipped silently by a pattern without them."""
    page = tmp_path / "page.md"
    page.write_text(f"text\n\n{first}\nold\n<!-- end of mttjdt report -->\n")
    with pytest.raises(InputError, match="first line must read") as e:
        render_page(page)
    assert "line 3" in str(e.value) or ":3" in str(e.value)
