"""``mttjdt report``: rewrite the generated blocks of a results page from its committed CSVs (or check them)."""

from __future__ import annotations


#: The generators a block may name (kept here so that ``--help`` does not import the studies; a test checks it
#: against ``mttjdt.studies.report.GENERATORS``).
GENERATOR_NAMES = ("errors", "ablation", "sweeps", "tracker_parts", "answers", "engine_track", "int8_rule",
                   "int8_auto", "finetune", "tiny_scale", "camera_sources", "camera_sources_row", "effects",
                   "study_costs", "ablation_table", "training_stages", "tracker_tuning",
                   "learning_curve")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report",
        help="write the numbers of a results page (docs/errors.md, ...) from its CSVs, or --check them",
        description="Each block of PAGE between '<!-- mttjdt report: GENERATOR label=folder ... -->' and "
        "'<!-- end of mttjdt report -->' is written from the CSVs in the named folders (relative to the page), so "
        "that no number of the prose is typed by hand. Generators (mttjdt.studies.report.GENERATORS): "
        f"{', '.join(GENERATOR_NAMES)}. --check writes nothing and exits 1 when a block differs from what its CSVs "
        "give.",
    )
    p.add_argument("pages", nargs="+", metavar="PAGE", help="markdown pages with report blocks")
    p.add_argument("--check", action="store_true", help="compare only: exit 1 and print the difference if stale")
    p.set_defaults(run=run)


def run(args) -> int:
    from pathlib import Path

    from mttjdt.fileio import atomic_write_text
    from mttjdt.studies.report import check_page, render_page

    stale = 0
    for page in args.pages:
        if args.check:
            diff = check_page(page)
            if diff:
                stale += 1
                print("\n".join(diff))
                print(f"{page}: stale (run: mttjdt report {page})")
            else:
                print(f"{page}: up to date")
        else:
            text = render_page(page)
            changed = text != Path(page).read_text()
            atomic_write_text(Path(page), text)
            print(f"{page}: {'rewritten' if changed else 'unchanged'}")
    return 1 if stale else 0
