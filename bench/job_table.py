"""Per-rule job times of a workflow run from Snakemake's `benchmark:` files, as a Markdown table.

    python bench/job_table.py [benchmarks]     # the folder the workflow's rules write their TSVs into

One row per rule (the reconstruct_<cohort>_<method> rules pooled as `reconstruct`): jobs, median and total wall
seconds (`s` column), and the largest max RSS (MB).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd


def job_table(folder: Path) -> str:
    rows = []
    for tsv in sorted(folder.rglob("*.tsv")):
        rule = tsv.relative_to(folder).parts[0]
        frame = pd.read_csv(tsv, sep="\t")
        rows.append({"rule": rule, "s": float(frame["s"].iloc[-1]), "max_rss": float(frame["max_rss"].iloc[-1])})
    table = pd.DataFrame(rows).groupby("rule").agg(jobs=("s", "size"), median_s=("s", "median"), total_s=("s", "sum"),
                                                  max_rss=("max_rss", "max"))
    lines = ["| rule | jobs | median s | total s | max RSS (MB) |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {rule} | {int(r.jobs)} | {r.median_s:.1f} | {r.total_s:.0f} | {r.max_rss:.0f} |" for rule, r in table.iterrows()]
    lines.append(f"| all | {int(table['jobs'].sum())} | | {table['total_s'].sum():.0f} | |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(job_table(Path(sys.argv[1] if len(sys.argv) > 1 else "benchmarks")))
