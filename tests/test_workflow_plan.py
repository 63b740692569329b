"""ndm.workflow without Snakemake: the typed config (defaults, errors) and the planned files of every stage,
on cohorts written to a temporary folder (a synthetic cohort, a sheet of label maps, a contour sheet)."""

from __future__ import annotations

import copy
import runpy
from dataclasses import asdict
from functools import partial
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest
import yaml

from conftest import REPO, minimal_config, tiny_config
from ndm.anatomy import PHASES, SURFACES
from ndm.prepare.normalise import DEFAULT_EXTENT
from ndm.refine import RefineSettings
from ndm.validation import QC_COLUMNS, qc_stop_reason
from ndm.workflow import WorkflowConfig, WorkflowPlan
from ndm.workflow.layout import Layout

LABELS = {"lv_blood_pool": 1, "lv_myocardium": 2, "rv_blood_pool": 3}
PEERS = ("peer_lv_endo", "peer_lv_epi", "peer_rv")


class QCNotRun(Exception):
    """What the stand-in for the input-QC checkpoint raises for a cohort whose QC table is not there yet."""


@pytest.fixture
def sheets(tmp_path) -> dict[str, Path]:
    """A mask sheet (subjects m1-m3, m2 rejected by QC, m3 in train) and a contour sheet (c1 rejected, c2 ok,
    with a peer's meshes), and their QC tables."""
    rows = [{"subject": s, "phase": p, "mask": f"masks/{s}_{p}.nii.gz", "split": split}
            for s, split in (("m1", "test"), ("m2", "test"), ("m3", "train")) for p in ("ED", "ES")]
    pd.DataFrame(rows).to_csv(tmp_path / "masks.tsv", sep="\t", index=False)
    gp = [{"subject": s, "phase": "ED", "gp": f"gp/{s}.txt", "slices": "gp/slices.txt", "split": "test",
           **{c: f"peer/{s}_{c}.vtk" for c in PEERS}} for s in ("c1", "c2")]
    pd.DataFrame(gp).to_csv(tmp_path / "contours.tsv", sep="\t", index=False)
    for name, bad, subjects in (("hr", "m2", rows), ("clin", "c1", gp)):
        verdicts = [{"subject": r["subject"], "phase": r["phase"], "file": "x",
                     **({"status": "rejected", "reason": "broken"} if r["subject"] == bad else {"status": "ok"})}
                    for r in subjects]
        pd.DataFrame(verdicts, columns=list(QC_COLUMNS)).to_csv(tmp_path / f"{name}_qc.csv", index=False)
    return {"masks": tmp_path / "masks.tsv", "contours": tmp_path / "contours.tsv", "folder": tmp_path}


def _config_with_sheets(sheets) -> dict:
    config = minimal_config()
    config["cohorts"]["hr"] = {"sheet": str(sheets["masks"]), "labels": LABELS}
    config["cohorts"]["clin"] = {"sheet": str(sheets["contours"]), "type": "contours"}
    config["reconstruct"] = {"refined": {"ndm_refined": {"model": "ndm", "steps": 5}}}
    return config


def _plan(config, sheets=None) -> WorkflowPlan:
    """The plan, with QC tables from ``sheets`` (sheet cohorts) or a QC that has not run."""
    def qc_table(cohort: str) -> str:
        if sheets is None:
            raise QCNotRun(cohort)
        return str(sheets["folder"] / f"{cohort}_qc.csv")
    return WorkflowPlan.from_config(config, qc_table=qc_table)


# --- the typed config -------------------------------------------------------------------------------------


def test_every_default_of_the_typed_config():
    config = WorkflowConfig.from_dict(minimal_config())
    assert (config.results, config.logs, config.benchmarks) == ("results", "logs", "benchmarks")
    assert (config.on_bad_input, config.device, config.seed, config.cohorts_only) == ("skip", "cpu", 0, ())
    assert config.mesh_format == "vtp"
    assert config.extent == DEFAULT_EXTENT and config.qc_render is True
    assert config.evaluate.methods == ("ndm",) and config.evaluate.cohorts is None
    assert (config.evaluate.split, config.evaluate.n_points, config.evaluate.seed) == ("test", 3000, 0)
    assert config.evaluate.residual is True and config.evaluate.figure_subjects == 2
    assert (config.atlas.model, config.atlas.split) == ("ndm", "all")
    assert config.reconstruct_all == ("ndm",) and config.fidelity_methods == ("ndm",)
    assert (config.template_model, config.fit, config.ablation_models) == ("ndm", {}, ())
    assert config.main_models == ["ndm"] and config.normalisation == {} and config.model == {}


