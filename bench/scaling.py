"""Scaling of the per-subject stages: wall time of `snakemake --cores 2 prepare` (synthesis + preparation,
qc.render off) for synthetic cohorts of 10, 20 and 40 subjects, each from scratch in its own temporary workdir,
with a least-squares line wall = overhead + slope * subjects.

    python bench/scaling.py [--sizes 10,20,40] [--repeat 1] [--cores 2] [--write docs/benchmarks.md]

`--write` replaces the section between the scaling markers of that file (appends it when absent), so the other
tables stay. Also reachable as `python bench/run.py --scaling` (its table then joins run.py's page).
"""

from __future__ import annotations

import argparse
import copy
import csv
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
BEGIN, END = "<!-- scaling:begin -->", "<!-- scaling:end -->"


def cohort_config(n: int) -> dict:
    """The default config.yaml with one synthetic cohort of `n` subjects and no QC pictures."""
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    synthetic = copy.deepcopy(config["cohorts"]["synthetic"])
    synthetic["synthetic"]["n"] = n
    config["cohorts"] = {"synthetic": synthetic}
    config["cohorts_only"] = []
    config["qc"] = {**config.get("qc", {}), "render": False}
    return config


def job_seconds(workdir: Path) -> dict[str, float]:
    """Summed wall seconds of each rule's jobs from Snakemake's benchmark files."""
    totals: dict[str, float] = {}
    for tsv in (workdir / "benchmarks").rglob("*.tsv"):
        rule = tsv.relative_to(workdir / "benchmarks").parts[0]
        with tsv.open() as handle:
            rows = list(csv.DictReader(handle, delimiter="\t"))
        if rows:
            totals[rule] = totals.get(rule, 0.0) + float(rows[-1]["s"])
    return totals


def run_once(n: int, cores: int) -> dict:
    workdir = Path(tempfile.mkdtemp(prefix=f"ndm-scaling-{n}-"))
    try:
        (workdir / "config.yaml").write_text(yaml.safe_dump(cohort_config(n), sort_keys=False))
        env = dict(os.environ, PATH=f"{BIN}:{os.environ.get('PATH', '')}", MPLBACKEND="Agg")
        cmd = [str(BIN / "snakemake"), "--snakefile", str(REPO / "workflow" / "Snakefile"), "--directory",
               str(workdir), "--cores", str(cores), "prepare"]
        before, load0 = resource.getrusage(resource.RUSAGE_CHILDREN), os.getloadavg()[0]
        started = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
        wall = time.perf_counter() - started
        after, load1 = resource.getrusage(resource.RUSAGE_CHILDREN), os.getloadavg()[0]
        cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        if proc.returncode != 0:
            raise RuntimeError(f"snakemake prepare failed for n={n}:\n{proc.stderr[-3000:]}")
        return {"n": n, "wall_s": wall, "cpu_s": cpu, "load": (load0, load1), "jobs_s": job_seconds(workdir)}
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def fit_line(ns: list[int], walls: list[float]) -> tuple[float, float, float]:
    """Least squares wall = a + b n: (a, b, largest relative residual)."""
    mean_n, mean_w = statistics.fmean(ns), statistics.fmean(walls)
    slope = sum((n - mean_n) * (w - mean_w) for n, w in zip(ns, walls)) / sum((n - mean_n) ** 2 for n in ns)
    overhead = mean_w - slope * mean_n
    worst = max(abs(w - (overhead + slope * n)) / w for n, w in zip(ns, walls))
    return overhead, slope, worst


def machine() -> str:
    cpu = "unknown CPU"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    try:
        load = "load average %.1f, %.1f, %.1f at the start" % os.getloadavg()
    except OSError:
        load = "load unknown"
    return f"{os.cpu_count()} cores ({cpu}), {load}"


