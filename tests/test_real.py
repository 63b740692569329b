"""The real HR subject through the workflow's preparation stages (skipped when ../shared/data/real is absent)."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest

from conftest import REPO, run_snakemake, tiny_config, write_config

pytestmark = [pytest.mark.real, pytest.mark.slow]


def test_real_subject_prepares_through_the_workflow(tmp_path, real_ghd):
    config = tiny_config(2)
    config["cohorts"]["ghdheart"] = {"sheet": str(REPO / "config/ghdheart.tsv"),
                                     "labels": {"lv_blood_pool": 1, "lv_myocardium": 2, "rv_blood_pool": 4}}
    config["cohorts_only"] = ["ghdheart"]
    write_config(tmp_path, config)
    run_snakemake(tmp_path, "prepare")
    table = pd.read_csv(tmp_path / "results/ghdheart/tables/preparation.csv")
    ed = table.set_index("phase").loc["ED"]
    assert ed["lv_blood_pool_ml"] == pytest.approx(156.3, abs=0.1)
    assert ed["rv_blood_pool_ml"] == pytest.approx(194.4, abs=0.1)
    for phase in ("ED", "ES"):
        for surface in ("lv_endo", "lv_epi", "rv"):
            assert (tmp_path / f"results/ghdheart/gt/ghd01/{phase}/{surface}.vtp").exists()
        points = pd.read_csv(tmp_path / f"results/ghdheart/points/ghd01/{phase}/points.csv")
        assert set(points["surface"]) == {"lv_endo", "lv_epi", "rv"} and points["plane"].nunique() == 13
    assert not (tmp_path / "results/synthetic").exists()
    shutil.rmtree(tmp_path / ".snakemake", ignore_errors=True)