def test_another_results_folder_keeps_its_logs_and_benchmarks():
    config = WorkflowConfig.from_dict({**minimal_config(), "results": "results/variant"})
    assert (config.logs, config.benchmarks) == ("results/variant/logs", "results/variant/benchmarks")
    layout = WorkflowPlan.from_config({**minimal_config(), "results": "results/variant"}).layout
    assert layout.log("reconstruct", "{cohort}/{method}") == "results/variant/logs/reconstruct/{cohort}/{method}.log"
    assert layout.benchmark("atlas_cohorts", "x") == "results/variant/benchmarks/atlas_cohorts/x.tsv"


def test_atlas_model_defaults_to_the_first_model_without_ndm():
    config = minimal_config()
    config["models"] = {"mine": {"cohorts": ["syn"]}, "other": {"cohorts": ["syn"]}}
    assert WorkflowConfig.from_dict(config).atlas.model == "mine"


@pytest.mark.parametrize("key, value, message", [
    ("atlas", {"split": "sometimes"}, "atlas.split is 'sometimes'; use all, train, val or test"),
    ("atlas", {"model": "ghost"}, "atlas.model 'ghost' is not under models: (ndm)"),
    ("reconstruct", {"refined": {"r": {"model": "ghost"}}},
     "reconstruct.refined.r.model 'ghost' is not under models: (ndm)"),
    ("reconstruct", {"refined": {"r": {"model": "ndm", "stepz": 3}}}, "unknown key(s) refinement.stepz"),
    ("reconstruct", {"refined": {"r": {"model": "ndm", "passes": 4, "steps": 5}}},
     "refinement.passes > 1 averages forward passes and refinement starts from one"),
    ("evaluate", {"split": "half"}, "evaluate.split is 'half'; use all, train, val or test"),
    ("on_bad_input", "ignore", "on_bad_input is 'ignore'; use skip or fail"),
    ("mesh_format", "gltf", "mesh_format is 'gltf'; use vtp, vtk, obj, stl or ply"),
])
def test_bad_config_values_raise_one_clear_line(key, value, message):
    with pytest.raises(ValueError) as err:
        WorkflowConfig.from_dict({**minimal_config(), key: value})
    assert message in str(err.value) and "\n" not in str(err.value)


def test_schema_mesh_format_is_the_typed_views_choices():
    import jsonschema

    from ndm.io.formats import MESH_FORMATS

    schema = yaml.safe_load((REPO / "workflow" / "schemas" / "config.schema.yaml").read_text())
    key = schema["properties"]["mesh_format"]
    assert tuple(key["enum"]) == MESH_FORMATS
    jsonschema.validate("obj", key)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate("gltf", key)


def test_methods_are_the_models_and_the_refined_entries():
    config = minimal_config()
    config["models"]["ndm_un"] = {"cohorts": ["syn"], "training": {"supervision": "sparse"}, "model": {"latent": 8}}
    config["training"] = {"lr": 0.01, "supervision": "dense"}
    config["model"] = {"latent": 16, "global_deformation": True}
    config["reconstruct"] = {"models": ["ndm"], "refined": {"shifts": {"model": "ndm_un", "steps": 7,
                                                                      "slice_shifts": True}}}
    typed = WorkflowConfig.from_dict(config)
    assert list(typed.methods) == ["ndm", "ndm_un", "shifts"]
    assert typed.methods["shifts"].model == "ndm_un" and typed.methods["ndm"].refine_params == {}
    assert typed.methods["shifts"].refine_params == asdict(RefineSettings(steps=7, slice_shifts=True))
    assert typed.fidelity_methods == ("ndm", "shifts")
    training = typed.training_settings("ndm_un")
    assert (training.lr, training.supervision) == (0.01, "sparse")
    assert typed.model_config("ndm_un") == {"latent": 8, "global_deformation": True}
    assert typed.model_config("ndm") == {"latent": 16, "global_deformation": True}


def test_layout_fills_the_given_fields_and_keeps_the_others_as_wildcards():
    layout = Layout("out")
    assert layout.path("points", cohort="c") == "out/c/points/{subject}/{phase}/points.csv"
    assert layout.path("table", cohort="c", name="metrics.csv") == "out/c/tables/metrics.csv"
    assert layout.path("recon_method") == "out/{cohort}/recon/{method}"


