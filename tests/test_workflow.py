"""End-to-end Snakemake runs of the real workflow on a tiny synthetic config (marked slow)."""

from __future__ import annotations

import json
import re

import nibabel as nib
import numpy as np
import pandas as pd
import pytest
import pyvista as pv
import yaml
from matplotlib.image import imread

from conftest import run_snakemake, tiny_config, write_config
from ndm.anatomy import LabelMap
from ndm.prepare.synthetic import SPACING_MM, generate_subject

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def atlas_run(tmp_path_factory):
    """One tiny `atlas` run, interrupted after the first training stage and then resumed."""
    workdir = tmp_path_factory.mktemp("atlas")
    config = tiny_config(4)
    config["cohorts"]["second"] = {"synthetic": {"n": 2, "population": "dilated",
                                                 "split": {"train": 0.5, "val": 0.0, "test": 0.5}},
                                   "labels": {"lv_blood_pool": 1, "lv_myocardium": 2, "rv_blood_pool": 3}}
    write_config(workdir, config)
    first_stage = workdir / "results/models/ndm/stages/0_centre.pt"
    run_snakemake(workdir, str(first_stage.relative_to(workdir)))
    stamp = first_stage.stat().st_mtime_ns
    proc = run_snakemake(workdir, "atlas")
    return workdir, stamp, proc


def test_atlas_writes_every_stage_output(atlas_run):
    workdir, _, _ = atlas_run
    r = workdir / "results"
    labels = LabelMap.from_mapping(tiny_config()["cohorts"]["synthetic"]["labels"])
    for cohort, n, population in (("synthetic", 4, "normal"), ("second", 2, "dilated")):
        table = pd.read_csv(r / cohort / "tables/preparation.csv")
        assert len(table) == 2 * n
        assert (r / cohort / "qc/montage.png").stat().st_size > 10_000
        for subject in table["subject"].unique():
            # the generator's own grid for this subject (the grid fits each heart, so it differs per subject)
            generated = generate_subject(int(subject.split("-")[-1]), 0, population, labels, subject_id=subject)
            for phase in ("ED", "ES"):
                mask = nib.load(r / cohort / f"data/masks/{subject}_{phase}.nii.gz")
                assert mask.shape == generated.labels[phase].shape
                assert mask.header.get_zooms()[:3] == pytest.approx(SPACING_MM)
                for surface in ("lv_endo", "lv_epi", "rv"):
                    assert (r / cohort / f"gt/{subject}/{phase}/{surface}.vtp").exists()
                    assert (r / cohort / f"recon/ndm/{subject}/{phase}/{surface}.vtp").exists()
                points = pd.read_csv(r / cohort / f"points/{subject}/{phase}/points.csv")
                assert list(points.columns) == ["x", "y", "z", "surface", "view", "plane"]
                assert len(points) == 400
                planes = json.loads((r / cohort / f"points/{subject}/{phase}/planes.json").read_text())
                assert len(planes["planes"]) == 13
                params = pd.read_csv(r / cohort / f"recon/ndm/{subject}/{phase}/params.csv")
                assert {"a1p_mm", "a2p_mm", "a3p_mm", "exo_mm", "eyo_mm"} <= set(params.columns)
        atlas = pd.read_csv(r / cohort / "atlas/atlas.csv")
        assert list(atlas.columns) == ["phase", "surface", "parameter", "u", "mean", "sd", "n"]
        assert set(atlas["n"]) == {n}
        assert set(atlas["parameter"]) == {"a1p", "a2p", "a3p", "exo", "eyo", "a1p_septal"}
        parameters = pd.read_csv(r / cohort / "atlas/parameters.csv")
        assert list(parameters.columns) == ["subject", "phase", "surface", "parameter", "u", "value"]
        assert parameters["subject"].nunique() == n
        assert imread(r / cohort / "atlas/fig8.png").shape[:2] == (600, 1400)
        assert (r / cohort / "atlas/fig8.pdf").read_bytes()[:5] == b"%PDF-"
        assert set(pv.read(r / cohort / "atlas/mean_ED.vtp").point_data["surface"]) == {0, 1, 2}
    combined = pd.read_csv(r / "atlas/atlas.csv")
    assert combined.columns[0] == "cohort" and set(combined["cohort"]) == {"synthetic", "second"}
    assert (r / "atlas/fig8_cohorts.png").stat().st_size > 10_000
    summary = (r / "atlas/summary.md").read_text()  # every cohort against the first (atlas.reference)
    assert "against `synthetic`" in summary and "| second | 2 |" in summary and "- **second**:" in summary
    log = pd.read_csv(r / "models/ndm/training_log.csv")
    assert list(log["stage"]) == ["centre", "flow"]
    assert log["val_cd_mm"].notna().all()
    assert (r / "models/ndm/loss_curve.png").stat().st_size > 5_000
    assert (workdir / "logs/train_stage/ndm/1_flow.log").read_text().count("epoch 1/1") == 1


