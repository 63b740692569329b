"""Segmentation-stack cohorts (``type: stacks``) without Snakemake: the sheet, the labels (a preset or a
mapping), the planned files of every stage, the input QC of each kind of bad scan, and the clinical table
(mesh indices beside Simpson's)."""

from __future__ import annotations

import json
from pathlib import Path

import nibabel as nib
import numpy as np
import pandas as pd
import pytest
import yaml

from analytic import analytic_heart
from bad_inputs import assert_qc_outcome
from conftest import REPO, minimal_config, require, run_snakemake, tiny_config, write_config
from ndm.anatomy import LabelMap
from ndm.cohorts import load_cohorts, read_sheet
from ndm.errors import InputError
from ndm.evaluate.clinical import INDICES, indices_from_volumes
from ndm.evaluate.clinical_cohort import write_cohort_clinical
from ndm.evaluate.simpson import SIMPSON_INDICES
from ndm.io.nifti import save_label_map
from ndm.io.stack import simpson_volumes
from ndm.validation import QC_COLUMNS, check_stack, validate_cohort
from ndm.workflow import WorkflowPlan
from scans import write_flat_stack, write_scan

SPLIT = {"train": 0.6, "val": 0.2, "test": 0.2}


def _stack_sheet(folder: Path, rows: list[dict]) -> Path:
    sheet = folder / "stacks.tsv"
    pd.DataFrame(rows).to_csv(sheet, sep="\t", index=False)
    return sheet


def _config(sheet: Path, labels="ukbb") -> dict:
    config = minimal_config()
    config["cohorts"]["scans"] = {"sheet": str(sheet), "type": "stacks", "labels": labels}
    config["reconstruct"] = {"refined": {"ndm_refined": {"model": "ndm", "steps": 5}}}
    return config


@pytest.fixture(scope="module")
def scan(tmp_path_factory) -> tuple[Path, Path]:
    """An analytic heart's SAX stack and 4-chamber slice (tests/test_stack.py), UK Biobank numbers."""
    return write_scan(analytic_heart("oblique"), tmp_path_factory.mktemp("scan"))


# --- the sheet and the labels ----------------------------------------------------------------------------------


def test_a_stack_sheet_keeps_its_lax_columns_and_resolves_paths(tmp_path):
    sheet = _stack_sheet(tmp_path, [{"subject": "s1", "phase": "ED", "sax": "sa_ED.nii.gz", "lax_4ch": "la.nii.gz",
                                     "lax_2ch": None, "split": "test", "comment": "dropped"}])
    table = read_sheet(sheet, SPLIT, 0, "stacks")
    assert list(table.columns) == ["subject", "phase", "sax", "split", "lax_2ch", "lax_4ch"]
    cohort = load_cohorts(_config(sheet))["scans"]
    assert cohort.kind == "stacks" and not cohort.has_masks and cohort.labels.source == "ukbb"
    assert cohort.stack_files("s1", "ED") == {"sax": str(tmp_path / "sa_ED.nii.gz"),
                                              "lax_4ch": str(tmp_path / "la.nii.gz")}
    assert cohort.inputs("s1", "ED") == [str(tmp_path / "sa_ED.nii.gz"), str(tmp_path / "la.nii.gz")]
    with pytest.raises(InputError, match="stacks sheet lacks column.s. sax"):
        read_sheet(_stack_sheet(tmp_path, [{"subject": "s1", "phase": "ED", "mask": "x"}]), SPLIT, 0, "stacks")


@pytest.mark.parametrize("labels, message", [
    ("kaggle", "cohorts.scans.labels in the config: unknown label preset 'kaggle': choose one of ukbb, mnms, acdc"),
    ({"lv_blood_pool": 1}, "cohorts.scans.labels in the config: label map lacks lv_myocardium, rv_blood_pool"),
    (None, "cohorts.scans.labels is missing: give a preset (ukbb, mnms, acdc, mmwhs, ndm)"),
])
def test_bad_labels_of_a_stack_cohort_are_one_line_naming_the_key(tmp_path, labels, message):
    sheet = _stack_sheet(tmp_path, [{"subject": "s1", "phase": "ED", "sax": "sa.nii.gz"}])
    config = _config(sheet, labels)
    if labels is None:
        del config["cohorts"]["scans"]["labels"]
    with pytest.raises(ValueError) as err:
        load_cohorts(config)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_preset_or_a_mapping_gives_the_same_numbers(tmp_path):
    sheet = _stack_sheet(tmp_path, [{"subject": "s1", "phase": "ED", "sax": "sa.nii.gz"}])
    by_name = load_cohorts(_config(sheet, "acdc"))["scans"].labels
    by_mapping = load_cohorts(_config(sheet, {"lv_blood_pool": 3, "lv_myocardium": 2, "rv_blood_pool": 1}))
    assert by_name == by_mapping["scans"].labels and by_name.source == "acdc"