# --- cohorts and input QC ------------------------------------------------------------------------------------


def test_building_the_plan_reads_no_qc_table_and_synthetic_cohorts_never_wait(sheets):
    plan = _plan(_config_with_sheets(sheets))  # QC has not run: any read would raise QCNotRun
    assert plan.cohorts.names == ["syn", "hr", "clin"]
    assert plan.cohorts.pattern("contours") == "clin" and plan.cohorts.pattern("synthetic", "masks") == "syn|hr"
    assert plan.cohorts.pattern("nothing") == "(?!x)x"
    assert len(plan.prepare.outputs("syn")) == 4 * 2 * 3 + 3
    inputs = plan.target_inputs("prepare")
    assert len(inputs) == 3 and all(callable(f) for f in inputs)
    assert inputs[0](None) == plan.prepare.outputs("syn")
    with pytest.raises(QCNotRun):
        inputs[1](None)


def test_job_runtimes_are_sized_before_qc_from_the_planned_cases(sheets):
    """Bug: runtimes read the QC table, and Snakemake >= 9.17 cannot evaluate a resource that waits for it."""
    plan = _plan(_config_with_sheets(sheets))  # QC has not run: any read would raise QCNotRun
    assert plan.cohorts.planned_count("hr", "test") == 4 and plan.cohorts.planned_count("hr", "all") == 6
    assert plan.evaluation.method_runtime("hr") == 10 + 4
    assert plan.evaluation.table_runtime("hr") == 5
    assert plan.fidelity.runtime("clin") == 5 + 2
    assert plan.recon.runtime("hr", "ndm") == 5 + 6 // 10
    assert plan.recon.runtime("hr", "ndm_refined") == 5 + 4
    assert plan.robustness.slice_runtime("hr") == 5
    assert plan.robustness.method_runtime("hr", "fit") == 10 + len(plan.robustness.levels) * 4
    with pytest.raises(QCNotRun):
        plan.evaluation.cases("hr")


def test_rejected_subjects_leave_every_stage_of_a_sheet_cohort(sheets):
    plan = _plan(_config_with_sheets(sheets), sheets)
    assert plan.cohorts.configured["hr"].subjects == ["m1", "m2", "m3"]
    assert plan.cohorts["hr"].subjects == ["m1", "m3"] and plan.cohorts["clin"].subjects == ["c2"]
    assert plan.prepare.outputs("hr") == [
        "results/hr/gt/m1/ED/lv_endo.vtp", "results/hr/gt/m1/ES/lv_endo.vtp", "results/hr/gt/m3/ED/lv_endo.vtp",
        "results/hr/gt/m3/ES/lv_endo.vtp", "results/hr/points/m1/ED/points.csv", "results/hr/points/m1/ES/points.csv",
        "results/hr/points/m3/ED/points.csv", "results/hr/points/m3/ES/points.csv",
        "results/hr/inputs/m1/ED/input.npz", "results/hr/inputs/m1/ES/input.npz", "results/hr/inputs/m3/ED/input.npz",
        "results/hr/inputs/m3/ES/input.npz", "results/hr/qc.csv", "results/hr/tables/preparation.csv",
        "results/hr/qc/montage.png"]
    assert plan.prepare.outputs("clin") == ["results/clin/points/c2/ED/points.csv", "results/clin/qc.csv",
                                            "results/clin/tables/preparation.csv"]
    assert plan.prepare.qc_titles("hr") == ["m1 ED", "m1 ES", "m3 ED", "m3 ES"]
    masks = plan.prepare.table_inputs("hr")["masks"]
    assert [Path(m).name for m in masks] == ["m1_ED.nii.gz", "m1_ES.nii.gz", "m3_ED.nii.gz", "m3_ES.nii.gz"]
    assert plan.prepare.table_inputs("clin")["masks"] == []


def test_qc_checks_every_listed_input_that_exists(sheets):
    plan = _plan(_config_with_sheets(sheets), sheets)
    (sheets["folder"] / "masks").mkdir()
    for name in ("m1_ED", "m2_ED"):
        (sheets["folder"] / f"masks/{name}.nii.gz").write_bytes(b"x")
    assert [Path(f).name for f in plan.prepare.qc_inputs("hr")] == ["m1_ED.nii.gz", "m2_ED.nii.gz"]
    assert plan.prepare.qc_inputs("syn")[:2] == ["results/syn/data/masks/sub-000_ED.nii.gz",
                                                 "results/syn/data/masks/sub-000_ES.nii.gz"]
    assert plan.prepare.qc_runtime("syn") == 5
    assert plan.prepare.contour_files("clin", "c2", "ED") == {"gp": str(sheets["folder"] / "gp/c2.txt"),
                                                              "slices": str(sheets["folder"] / "gp/slices.txt")}


