"""The real workflow planned by Snakemake in a fresh working directory: a dry run (and the linter) writes nothing
under results/, the paper-sized synthetic cohort is planned and written with 4-digit ids, and the ablation
target of the real-data config plans without its contour cohort."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
import yaml

from conftest import REAL, REPO, require, run_snakemake


def _fresh_clone(tmp_path: Path) -> Path:
    """A working directory like a fresh clone: config.yaml, config/ and the shipped models/ (which the default
    evaluation reads as ``ndm_pretrained``), and ../shared where the sheets expect it."""
    workdir = tmp_path / "main"
    workdir.mkdir()
    shutil.copy(REPO / "config.yaml", workdir / "config.yaml")
    shutil.copytree(REPO / "config", workdir / "config")
    (workdir / "models").symlink_to(REPO / "models")
    (tmp_path / "shared").symlink_to(REAL.parent.parent)
    return workdir


def _written(workdir: Path) -> list[str]:
    return sorted(str(p.relative_to(workdir)) for p in (workdir / "results").rglob("*") if p.is_file())


def _real_data() -> list[str]:
    require((REAL / "ghdheart" / "label_ED.nii.gz").exists() and (REAL / "bivme-patient1").is_dir(),
            f"real data folder {REAL} is absent")
    return ["--configfile", "config/real.yaml"]


@pytest.mark.parametrize("args", [("-n", "atlas"), ("--lint",)], ids=["dry-run", "lint"])
def test_planning_the_default_run_writes_nothing(tmp_path, args):
    workdir = _fresh_clone(tmp_path)
    proc = run_snakemake(workdir, *args, check=args[0] == "-n")
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert _written(workdir) == []


@pytest.mark.real
@pytest.mark.parametrize("args", [("-n", "atlas"), ("-n", "cycle"), ("--lint",)], ids=["dry-run", "cycle", "lint"])
def test_planning_the_real_data_run_writes_nothing(tmp_path, args):
    """Input QC of the sheet cohorts is a job (a checkpoint), not a side effect of parsing the workflow."""
    extra = _real_data()
    workdir = _fresh_clone(tmp_path)
    proc = run_snakemake(workdir, *args, *extra, check=args[0] == "-n")
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert _written(workdir) == []
    text = proc.stdout + proc.stderr
    if args == ("-n", "atlas"):
        for cohort in ("ghdheart", "bivme", "ukbb", "tof"):
            assert f"results/{cohort}/qc.csv" in text
    if args == ("-n", "cycle"):  # all 25 frames of bivme-patient1 imported, one reconstruction job for them
        assert len(set(re.findall(r"results/bivme/cycle/patient1/points/(\d{3})/points.csv", text))) == 25
        assert "rule cycle_reconstruct:" in text and "results/bivme/cycle/patient1/phases.json" in text


@pytest.mark.real
def test_ablation_of_the_real_data_run_leaves_out_the_contour_cohort(tmp_path):
    """Bug: the ablation target asked for evaluation tables of the contour cohort, which has no masks."""
    extra = _real_data()
    workdir = _fresh_clone(tmp_path)
    proc = run_snakemake(workdir, "-n", "ablation", *extra)
    outputs = re.findall(r"output: ([^\n]*)", proc.stdout + proc.stderr)
    assert any("results/synthetic/tables/ablation.csv" in line for line in outputs)
    assert not any("results/bivme/" in line for line in outputs)
    assert _written(workdir) == []


@pytest.mark.slow  # plans 1,331 subjects and runs one synthesis job through Snakemake: an end-to-end run
def test_the_paper_cohort_is_planned_and_written_with_four_digit_ids(tmp_path):
    """Bug: 1,331 subjects are planned as sub-0000 .. sub-1330, but synthesis wrote sub-005 for sub-0005."""
    workdir = _fresh_clone(tmp_path)
    paper = ("--configfile", "config/paper.yaml")
    dry = run_snakemake(workdir, "-n", "results/synthetic/qc.csv", *paper)
    outputs = re.findall(r"output: ([^\n]*)", dry.stdout + dry.stderr)
    masks = {m for line in outputs for m in re.findall(r"results/synthetic/data/masks/(sub-\d+)_ED\.nii\.gz", line)}
    assert masks == {f"sub-{i:04d}" for i in range(1331)}
    run_snakemake(workdir, "results/synthetic/data/masks/sub-0005_ED.nii.gz", *paper)
    # the one synthesis job of sub-0005: its masks and truth, and both phases prepared from them
    prepared = [f"results/synthetic/{folder}/sub-0005/{phase}/{name}" for phase in ("ED", "ES")
                for folder, name in (("gt", "lv_endo.vtp"), ("gt", "lv_epi.vtp"), ("gt", "rv.vtp"),
                                     ("inputs", "frame.json"), ("inputs", "input.npz"),
                                     ("points", "planes.json"), ("points", "points.csv"))]
    assert _written(workdir) == sorted(["results/synthetic/data/masks/sub-0005_ED.nii.gz",
                                        "results/synthetic/data/masks/sub-0005_ES.nii.gz",
                                        "results/synthetic/data/truth/sub-0005.json", *prepared])


def test_the_slurm_profile_sets_resources_of_exactly_the_submitted_rules():
    """Every rule that runs as a cluster job has its resources in the profile; target and local rules have none."""
    text = "\n".join(p.read_text() for p in [REPO / "workflow/Snakefile", *sorted((REPO / "rules").glob("*.smk"))])
    rules = set(re.findall(r"^(?:rule|checkpoint) (\w+):", text, re.MULTILINE))
    block = re.search(r"^localrules:\n((?:    \w+,\n)+)", text, re.MULTILINE)
    local = set(re.findall(r"(\w+),", block.group(1)))
    targets = {"all", "atlas", "prepare", "evaluate", "ablation", "robustness", "cycle"}
    profile = yaml.safe_load((REPO / "profiles/slurm/config.yaml").read_text())
    assert local <= rules and targets <= rules and "reconstruct" in rules
    assert set(profile["set-resources"]) == rules - local - targets