# --- the plan --------------------------------------------------------------------------------------------------


def test_every_stage_of_a_stack_cohort_is_planned(tmp_path):
    rows = [{"subject": s, "phase": p, "sax": f"{s}_sa_{p}.nii.gz", "lax_4ch": f"{s}_la_{p}.nii.gz", "split": "test"}
            for s in ("s1", "s2") for p in ("ED", "ES")]
    sheet = _stack_sheet(tmp_path, rows)
    verdicts = pd.DataFrame([{**{k: r[k] for k in ("subject", "phase")}, "file": r["sax"],
                              "status": "rejected" if r["subject"] == "s1" else "ok", "reason": ""} for r in rows],
                            columns=list(QC_COLUMNS))
    verdicts.to_csv(tmp_path / "qc.csv", index=False)
    plan = WorkflowPlan.from_config(_config(sheet), qc_table=lambda cohort: str(tmp_path / "qc.csv"))
    assert plan.cohorts.of_kind("stacks") == ["scans"] and plan.cohorts.pattern("stacks") == "scans"
    assert plan.prepare.stack_files("scans", "s2", "ES") == {"sax": str(tmp_path / "s2_sa_ES.nii.gz"),
                                                             "lax_4ch": str(tmp_path / "s2_la_ES.nii.gz")}
    assert plan.prepare.label_map("scans").describe().startswith("ukbb (lv_blood_pool=1")
    assert plan.prepare.outputs("scans") == ["results/scans/points/s2/ED/points.csv",
                                             "results/scans/points/s2/ES/points.csv", "results/scans/qc.csv",
                                             "results/scans/tables/preparation.csv"]
    assert plan.recon.inputs("scans", "ndm")["planes"] == ["results/scans/points/s2/ED/planes.json",
                                                           "results/scans/points/s2/ES/planes.json"]
    cases = plan.fidelity.clinical_cases("scans")
    assert [(c["subject"], c["phase"], c["sax"]) for c in cases] == [
        ("s2", "ED", str(tmp_path / "s2_sa_ED.nii.gz")), ("s2", "ES", str(tmp_path / "s2_sa_ES.nii.gz"))]
    assert plan.fidelity.clinical_inputs("scans") == [c["sax"] for c in cases] + ["results/scans/recon/ndm",
                                                                                 "results/scans/recon/ndm_refined"]
    assert plan.fidelity.simpson_labels("scans").source == "ukbb" and plan.fidelity.simpson_labels("syn") is None
    evaluate = plan.cohort_files("evaluate", "scans")
    assert evaluate == plan.fidelity.outputs("scans") and "results/scans/tables/clinical.csv" in evaluate
    assert plan.cohort_files("ablation", "scans") == [] and "scans" not in plan.evaluation.cohort_names()


def test_the_real_config_plans_the_ukbb_stacks():
    """config/real.yaml's ukbb cohort: config/ukbb.tsv points at ../shared/data/real/ukbb-demo1 (ED, ES)."""
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    ukbb = yaml.safe_load((REPO / "config/real.yaml").read_text())["cohorts"]["ukbb"]
    config["cohorts"]["ukbb"] = {**ukbb, "sheet": str(REPO / ukbb["sheet"])}
    cohort = WorkflowPlan.from_config(config).cohorts.configured["ukbb"]
    assert cohort.kind == "stacks" and cohort.labels.source == "ukbb" and cohort.subject_phases == [
        ("ukbb1", "ED"), ("ukbb1", "ES")]
    files = cohort.stack_files("ukbb1", "ES")
    assert files["sax"].endswith("shared/data/real/ukbb-demo1/seg_sa_ES.nii.gz")
    assert files["lax_4ch"].endswith("shared/data/real/ukbb-demo1/seg4_la_4ch_ES.nii.gz")