def test_qc_stops_the_run_on_a_generator_bug_or_with_fail():
    verdicts = pd.DataFrame([{"subject": "s1", "phase": "ED", "status": "rejected", "reason": "mask is empty",
                              "file": "m.nii.gz"}], columns=list(QC_COLUMNS))
    line = "m.nii.gz (cohort c, subject s1 ED): mask is empty; fix or remove the input, or set on_bad_input: skip"
    assert qc_stop_reason(verdicts, "c", "masks", "fail") == f"input QC rejected {line}"
    assert qc_stop_reason(verdicts, "c", "masks", "skip") is None
    assert qc_stop_reason(verdicts, "c", "synthetic", "skip") == (
        f"a generated mask failed input QC (a generator bug): {line}")
    assert qc_stop_reason(verdicts.assign(status="warning"), "c", "contours", "fail") is None


# --- training and reconstruction -------------------------------------------------------------------------


def test_stage_checkpoints_and_training_inputs():
    config = minimal_config()
    config["training"] = {"stages": [{"name": "centre", "epochs": 1}, {"name": "flow", "epochs": 2}],
                          "phases": ["ED"]}
    plan = _plan(config)
    assert plan.train.stage_names("ndm") == ["centre", "flow"]
    assert plan.train.stage_files("ndm") == ["results/models/ndm/stages/0_centre.pt",
                                             "results/models/ndm/stages/1_flow.pt"]
    assert plan.train.stage_files("ndm", "stage_log")[1] == "results/models/ndm/stages/1_flow.csv"
    train = plan.cohorts["syn"].subjects_in("train")
    first = plan.train.stage_inputs("ndm", 0)
    assert first == {"train": [f"results/syn/inputs/{s}/ED/input.npz" for s in train],
                     "val": [f"results/syn/inputs/{s}/ED/input.npz" for s in plan.cohorts["syn"].subjects_in("val")]}
    assert plan.train.stage_inputs("ndm", 1)["previous"] == "results/models/ndm/stages/0_centre.pt"
    assert plan.train.gpus == 0 and _plan({**config, "device": "cuda"}).train.gpus == 1
    retrain = _plan({**config, "training": {**config["training"], "stages": [{"name": "flow", "epochs": 2}],
                                            "init_from": "models/base.pt"}})
    assert retrain.train.stage_inputs("ndm", 0)["init"] == "models/base.pt"  # Snakemake waits for, and tracks, it


def test_a_model_trained_on_an_unknown_cohort_is_one_clear_line():
    config = minimal_config()
    config["models"]["ndm"]["cohorts"] = ["syn", "gone"]
    with pytest.raises(ValueError, match=r"^models.ndm.cohorts names unknown cohort\(s\) gone; configured: syn$"):
        _plan(config).train.inputs("ndm", "train")


def test_reconstruction_cases_by_method(sheets):
    config = _config_with_sheets(sheets)
    config["models"]["nmf"] = {"cohorts": ["syn"]}
    config["reconstruct"]["models"] = ["ndm"]
    plan = _plan(config, sheets)
    test = plan.cohorts["syn"].subjects_in("test")
    assert plan.recon.cases("syn", "ndm") == [(s, p) for s in plan.cohorts["syn"].subjects for p in ("ED", "ES")]
    assert plan.recon.cases("syn", "nmf") == [(s, p) for s in test for p in ("ED", "ES")]
    assert plan.recon.cases("syn", "ndm_refined") == plan.recon.cases("syn", "nmf")
    assert plan.recon.cases("hr", "nmf") == [("m1", "ED"), ("m1", "ES")]
    inputs = plan.recon.inputs("hr", "ndm_refined")
    assert inputs == {"points": ["results/hr/points/m1/ED/points.csv", "results/hr/points/m1/ES/points.csv"],
                      "planes": ["results/hr/points/m1/ED/planes.json", "results/hr/points/m1/ES/planes.json"],
                      "model": "results/models/ndm/model.pt"}
    assert plan.recon.out_dirs("hr", "ndm_refined") == ["results/hr/recon/ndm_refined/m1/ED",
                                                        "results/hr/recon/ndm_refined/m1/ES"]
    assert plan.recon.runtime("hr", "ndm_refined") == 5 + 4 and plan.recon.runtime("syn", "ndm") == 5
    assert plan.recon.outputs("hr") == ["results/hr/recon/ndm", "results/hr/recon/nmf"]
    assert plan.recon.method_pattern == "ndm|nmf|ndm_refined"
    with pytest.raises(ValueError, match="method 'fit' is neither under models: nor reconstruct.refined:"):
        plan.recon.method("fit")


