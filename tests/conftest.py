"""Shared fixtures: the repository, the real data folder, a tiny workflow config in a temporary folder, and
``skip_or_fail``, the one way a test reports a missing prerequisite.

A missing prerequisite (SLURM, ../shared/data/real) skips a test on a workstation, with its reason in the
``-ra`` summary, but FAILS it when ``CI=true``: CI must run every test, so a broken install or a missing data
folder turns CI red instead of hiding behind a skip. Only a test marked ``gpu`` may skip under CI=true
(``pytest_runtest_makereport`` below turns any other skip into a failure there).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import NoReturn

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"
GHD = REAL / "ghdheart"
GP_DIR = REAL / "bivme-patient1" / "guidepoints"
BIN = Path(sys.executable).parent


def under_ci() -> bool:
    """``CI`` set to true (GitHub Actions, GitLab CI and most others set ``CI=true``); unset means a workstation."""
    return os.environ.get("CI", "").strip().lower() in {"1", "true", "yes"}


def skip_or_fail(reason: str) -> NoReturn:
    """A prerequisite of the running test is missing: ``pytest.fail`` under CI=true, ``pytest.skip`` elsewhere."""
    if under_ci():
        pytest.fail(f"CI=true and a prerequisite is missing (a skip would hide it): {reason}", pytrace=False)
    pytest.skip(reason)


def require(condition: bool, reason: str) -> None:
    """``skip_or_fail(reason)`` unless ``condition`` holds."""
    if not condition:
        skip_or_fail(reason)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under CI=true a skip is a failure, wherever it comes from (a ``skipif`` mark, ``importorskip``, a plain
    ``pytest.skip``), unless the test is marked ``gpu``. An xfail is not a skip and is left alone.

    Elsewhere a skip raised by ``skip_or_fail`` is reported at the test, not at this file, so that the ``-ra``
    summary names each skipped test instead of one line of this conftest for all of them."""
    outcome = yield
    report = outcome.get_result()
    if not report.skipped or hasattr(report, "wasxfail"):
        return
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    reason = reason.removeprefix("Skipped: ")
    if under_ci() and item.get_closest_marker("gpu") is None:
        report.outcome = "failed"
        report.longrepr = f"CI=true: skipped tests fail (only `gpu`-marked tests may skip): {reason}"
    elif isinstance(report.longrepr, tuple) and Path(report.longrepr[0]).resolve() == Path(__file__).resolve():
        path, line = item.reportinfo()[:2]
        report.longrepr = (os.fspath(path), (line or 0) + 1, f"{item.name}: {reason}")


def minimal_config() -> dict:
    """The smallest valid workflow config: one synthetic cohort and one model, every other key left to its
    default (the planning tests build on it)."""
    return {"seed": 0, "slicing": {"n_sax": 10, "lax_angles_deg": {}, "n_points": 400},
            "cohorts": {"syn": {"synthetic": {"n": 4, "split": {"train": 0.5, "val": 0.25, "test": 0.25}},
                                "labels": {"lv_blood_pool": 1, "lv_myocardium": 2, "rv_blood_pool": 3}}},
            "models": {"ndm": {"cohorts": ["syn"]}}}


def tiny_config(n_subjects: int = 4) -> dict:
    """A workflow config small enough for CI: a few synthetic subjects, a small network, two short stages."""
    return {
        "seed": 0,
        "device": "cpu",
        "results": "results",
        "cohorts_only": [],
        "cohorts": {
            "synthetic": {
                "synthetic": {"n": n_subjects, "population": "normal",
                              "split": {"train": 0.5, "val": 0.25, "test": 0.25}},
                "labels": {"lv_blood_pool": 1, "lv_myocardium": 2, "rv_blood_pool": 3},
            }
        },
        "slicing": {"n_sax": 10, "lax_angles_deg": {"lax4ch": 0.0, "lax2ch": 60.0, "lax3ch": 120.0},
                    "n_points": 400, "misalignment_mm": 0.0, "in_plane_spacing_mm": None},
        "normalisation": {"extent": 0.85, "n_gt_points": 500},
        "qc": {"render": True},
        "model": {"encoder": {"n_points": 256, "channels": [16, 32], "k": 8},
                  "flow": {"hidden": 16, "blocks": 1, "steps": 1, "data_widths": [0.1], "data_grid": 16}},
        "training": {"stages": [{"name": "centre", "epochs": 1}, {"name": "flow", "epochs": 1}],
                     "lr": 0.001, "batch_size": 2, "n_targets": 300, "resolution": [10, 20],
                     "augment": {"protocol": {"name": "clinical"}, "n_points": 400}},
        "models": {"ndm": {"cohorts": ["synthetic"]}},
        "baselines": {"template_model": "ndm", "fit": {"steps_per_stage": 5, "resolution": [10, 20]},
                      "mrnet": {"epochs": 1, "blocks": 2, "block_weights": [0.5, 0.5], "hidden": 8, "layers": 2,
                                "n_points": 128, "n_targets": 100, "resolution": [4, 6]}},
        "evaluate": {"methods": ["ndm", "template", "fit", "mrnet"], "split": "test", "n_points": 300,
                     "figure_subjects": 1},
    }


def write_config(workdir: Path, config: dict) -> Path:
    workdir.mkdir(parents=True, exist_ok=True)
    path = workdir / "config.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def run_snakemake(workdir: Path, *args: str, timeout: int = 900, check: bool = True) -> subprocess.CompletedProcess:
    """Run the real workflow with ``workdir`` as working directory; output is captured for assertions."""
    env = dict(os.environ, PATH=f"{BIN}:{os.environ.get('PATH', '')}", MPLBACKEND="Agg")
    cmd = [str(BIN / "snakemake"), "--snakefile", str(REPO / "workflow" / "Snakefile"), "--directory",
           str(workdir), "--cores", "2", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}")
    return proc


@pytest.fixture
def real_ghd() -> Path:
    """The GHDHeart subject (../shared/data/real/ghdheart: label_ED/ES.nii.gz, see its SOURCE.md)."""
    require(all((GHD / f"label_{phase}.nii.gz").exists() for phase in ("ED", "ES")),
            f"real data folder {GHD} is absent")
    return GHD


@pytest.fixture
def real_gp() -> Path:
    """The biv-me guide points of patient 1 (../shared/data/real/bivme-patient1/guidepoints)."""
    require((GP_DIR / "GPFile_000.txt").exists() and (GP_DIR / "SliceInfoFile.txt").exists(),
            f"real data folder {GP_DIR} is absent")
    return GP_DIR


@pytest.fixture
def one_thread():
    """Small tensors: one intra-op thread is faster and robust to a busy machine (restored after)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def ndm_cli():
    """Run the installed ``ndm`` command; returns the CompletedProcess."""
    exe = shutil.which("ndm", path=str(BIN)) or str(BIN / "ndm")

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([exe, *args], capture_output=True, text=True, timeout=300)

    return run