def test_evaluation_tables_cover_every_method(atlas_run):
    workdir, _, _ = atlas_run
    tables = workdir / "results/synthetic/tables"
    recon = pd.read_csv(tables / "reconstruction.csv")
    assert list(recon.columns[:3]) == ["phase", "method", "surface"]
    assert set(recon["method"]) == {"ndm", "template", "fit", "mrnet"}
    assert set(recon["surface"]) == {"lv_endo", "lv_epi", "rv", "mean"}
    assert recon["cd_mm"].between(0, 50).all()
    # every surface and phase has its sampling floor (about 0.5 sqrt(area / n): 2-4 mm at 300 points), below each
    # method's surface-mean CD (no method is perfect here). One surface alone can score below its floor, which is a
    # single draw of two 300-point samplings, and a slightly smaller predicted surface is sampled more densely
    # (seen: template's lv_epi 3.77 against a floor of 3.88 mm).
    means = recon[recon["surface"] == "mean"]
    assert recon["cd_floor_mm"].between(1.0, 6.0).all() and (means["cd_mm"] > means["cd_floor_mm"]).all()
    assert {"s2s_mean_mm", "s2s_p95_mm", "cd_paper_mm2"} <= set(recon.columns)
    assert set(pd.read_csv(tables / "registration.csv")["method"]) == {"ndm", "template", "fit", "mrnet"}
    assert "lv_ef_pct" in pd.read_csv(tables / "clinical.csv").columns
    assert "paper" in (tables / "reconstruction.md").read_text()
    assert (workdir / "results/synthetic/figures/fig6.png").stat().st_size > 10_000


def test_interrupted_training_resumes_after_the_finished_stage(atlas_run):
    workdir, stamp, proc = atlas_run
    assert (workdir / "results/models/ndm/stages/0_centre.pt").stat().st_mtime_ns == stamp
    outputs = re.findall(r"output: ([^\n]*)", proc.stdout + proc.stderr)
    assert any("1_flow.pt" in line for line in outputs)
    assert not any("0_centre.pt" in line for line in outputs)


def test_changed_cohort_reruns_only_that_cohort(atlas_run):
    workdir, _, _ = atlas_run
    changed = workdir / "changed.yaml"  # the second cohort's generator settings change: new content for it alone
    changed.write_text(yaml.safe_dump({"cohorts": {"second": {"synthetic": {"population": "normal"}}}}))
    dry = run_snakemake(workdir, "prepare", "--configfile", str(changed), "--config", "cohorts_only=[second]", "-n",
                        "--quiet", "rules")
    assert "synthesise_subject" in dry.stdout + dry.stderr
    dry_all = run_snakemake(workdir, "prepare", "--configfile", str(changed), "-n")
    outputs = re.findall(r"output: ([^\n]*)", dry_all.stdout + dry_all.stderr)
    assert any("results/second/gt/sub-000/ED/lv_endo.vtp" in line for line in outputs)
    assert not any("results/synthetic/" in line for line in outputs)


def test_a_run_with_another_results_folder_keeps_its_logs_and_benchmarks_there(atlas_run):
    workdir, _, _ = atlas_run
    dry = run_snakemake(workdir, "prepare", "--config", "results=variant", "-n")
    text = dry.stdout + dry.stderr
    logs = re.findall(r"log: ([^\n]*)", text)
    benchmarks = re.findall(r"benchmark: ([^\n]*)", text)
    assert logs and all(line.startswith("variant/logs/") for line in logs)
    assert benchmarks and all(line.startswith("variant/benchmarks/") for line in benchmarks)