def test_a_pretrained_model_is_read_from_its_file_and_never_trained(sheets):
    config = _config_with_sheets(sheets)
    config["models"]["ndm_pretrained"] = {"checkpoint": "models/ndm_pretrained.pt"}
    plan = _plan(config, sheets)
    assert plan.config.models["ndm_pretrained"].pretrained and not plan.config.models["ndm"].pretrained
    assert plan.recon.inputs("hr", "ndm_pretrained")["model"] == "models/ndm_pretrained.pt"
    assert plan.recon.method_spec("ndm_pretrained", "evaluate.methods")["checkpoint"] == "models/ndm_pretrained.pt"
    assert plan.recon.inputs("hr", "ndm")["model"] == "results/models/ndm/model.pt"
    assert plan.config.main_models == ["ndm"] and plan.config.trained_models == ["ndm"]
    assert "ndm_pretrained" in plan.config.methods


@pytest.mark.parametrize("spec", [{"cohorts": ["syn"], "checkpoint": "m.pt"}, {"training": {"lr": 0.1}}])
def test_a_model_needs_cohorts_or_a_checkpoint_not_both(spec):
    config = minimal_config()
    config["models"]["odd"] = spec
    with pytest.raises(ValueError, match="models.odd needs either cohorts .* or checkpoint") as err:
        WorkflowConfig.from_dict(config)
    assert "\n" not in str(err.value)


def test_template_sources_are_the_train_reconstructions_of_its_model():
    plan = _plan(minimal_config())
    train = plan.cohorts["syn"].subjects_in("train")
    sources = plan.recon.template_sources()
    assert sources == {"folders": [f"results/syn/recon/ndm/{s}/{p}" for s in train for p in ("ED", "ES")],
                       "inputs": ["results/syn/recon/ndm"]}
    config = minimal_config()
    config["reconstruct"] = {"models": []}
    with pytest.raises(ValueError, match="^baselines.template_model 'ndm' reconstructs only the test split of "
                                         "cohort syn, not sub-.*; add it to reconstruct.models$"):
        _plan(config).recon.template_sources()
    with pytest.raises(ValueError, match=r"^baselines.template_model 'nmf' is not under models: \(ndm\)$"):
        _plan({**minimal_config(), "baselines": {"template_model": "nmf"}}).recon.template_sources()


# --- evaluation, figures, fidelity, atlas --------------------------------------------------------------------


def test_evaluation_cases_figures_and_inputs(sheets):
    config = _config_with_sheets(sheets)
    config["evaluate"] = {"methods": ["ndm", "fit"], "split": "all", "figure_subjects": ["m3", "zz"]}
    plan = _plan(config, sheets)
    cases = plan.evaluation.cases("hr", "fit")
    assert [(c["subject"], c["phase"], c["split"]) for c in cases] == [
        ("m1", "ED", "test"), ("m1", "ES", "test"), ("m3", "ED", "train"), ("m3", "ES", "train")]
    assert cases[0]["gt_dir"] == "results/hr/gt/m1/ED" and cases[0]["recon_dir"] == "results/hr/recon/fit/m1/ED"
    assert cases[0]["mask"] == str(sheets["folder"] / "masks/m1_ED.nii.gz")
    ndm = plan.evaluation.method_inputs("hr", "ndm")
    assert ndm["recon"] == ["results/hr/recon/ndm"] and len(ndm["gt"]) == 4 * 3
    fit = plan.evaluation.method_inputs("hr", "fit")["recon"]
    assert fit == ["results/hr/recon/fit"]  # one baseline job per cohort writes the folder
    assert plan.recon.clouds("hr", "fit")["points"] == ["results/hr/points/m1/ED/points.csv",
                                                        "results/hr/points/m1/ES/points.csv",
                                                        "results/hr/points/m3/ED/points.csv",
                                                        "results/hr/points/m3/ES/points.csv"]
    assert plan.recon.out_dirs("hr", "fit")[0] == "results/hr/recon/fit/m1/ED"
    assert plan.recon.method_spec("fit", "x")["kind"] == "fit" and plan.recon.baseline_runtime("hr", "fit") == 5 + 6 // 5
    assert plan.evaluation.figure_subjects("hr") == ["m3"]
    assert [c["subject"] for c in plan.evaluation.fig6_cases("hr")] == ["m3", "m3"]
    fig7 = plan.evaluation.fig7_case("hr")
    assert fig7["subject"] == "m3" and fig7["recon_dirs"]["fit"] == ("results/hr/recon/fit/m3/ED",
                                                                      "results/hr/recon/fit/m3/ES")
    figure_inputs = plan.evaluation.figure_inputs("hr")
    assert "results/hr/recon/ndm" in figure_inputs and "results/hr/recon/fit" in figure_inputs
    assert not any("/m1/" in f for f in figure_inputs) and figure_inputs == sorted(figure_inputs)
    assert plan.evaluation.table_inputs("hr")["metrics"] == ["results/hr/eval/ndm/metrics.csv",
                                                             "results/hr/eval/fit/metrics.csv"]
    # runtimes count the planned cases (m2 too, which QC rejected): 10 + 6 and 5 + 6 // 10
    assert plan.evaluation.method_runtime("hr") == 16 and plan.evaluation.table_runtime("hr") == 5
    assert plan.evaluation.cohort_names() == ["syn", "hr"]