# --- input QC of bad scans -------------------------------------------------------------------------------------


def _shifted_lax(lax: Path, out: Path, shift_mm: float) -> Path:
    """The LAX file moved ``shift_mm`` along its first in-plane axis: its plane still passes the heart, but its
    LV lies beside the SAX stack's (another frame of reference)."""
    image = nib.load(str(lax))
    affine = image.affine.copy()
    affine[:3, 3] += shift_mm * affine[:3, 0] / np.linalg.norm(affine[:3, 0])
    save_label_map(out, np.asanyarray(image.dataobj), affine)
    return out


def test_qc_of_each_kind_of_bad_scan(scan, tmp_path):
    sax, lax = scan
    flat = write_flat_stack(tmp_path / "flat.nii.gz")
    _, far = write_scan(analytic_heart("oblique"), tmp_path, lax_frame_shift_mm=120.0)
    beside = _shifted_lax(lax, tmp_path / "seg_la_4ch_beside.nii.gz", 80.0)
    ukbb = LabelMap.preset("ukbb")
    assert check_stack(sax, [str(lax)], ukbb).status == "ok"
    cases = [
        (flat, [], ukbb, "flat.nii.gz: stack affine puts the slices on top of each other", "valid sform"),
        (sax, [far], ukbb, "seg_la_4ch.nii.gz: its plane lies 1", "of one scan"),
        (sax, [beside], ukbb, "seg_la_4ch_beside.nii.gz: LAX slice lax4ch does not overlap the SAX heart",
         "of one scan"),
        (sax, [], LabelMap.preset("mmwhs"), "seg_sa.nii.gz: mmwhs label(s) lv_blood_pool=500",
         "presets that fit: ukbb, mnms, acdc) (set the cohort's labels: in the config"),
    ]
    for sax_file, lax_files, labels, problem, fix in cases:
        verdict = check_stack(sax_file, [str(f) for f in lax_files], labels)
        assert verdict.status == "rejected" and verdict.reason.startswith(problem), verdict.reason
        assert fix in verdict.reason and "\n" not in verdict.reason
    swapped = check_stack(sax, [], LabelMap.preset("acdc"))
    assert swapped.status == "warning" and "use --labels ukbb" in swapped.reason


def test_a_lax_slice_beside_the_heart_stops_import_stack(scan, tmp_path, ndm_cli):
    sax, lax = scan
    beside = _shifted_lax(lax, tmp_path / "seg_la_4ch_beside.nii.gz", 80.0)
    proc = ndm_cli("import-stack", str(sax), "--lax", str(beside), "--labels", "ukbb",
                   "--out", str(tmp_path / "o/p.csv"))
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert str(beside) in lines[0] and "does not overlap the SAX heart" in lines[0] and "of one scan" in lines[0]
    assert not (tmp_path / "o").exists()


def test_validate_cohort_lists_every_stack_with_its_verdict(scan, tmp_path):
    sax, lax = scan
    flat = write_flat_stack(tmp_path / "flat.nii.gz")
    rows = [{"subject": "good", "phase": "ED", "sax": str(sax), "lax_4ch": str(lax), "split": "test"},
            {"subject": "flat", "phase": "ED", "sax": str(flat), "split": "test"},
            {"subject": "gone", "phase": "ED", "sax": str(tmp_path / "absent.nii.gz"), "split": "test"}]
    cohort = load_cohorts(_config(_stack_sheet(tmp_path, rows)))["scans"]
    verdicts = validate_cohort(cohort, cache=tmp_path / "cache.json")
    assert list(verdicts["status"]) == ["ok", "rejected", "rejected"]
    assert verdicts["file"].tolist() == [str(sax), str(flat), str(tmp_path / "absent.nii.gz")]
    assert verdicts["reason"].iloc[2] == ("absent.nii.gz: file not found (check the sax and lax_* columns of the "
                                          "cohort sheet)")


# --- the clinical table ------------------------------------------------------------------------------------------


