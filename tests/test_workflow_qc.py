"""Input QC through the real workflow: bad subjects are reported and skipped (or stop the run), the good
subject's outputs do not depend on them, and a killed job leaves nothing that looks finished."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import numpy as np
import pandas as pd
import pytest

from bad_inputs import GOOD, assert_qc_outcome, contour_cohort, mask_cohort
from conftest import BIN, REPO, run_snakemake, tiny_config, write_config
from ndm.anatomy import SURFACES

pytestmark = pytest.mark.slow

LABELS = {"lv_blood_pool": 1, "lv_myocardium": 2, "rv_blood_pool": 3}


def _config(sheet, on_bad_input="skip", kind="masks") -> dict:
    config = tiny_config(2)
    cohort = {"sheet": str(sheet), "labels": LABELS} if kind == "masks" else {"sheet": str(sheet), "type": kind}
    config["cohorts"] = {"bad": cohort}
    config["on_bad_input"] = on_bad_input
    config["qc"] = {"render": False}
    return config


def _good_outputs(workdir, cohort="bad") -> dict[str, bytes]:
    root = workdir / "results" / cohort
    files = [root / "points" / GOOD / p / "points.csv" for p in ("ED", "ES")]
    files += [root / "gt" / GOOD / p / f"{s}.vtp" for p in ("ED", "ES") for s in SURFACES]
    return {str(f.relative_to(workdir)): f.read_bytes() for f in files}


def _good_arrays(workdir) -> dict[str, np.ndarray]:
    out = {}
    for phase in ("ED", "ES"):
        with np.load(workdir / f"results/bad/inputs/{GOOD}/{phase}/input.npz") as npz:
            out.update({f"{phase}/{k}": npz[k] for k in npz.files})
    return out


@pytest.fixture(scope="module")
def cohorts(tmp_path_factory):
    folder = tmp_path_factory.mktemp("inputs")
    sheet, expected = mask_cohort(folder / "masks")
    good_sheet = folder / "masks" / "good_only.tsv"
    table = pd.read_csv(sheet, sep="\t")
    table[table["subject"] == GOOD].to_csv(good_sheet, sep="\t", index=False)
    return {"sheet": sheet, "expected": expected, "good_sheet": good_sheet}


@pytest.fixture(scope="module")
def reference_run(cohorts, tmp_path_factory):
    workdir = tmp_path_factory.mktemp("reference")
    write_config(workdir, _config(cohorts["good_sheet"]))
    run_snakemake(workdir, "prepare")
    return workdir


def test_skip_reports_every_bad_input_and_keeps_the_good_subject_unchanged(cohorts, reference_run, tmp_path):
    write_config(tmp_path, _config(cohorts["sheet"]))
    run_snakemake(tmp_path, "prepare")
    assert_qc_outcome(tmp_path, "bad", cohorts["expected"], prepared={"ok", "warning"})
    assert _good_outputs(tmp_path) == _good_outputs(reference_run)
    reference = _good_arrays(reference_run)
    for key, value in _good_arrays(tmp_path).items():
        np.testing.assert_array_equal(value, reference[key], err_msg=key)
    table = pd.read_csv(tmp_path / "results/bad/tables/preparation.csv", dtype={"subject": str})
    assert set(table["subject"]) == {s for s, (status, _) in cohorts["expected"].items() if status != "rejected"}


@pytest.mark.real
def test_skip_reports_every_bad_contour_file_and_imports_the_good_one(real_gp, tmp_path):
    sheet, expected = contour_cohort(tmp_path / "contours", real_gp)
    write_config(tmp_path, _config(sheet, kind="contours"))
    run_snakemake(tmp_path, "prepare")
    assert_qc_outcome(tmp_path, "bad", expected, prepared={"ok", "warning"})


def test_fail_stops_at_once_with_the_one_line_reason(cohorts, tmp_path):
    write_config(tmp_path, _config(cohorts["sheet"], on_bad_input="fail"))
    proc = run_snakemake(tmp_path, "prepare", check=False, timeout=300)
    assert proc.returncode != 0
    message = [line for line in (proc.stdout + proc.stderr).splitlines() if "input QC rejected" in line]
    assert message, proc.stderr[-2000:]
    assert "notnifti_ED.nii.gz" in message[0] and "not a readable NIfTI" in message[0]
    assert not (tmp_path / "results/bad/points").exists()


def test_killed_job_leaves_no_finished_looking_file_and_rerun_matches(cohorts, reference_run, tmp_path):
    write_config(tmp_path, _config(cohorts["good_sheet"]))
    env = dict(os.environ, PATH=f"{BIN}:{os.environ.get('PATH', '')}", MPLBACKEND="Agg")
    cmd = [str(BIN / "snakemake"), "--snakefile", str(REPO / "workflow/Snakefile"), "--directory", str(tmp_path),
           "--cores", "1", "prepare"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    first = tmp_path / f"results/bad/gt/{GOOD}/ED/lv_endo.vtp"
    last = tmp_path / f"results/bad/inputs/{GOOD}/ED/input.npz"
    deadline = time.monotonic() + 120
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    interrupted = first.exists() and not last.exists()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert interrupted, "the job finished before it could be killed; nothing was tested"
    for path in (tmp_path / "results").rglob("*"):
        if path.is_file() and not path.name.startswith("."):
            assert path.stat().st_size > 0, path
    run_snakemake(tmp_path, "prepare", "--unlock")  # what a user does after a kill (README)
    run_snakemake(tmp_path, "prepare", "--rerun-incomplete")
    assert _good_outputs(tmp_path) == _good_outputs(reference_run)
    reference = _good_arrays(reference_run)
    for key, value in _good_arrays(tmp_path).items():
        np.testing.assert_array_equal(value, reference[key], err_msg=key)