def test_figure_subjects_by_count():
    plan = _plan({**minimal_config(), "evaluate": {"figure_subjects": 1}})
    assert plan.evaluation.figure_subjects("syn") == plan.cohorts["syn"].subjects_in("test")[:1]


def test_fidelity_cases_of_a_contour_cohort(sheets):
    plan = _plan(_config_with_sheets(sheets), sheets)
    assert plan.fidelity.methods == ["ndm", "ndm_refined"]
    (case,) = plan.fidelity.cases("clin")
    assert case["subject"] == "c2" and case["points"] == "results/clin/points/c2/ED/points.csv"
    assert case["recon_dirs"] == {"ndm": "results/clin/recon/ndm/c2/ED",
                                  "ndm_refined": "results/clin/recon/ndm_refined/c2/ED"}
    assert case["peer"] == {s: str(sheets["folder"] / f"peer/c2_peer_{s}.vtk") for s in ("lv_endo", "lv_epi", "rv")}
    inputs = plan.fidelity.inputs("clin")
    assert inputs[:4] == ["results/clin/points/c2/ED/points.csv", "results/clin/points/c2/ED/planes.json",
                          "results/clin/recon/ndm", "results/clin/recon/ndm_refined"]
    assert len(inputs) == 4 + 3 and plan.fidelity.runtime("clin") == 5 + 2  # c1 too: planned
    assert plan.fidelity.outputs("clin")[0] == "results/clin/tables/fidelity.csv"


def test_atlas_subjects_params_and_truth(sheets):
    config = _config_with_sheets(sheets)
    config["atlas"] = {"split": "train"}
    plan = _plan(config, sheets)
    assert plan.atlas.subjects("hr") == ["m3"]
    assert plan.atlas.params("hr") == ["results/hr/recon/ndm/m3/ED/params.csv", "results/hr/recon/ndm/m3/ES/params.csv"]
    assert plan.atlas.params_inputs("hr") == ["results/hr/recon/ndm"]
    assert plan.atlas.truth("hr") == []
    train = plan.cohorts["syn"].subjects_in("train")
    assert plan.atlas.truth("syn") == [f"results/syn/data/truth/{s}.json" for s in train]
    with pytest.raises(ValueError, match="^atlas: cohort clin has no subject in split 'train'"):
        plan.atlas.subjects("clin")