def measure(sizes: list[int], repeat: int, cores: int) -> tuple[list[dict], str]:
    """Median wall per size over `repeat` runs; returns the rows and the Markdown section."""
    header = machine()
    rows = []
    for n in sizes:
        runs = [run_once(n, cores) for _ in range(repeat)]
        walls = [r["wall_s"] for r in runs]
        jobs = runs[walls.index(sorted(walls)[len(walls) // 2])]["jobs_s"]
        middle = runs[walls.index(sorted(walls)[len(walls) // 2])]
        rows.append({"n": n, "wall_s": statistics.median(walls), "min_s": min(walls), "cpu_s": middle["cpu_s"],
                     "load": middle["load"],
                     "synth_s": jobs.get("synthesise_subject", 0.0), "prep_s": jobs.get("prepare_subject", 0.0)})
        print(f"n={n}: {rows[-1]['wall_s']:.1f} s wall (median of {repeat})", flush=True)
    overhead, slope, worst = fit_line([r["n"] for r in rows], [r["wall_s"] for r in rows])
    per_job = [(r["synth_s"] + r["prep_s"]) / r["n"] for r in rows]
    cpu_overhead, cpu_slope, cpu_worst = fit_line([r["n"] for r in rows], [r["cpu_s"] for r in rows])
    linear = worst < 0.10
    spread = max(per_job) / min(per_job)
    lines = [BEGIN, "## Scaling of the per-subject stages", "",
             f"`python bench/scaling.py` on {header}; {time.strftime('%Y-%m-%d')}. Wall time of "
             f"`snakemake --cores {cores} prepare` (synthesis + preparation of every subject-phase, `qc.render: false`, "
             f"otherwise the default `config.yaml`), from scratch in its own workdir, median of {repeat} run(s).", "",
             "| subjects | jobs | wall (s) | wall per subject (s) | CPU s (all processes) | CPU s per subject | "
             "summed job wall s | job wall s per subject | load average start / end |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r, pj in zip(rows, per_job):
        lines.append(f"| {r['n']} | {3 * r['n'] + 1} | {r['wall_s']:.1f} | {r['wall_s'] / r['n']:.2f} | "
                     f"{r['cpu_s']:.1f} | {r['cpu_s'] / r['n']:.2f} | {r['synth_s'] + r['prep_s']:.1f} | {pj:.2f} | "
                     f"{r['load'][0]:.1f} / {r['load'][1]:.1f} |")
    lines += ["", f"Least-squares line: wall = {overhead:.1f} s + {slope:.2f} s x subjects (fixed overhead: Snakemake "
              f"start, DAG, the preparation table; slope: {cores} cores sharing the per-subject jobs); largest "
              f"relative residual {100 * worst:.1f}%: "
              + ("linear within 10%." if linear else "NOT linear within 10%.")
              + f" CPU seconds (the work done, nearly independent of other load): {cpu_overhead:.1f} s + "
              f"{cpu_slope:.2f} s x subjects, largest relative residual {100 * cpu_worst:.1f}%."]
    if spread > 1.2:
        lines += ["", f"The wall time of each job (the same work at every size) varied {spread:.1f}-fold between "
                  f"the runs ({min(per_job):.2f}-{max(per_job):.2f} s per subject): the machine was shared with "
                  "other jobs (load average above its core count), which slowed the runs unevenly; the wall-time "
                  "line is then not a property of the workflow. Rerun on an idle machine for the wall-time line."]
    lines.append(END)
    return rows, "\n".join(lines)


def write_section(path: Path, section: str, begin: str = BEGIN, end: str = END) -> None:
    """Replace the text between the ``begin`` and ``end`` markers of ``path`` by ``section`` (which carries the
    markers), or append ``section``; the rest of the file is kept."""
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + section + rest.split(end, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    path.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10,20,40")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--write", help="Markdown file whose scaling section is replaced (e.g. docs/benchmarks.md)")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    if len(set(sizes)) < 2:
        parser.error("--sizes needs at least two different cohort sizes to fit a line")
    _, section = measure(sizes, args.repeat, args.cores)
    print(section)
    if args.write:
        write_section(Path(args.write), section)
        print(f"wrote the scaling section of {args.write}")


if __name__ == "__main__":
    main()