def _box_mesh(folder: Path, size_mm: dict[str, float]) -> Path:
    """Closed cubes of the given edge (mm) as lv_endo, lv_epi, rv: volumes edge^3 / 1000 mL."""
    import pyvista as pv

    folder.mkdir(parents=True, exist_ok=True)
    for surface, edge in size_mm.items():
        pv.Cube(x_length=edge, y_length=edge, z_length=edge).triangulate().save(str(folder / f"{surface}.vtp"))
    return folder


def test_clinical_table_puts_simpsons_indices_beside_the_meshes(scan, tmp_path):
    sax, _ = scan
    ukbb = LabelMap.preset("ukbb")
    edges = {"ED": {"lv_endo": 50.0, "lv_epi": 60.0, "rv": 55.0}, "ES": {"lv_endo": 40.0, "lv_epi": 55.0, "rv": 45.0}}
    cases = [{"subject": "s1", "phase": p, "sax": str(sax),
              "recon_dirs": {"ndm": str(_box_mesh(tmp_path / "ndm" / p, edges[p]))}} for p in ("ED", "ES")]
    table = write_cohort_clinical(cases, ["ndm"], tmp_path / "tables" / "clinical.csv", ukbb)
    assert list(table.columns) == ["method", "subject", *[f"{k}{x}" for k in SIMPSON_INDICES
                                                          for x in ("", "_simpson", "_diff")]]
    row = table.iloc[0]
    assert row["lv_edv_ml"] == pytest.approx(125.0) and row["lv_esv_ml"] == pytest.approx(64.0)
    assert row["lv_ef_pct"] == pytest.approx(48.8) and row["rv_edv_ml"] == pytest.approx(55.0 ** 3 / 1000)
    simpson = simpson_volumes(sax, ukbb)  # the same scan at both phases: EF 0
    expected = indices_from_volumes(*[{"lv_blood_ml": simpson["lv_blood_pool_ml"],
                                       "lv_myo_ml": simpson["lv_myocardium_ml"],
                                       "rv_blood_ml": simpson["rv_blood_pool_ml"]}] * 2)
    for k in SIMPSON_INDICES:
        assert row[f"{k}_simpson"] == pytest.approx(expected[k], rel=1e-5), k
        assert row[f"{k}_diff"] == pytest.approx(row[k] - expected[k], abs=1e-6), k
    written = pd.read_csv(tmp_path / "tables" / "clinical.csv")
    assert written.shape == table.shape and written["lv_edv_ml_simpson"].iloc[0] == pytest.approx(
        simpson["lv_blood_pool_ml"], rel=1e-5)


def test_clinical_table_of_a_contour_cohort_has_no_simpson_columns(tmp_path):
    cases = [{"subject": "p1", "phase": p, "recon_dirs": {"ndm": str(_box_mesh(tmp_path / p, {
        "lv_endo": 50.0, "lv_epi": 60.0, "rv": 55.0}))}} for p in ("ED", "ES")]
    table = write_cohort_clinical(cases, ["ndm"], tmp_path / "clinical.csv")
    assert list(table.columns) == ["method", "subject", *INDICES] and table["lv_ef_pct"].iloc[0] == pytest.approx(0.0)


# --- through the real workflow -----------------------------------------------------------------------------------


def _bad_scans(folder: Path) -> tuple[Path, dict[str, tuple[str, str]]]:
    """A stack sheet: the analytic scan as the good subject (ED and ES), and one subject per kind of bad scan
    (ED only); returns the sheet and, per subject, the expected QC status and a fragment of the reason."""
    folder.mkdir(parents=True, exist_ok=True)
    heart = analytic_heart("oblique")
    sax, lax = write_scan(heart, folder)
    (folder / "far").mkdir()
    _, far = write_scan(heart, folder / "far", lax_frame_shift_mm=120.0)
    beside = _shifted_lax(lax, folder / "seg_la_4ch_beside.nii.gz", 80.0)
    image = nib.load(str(sax))
    data = np.asanyarray(image.dataobj)
    renumbered = folder / "seg_sa_mmwhs.nii.gz"
    save_label_map(renumbered, np.select([data == 1, data == 2, data == 3], [500, 205, 600], 0), image.affine)
    flat = write_flat_stack(folder / "flat.nii.gz")
    subjects = {"good": (sax, lax, ("ok", "")),
                "flat": (flat, None, ("rejected", "on top of each other")),
                "far": (sax, far, ("rejected", "mm from the centre of the heart")),
                "beside": (sax, beside, ("rejected", "does not overlap the SAX heart")),
                "numbers": (renumbered, None, ("rejected", "ukbb label(s) lv_blood_pool=1, lv_myocardium=2"))}
    rows = [{"subject": name, "phase": phase, "sax": str(s), "lax_4ch": str(l) if l else None, "split": "test"}
            for name, (s, l, _) in subjects.items() for phase in (("ED", "ES") if name == "good" else ("ED",))]
    return _stack_sheet(folder, rows), {name: expected for name, (_, _, expected) in subjects.items()}