def test_atlas_method_per_cohort_and_the_all_cohorts_inputs(sheets):
    """atlas.models gives a cohort its own method (here the refined one); atlas.groups lets one group of a
    cohort stand for it in the all-cohorts atlas, whose summary reads every atlas reconstruction's meshes."""
    config = _config_with_sheets(sheets)
    config["atlas"] = {"models": {"clin": "ndm_refined"}, "groups": {"syn": "normal"}, "reference": "syn"}
    config["reconstruct"]["models"] = ["ndm"]
    plan = _plan(config, sheets)
    assert (plan.atlas.method("clin"), plan.atlas.method("hr")) == ("ndm_refined", "ndm")
    assert plan.atlas.params("clin") == ["results/clin/recon/ndm_refined/c2/ED/params.csv"]
    assert plan.atlas.params_inputs("clin") == ["results/clin/recon/ndm_refined"]
    entries = {e["name"]: e for e in plan.atlas.all_cohorts_entries()}
    assert list(entries) == ["syn", "hr", "clin"]
    assert entries["clin"]["recon_dirs"] == [["c2", "ED", "results/clin/recon/ndm_refined/c2/ED"]]
    assert entries["syn"]["group"] == "normal" and len(entries["syn"]["truths"]) == 4
    assert entries["hr"]["group"] is None and entries["hr"]["truths"] == []
    inputs = plan.atlas.all_cohorts_inputs()
    assert "results/clin/atlas/parameters.csv" in inputs and "results/clin/recon/ndm_refined" in inputs
    assert "results/syn/data/truth/sub-000.json" in inputs
    assert plan.atlas.all_cohorts_outputs()[-1] == "results/atlas/summary.md"
    config["atlas"]["models"] = {"clin": "nope"}
    with pytest.raises(ValueError, match="^atlas.models.clin 'nope' is neither under models: nor reconstruct.refined"):
        _plan(config, sheets)
    config["atlas"] = {"groups": {"nope": "normal"}}
    with pytest.raises(ValueError, match="^atlas.groups names unknown cohort"):
        _plan(config, sheets).atlas.all_cohorts_entries()


def test_an_atlas_model_that_skips_subjects_is_one_clear_line():
    config = minimal_config()
    config["models"]["nmf"] = {"cohorts": ["syn"]}
    config["reconstruct"] = {"models": ["ndm"]}
    config["atlas"] = {"model": "nmf"}
    with pytest.raises(ValueError, match="^atlas.model 'nmf' reconstructs only the test split of cohort syn"):
        _plan(config).atlas.params("syn")


# --- targets --------------------------------------------------------------------------------------------------


def test_ablation_evaluates_only_cohorts_with_ground_truth(sheets):
    """Bug: the ablation target listed contour cohorts, whose evaluation asks for masks they do not have."""
    config = _config_with_sheets(sheets)
    config["ablation"] = {"models": ["ndm"]}
    plan = _plan(config, sheets)
    files = plan.target_files("ablation")
    assert files == [f"results/{c}/tables/ablation.{ext}" for c in ("syn", "hr") for ext in ("csv", "md")]
    assert not any("/clin/" in f for f in files)
    assert plan.cohort_files("ablation", "clin") == []


def test_ablation_of_the_real_config_has_no_contour_cohort():
    """config.yaml with config/real.yaml's contour cohort (bivme): the ablation target plans without it."""
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    bivme = yaml.safe_load((REPO / "config/real.yaml").read_text())["cohorts"]["bivme"]
    config["cohorts"]["bivme"] = {**bivme, "sheet": str(REPO / bivme["sheet"])}
    plan = _plan(config)
    assert plan.cohorts.configured["bivme"].kind == "contours"
    assert plan.cohort_files("ablation", "bivme") == []
    assert plan.cohort_files("ablation", "synthetic") == ["results/synthetic/tables/ablation.csv",
                                                          "results/synthetic/tables/ablation.md"]


def test_evaluate_and_atlas_targets(sheets):
    config = _config_with_sheets(sheets)
    config["evaluate"] = {"cohorts": ["hr"]}
    plan = _plan(config, sheets)
    assert plan.cohort_files("evaluate", "syn") == []
    assert plan.cohort_files("evaluate", "hr") == plan.evaluation.outputs("hr")
    assert plan.cohort_files("evaluate", "clin") == plan.fidelity.outputs("clin")
    atlas = plan.target_files("atlas")
    assert "results/models/ndm/model.pt" in atlas and "results/atlas/fig8_cohorts.png" in atlas
    assert "results/hr/recon/ndm" in atlas and "results/clin/atlas/summary.md" in atlas
    assert plan.shared_files("atlas") == plan.target_inputs("atlas")[-4:]
    with pytest.raises(ValueError, match="unknown target 'all'"):
        plan.cohort_files("all", "syn")


def test_cohorts_only_narrows_the_targets_but_every_cohort_resolves(sheets):
    config = {**_config_with_sheets(sheets), "cohorts_only": ["hr"]}
    plan = _plan(config, sheets)
    assert plan.cohorts.targets == ["hr"] and plan.cohorts.names == ["syn", "hr", "clin"]
    assert all("/syn/" not in f for f in plan.target_files("prepare"))
    assert plan.train.inputs("ndm", "train")  # the model still trains on the synthetic cohort
    with pytest.raises(ValueError, match="cohorts_only names unknown cohort"):
        _plan({**config, "cohorts_only": ["nope"]})


