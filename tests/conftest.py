"""Shared fixtures: the repository, the real data folder, and a tiny workflow config in a temporary folder."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"
GHD = REAL / "ghdheart"
BIN = Path(sys.executable).parent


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
                  "flow": {"hidden": 16, "blocks": 1, "steps": 1}},
        "training": {"stages": [{"name": "centre", "epochs": 1}, {"name": "flow", "epochs": 1}],
                     "lr": 0.001, "batch_size": 2, "n_targets": 300, "resolution": [10, 20]},
        "models": {"ndm": {"cohorts": ["synthetic"]}},
        "baselines": {"template_model": "ndm", "fit": {"steps_per_stage": 5, "resolution": [10, 20]}},
        "evaluate": {"methods": ["ndm", "template", "fit"], "split": "test", "n_points": 300, "figure_subjects": 1},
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
    if not (GHD / "label_ED.nii.gz").exists():
        pytest.skip(f"real data folder {GHD} is absent")
    return GHD


@pytest.fixture
def ndm_cli():
    """Run the installed ``ndm`` command; returns the CompletedProcess."""
    exe = shutil.which("ndm", path=str(BIN)) or str(BIN / "ndm")

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([exe, *args], capture_output=True, text=True, timeout=300)

    return run