@pytest.mark.slow
def test_a_stack_cohort_runs_end_to_end_and_qc_skips_each_bad_scan(tmp_path):
    """Tiny model, then the stack cohort: QC skips every bad scan (listed in qc.csv), the good one is imported,
    reconstructed and tabulated (fidelity, clinical indices beside Simpson's)."""
    sheet, expected = _bad_scans(tmp_path / "scans")
    config = tiny_config(2)
    config["cohorts"]["scans"] = {"sheet": str(sheet), "type": "stacks", "labels": "ukbb"}
    config["cohorts_only"] = ["scans"]
    config["qc"] = {"render": False}
    write_config(tmp_path, config)
    run_snakemake(tmp_path, "results/scans/tables/clinical.csv", "results/scans/tables/fidelity.csv")
    assert_qc_outcome(tmp_path, "scans", expected, prepared={"ok"})
    clinical = pd.read_csv(tmp_path / "results/scans/tables/clinical.csv")
    assert clinical[["method", "subject"]].values.tolist() == [["ndm", "good"]]
    simpson = simpson_volumes(sheet.parent / "seg_sa.nii.gz", LabelMap.preset("ukbb"))
    assert clinical["lv_edv_ml_simpson"].iloc[0] == pytest.approx(simpson["lv_blood_pool_ml"], rel=1e-4)
    assert np.isfinite(clinical["lv_edv_ml"].iloc[0]) and clinical["lv_edv_ml"].iloc[0] > 0
    fidelity = pd.read_csv(tmp_path / "results/scans/tables/fidelity.csv")
    assert set(fidelity["method"]) == {"ndm"} and (fidelity["n_points"] > 0).all()
    provenance = json.loads((tmp_path / "results/scans/points/good/ED/planes.json").read_text())["stack"]
    assert provenance["labels"].startswith("ukbb (lv_blood_pool=1")
    assert provenance["skipped_slices"] == ["sax00", "sax09"]  # no structure there: no points, no plane


@pytest.mark.slow
@pytest.mark.real
def test_the_ukbb_cohort_of_the_real_config_prepares_through_the_workflow(tmp_path):
    """config/real.yaml's ukbb cohort (config/ukbb.tsv -> ../shared/data/real/ukbb-demo1): QC passes both
    phases and the import gives the cloud of docs/inputs.md with Simpson's volumes in the planes JSON."""
    ukbb = yaml.safe_load((REPO / "config/real.yaml").read_text())["cohorts"]["ukbb"]
    sheet = REPO / ukbb["sheet"]
    require(all(Path(p).exists() for p in read_sheet(sheet, SPLIT, 0, "stacks")["sax"]),
            "real data folder ukbb-demo1 is absent")
    config = tiny_config(2)
    config["cohorts"] = {"ukbb": {**ukbb, "sheet": str(sheet)}}
    config["qc"] = {"render": False}
    write_config(tmp_path, config)
    run_snakemake(tmp_path, "prepare")
    qc = pd.read_csv(tmp_path / "results/ukbb/qc.csv")
    assert qc["status"].tolist() == ["ok", "ok"]
    table = pd.read_csv(tmp_path / "results/ukbb/tables/preparation.csv")
    assert table[["phase", "n_lv_endo_sax", "n_lv_endo_lax", "n_planes"]].values.tolist() == [
        ["ED", 820, 146, 10], ["ES", 411, 67, 9]]
    stack = json.loads((tmp_path / "results/ukbb/points/ukbb1/ED/planes.json").read_text())["stack"]
    assert stack["labels"].startswith("ukbb") and stack["simpson"]["lv_blood_pool_ml"] == pytest.approx(165.6, abs=0.05)