# --- bug: 4-digit subject ids ----------------------------------------------------------------------------------


def test_a_1331_subject_cohort_gets_the_files_its_plan_names(tmp_path):
    """Bug: with n = 1,331 the plan names sub-0005 but the synthesis adapter let the generator name it sub-005."""
    config = copy.deepcopy(tiny_config())
    config["cohorts"]["synthetic"]["synthetic"]["n"] = 1331
    config["results"] = str(tmp_path / "results")
    plan = _plan(config)
    subject = plan.cohorts["synthetic"].subjects[5]
    assert subject == "sub-0005"
    path = partial(plan.layout.path, cohort="synthetic", subject=subject)
    outputs = SimpleNamespace(gt=[path("gt_surface", surface=s, phase=p) for p in PHASES for s in SURFACES],
                              **{key: [path(name, phase=p) for p in PHASES] for key, name in
                                 (("points", "points"), ("planes", "planes"), ("npz", "model_input"),
                                  ("frame", "input_frame"))})
    planned = [path("synthetic_mask", phase=p) for p in PHASES] + [path("synthetic_truth")]
    assert planned[0] in plan.prepare.qc_inputs("synthetic")
    planned += [f for files in vars(outputs).values() for f in files]
    snakemake = SimpleNamespace(
        params=SimpleNamespace(settings=plan.prepare.synthetic_settings("synthetic"), seed=plan.config.seed,
                               labels=plan.cohorts.labels("synthetic"),
                               out_dir=plan.layout.path("synthetic_data", cohort="synthetic"),
                               slicing=plan.config.slicing, normalisation=plan.config.normalisation),
        wildcards=SimpleNamespace(subject=subject), output=outputs, log=[str(tmp_path / "synthesis.log")])
    runpy.run_path(str(REPO / "workflow/scripts/synthesise_subject.py"), init_globals={"snakemake": snakemake})
    written = sorted(str(p) for p in (tmp_path / "results").rglob("*") if p.is_file())
    assert written == sorted(planned)


def test_robustness_plans_every_level_and_method_of_the_evaluated_cohorts(tmp_path):
    config = {**minimal_config(), "results": str(tmp_path), "evaluate": {"methods": ["ndm", "template", "fit"]}}
    plan = WorkflowPlan.from_config(config)
    assert plan.robustness.cohort_names() == ["syn"]
    assert plan.cohort_files("robustness", "syn") == [f"{tmp_path}/syn/tables/robustness.csv",
                                                      f"{tmp_path}/syn/figures/robustness.png"]
    assert plan.robustness.rows("syn") == [f"{tmp_path}/syn/robustness/{m}.csv" for m in ("ndm", "template", "fit")]
    inputs = plan.robustness.method_inputs("syn", "ndm")
    assert len(inputs["points"]) == len(plan.robustness.levels) == 21
    assert inputs["extra"] == [f"{tmp_path}/models/ndm/model.pt"]
    assert plan.robustness.method_spec("template")["template"] == f"{tmp_path}/models/template/template.npz"
    assert plan.robustness.method_spec("fit")["kind"] == "fit"
    assert {c["subject"] for c in plan.robustness.cases("syn")} == set(plan.evaluation.subjects("syn"))
    with pytest.raises(ValueError, match="robustness.methods: 'mesh2' is neither"):
        plan.robustness.method_spec("mesh2")
    narrowed = WorkflowPlan.from_config({**config, "robustness": {"cohorts": [], "methods": ["fit"]}})
    assert narrowed.robustness.cohort_names() == [] and narrowed.robustness.methods() == ("fit",)


def test_mrnet_trains_on_the_template_models_cohorts_with_the_first_training_case_as_template(tmp_path):
    plan = WorkflowPlan.from_config({**minimal_config(), "results": str(tmp_path)})
    inputs = plan.train.mrnet_inputs()
    assert inputs["train"] == plan.train.inputs("ndm", "train") and inputs["val"] == plan.train.inputs("ndm", "val")
    assert inputs["template_source"] == inputs["train"][0]
    spec = plan.robustness.method_spec("mrnet")
    assert spec == {"kind": "mrnet", "checkpoint": f"{tmp_path}/models/mrnet/model.pt", "seed": 0}
