"""Several universal trackers side by side, from `scripts/tracking_splits.py` outputs.

    python scripts/compare_trackers.py NAME=DIR [NAME=DIR ...] --out TABLE.md

Each DIR is a `tracking_splits.py --out` folder (`DIR/<split>/report.json`); NAME labels its row
(e.g. teacher, student, "adaptive 1350"). Writes the markdown table and, beside it, the same
figures as JSON (TABLE.json). Nothing is evaluated here: the rows are the reports' own numbers.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tracking_splits import SUMMARY_HEADER, summary_cells

SPLITS = ("validation", "training")
KEYS = ("clips", "clips_tracked", "success_rate", "tracked_share", "mpjpe_anchor_mm")
KEYS += ("mpjpe_global_mm", "joint_error_rad", "root_drift_m")


def read_reports(folder: Path) -> dict[str, dict]:
    reports = {}
    for split in SPLITS:
        path = folder / split / "report.json"
        if path.is_file():
            reports[split] = json.loads(path.read_text())
    if not reports:
        raise ValueError(f"{folder} holds no <split>/report.json")
    return reports


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("entries", nargs="+", help="NAME=DIR")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    rows, figures = [], {}
    for entry in args.entries:
        name, sep, folder = entry.partition("=")
        if not sep or not name or not folder:
            print(f"compare_trackers: error: '{entry}' is not NAME=DIR", file=sys.stderr)
            return 2
        try:
            reports = read_reports(Path(folder))
        except ValueError as err:
            print(f"compare_trackers: error: {err}", file=sys.stderr)
            return 2
        figures[name] = {split: {k: r[k] for k in KEYS} for split, r in reports.items()}
        rows += [f"| {name} | {split} {summary_cells(r)}" for split, r in reports.items()]
    table = "\n".join(["| policy | split " + SUMMARY_HEADER, "|---" * 8 + "|", *rows]) + "\n"
    args.out.write_text(table)
    args.out.with_suffix(".json").write_text(json.dumps(figures, indent=1) + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
