"""One bar chart of several closed-loop evaluations run at different times on the same episodes.

    python recipes/results_chart.py results/ocrop/moo-ocrop=MOO results/base3/rt1=RT-1 results/base3/vima_like=VIMA-like --out docs/results-main.png

Each argument is a `moo eval` output folder holding `episodes.jsonl` (the per-policy folder),
optionally followed by ``=LABEL`` for the legend (default: the folder's name). The chart is the one
`moo eval --policy A --policy B ...` draws for policies evaluated together
(``openmoo.reports.plot_comparison``: one panel per split, a bar per policy and skill, Wilson
intervals), drawn from evaluations that were run separately. They must hold the same episodes
(skill, split, variant, seed), or the bars would compare different scenes: a mismatch is an error.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from openmoo.reports import plot_comparison, summarize


def read(folder: Path) -> list[dict]:
    path = folder / "episodes.jsonl"
    if not path.exists():
        raise SystemExit(f"{folder}: no episodes.jsonl (give the per-policy folder of a `moo eval` output, e.g. results/main/moo)")
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise SystemExit(f"{path}: not a `moo eval` episodes file ({e})") from None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("evaluations", nargs="+", metavar="FOLDER[=LABEL]")
    p.add_argument("--out", required=True, help="the PNG to write")
    args = p.parse_args(argv)
    summaries, keys, skills, splits = {}, None, [], []
    for arg in args.evaluations:
        folder, _, label = arg.partition("=")
        records = read(Path(folder))
        these = {(r["skill"], r["split"], r.get("variant", "default"), r["seed"]) for r in records}
        if keys is not None and these != keys:
            raise SystemExit(f"{folder} holds other episodes than {args.evaluations[0].partition('=')[0]} "
                             f"({len(these ^ keys)} differ): evaluate both with the same --skills, --splits, --episodes and --seed")
        keys = these
        label = label or Path(folder).name
        if label in summaries:
            raise SystemExit(f"two evaluations are labelled {label!r}: give each its own with FOLDER=LABEL")
        summaries[label] = summarize(records)
        skills += [sk for sk in dict.fromkeys(r["skill"] for r in records) if sk not in skills]
        splits += [sp for sp in dict.fromkeys(r["split"] for r in records) if sp not in splits]
    print(plot_comparison(summaries, skills, splits, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
