"""Determinism at scale: the tiny workflow split over parallel jobs (--cores 2) gives the same numbers as one
job at a time (--cores 1), to 1e-6 on CPU (marked slow; two tiny runs, about 1-2 min each).

`local_run` is shared with tests/test_slurm.py, which compares the SLURM run against the same local run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import run_snakemake, tiny_config, write_config

pytestmark = pytest.mark.slow

TARGET = "results/synthetic/tables/metrics.csv"   # per-subject metrics of ndm, template and fit
TOLERANCE = 1e-6
_RUNS: dict[int, Path] = {}   # cores -> finished workdir, shared by the modules of one pytest session


def determinism_config() -> dict:
    config = tiny_config(4)
    config["qc"]["render"] = False   # pictures do not enter the metrics
    return config


def local_run(root: Path, cores: int) -> Path:
    """The tiny workflow up to the per-subject metrics of every method, run once per `cores` and session."""
    if cores not in _RUNS:
        workdir = root / f"cores{cores}"
        write_config(workdir, determinism_config())
        run_snakemake(workdir, "--cores", str(cores), TARGET, timeout=900)
        _RUNS[cores] = workdir
    return _RUNS[cores]


def assert_same_table(a: Path, b: Path, drop: tuple[str, ...] = ()) -> None:
    """Same rows, same text columns, numeric columns equal to TOLERANCE (absolute and relative)."""
    left, right = pd.read_csv(a).drop(columns=list(drop)), pd.read_csv(b).drop(columns=list(drop))
    assert list(left.columns) == list(right.columns), (a, b)
    assert left.shape == right.shape, (a, b)
    numeric = left.select_dtypes("number").columns
    text = [c for c in left.columns if c not in numeric]
    pd.testing.assert_frame_equal(left[text], right[text])
    np.testing.assert_allclose(left[numeric].to_numpy(float), right[numeric].to_numpy(float), rtol=TOLERANCE,
                               atol=TOLERANCE, equal_nan=True, err_msg=f"{a} vs {b}")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("determinism")
    return local_run(root, 2), local_run(root, 1)


def test_parallel_jobs_give_the_single_process_metrics(runs):
    parallel, serial = runs
    table = pd.read_csv(parallel / TARGET)
    assert set(table["method"]) == {"ndm", "template", "fit"} and len(table) > 0
    assert_same_table(parallel / TARGET, serial / TARGET)
    for method in ("ndm", "template", "fit"):
        for name in ("metrics", "registration", "volumes"):
            path = f"results/synthetic/eval/{method}/{name}.csv"
            assert_same_table(parallel / path, serial / path)


def test_parallel_jobs_give_the_single_process_training(runs):
    parallel, serial = runs
    timing = ("seconds", "samples_per_second")   # wall-clock columns, not results
    for stage in ("0_centre", "1_flow"):
        path = f"results/models/ndm/stages/{stage}.csv"
        assert_same_table(parallel / path, serial / path, drop=timing)
    for subject in ("sub-000", "sub-001"):
        path = f"results/synthetic/recon/ndm/{subject}/ED/params.csv"
        assert_same_table(parallel / path, serial / path)
