"""Training plumbing: code standardisation, settings round trip, one stage written and resumed."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from ndm.model import NDM, NDMConfig
from ndm.prepare.model_inputs import ModelInputs
from ndm.train.checkpoint import load_checkpoint
from ndm.train.config import StageSpec, TrainingConfig
from ndm.train.loop import train_stage

TINY = {"latent": 16, "encoder": {"n_points": 64, "channels": [8, 16], "k": 4},
        "grid": {"lv_n_u": 6, "lv_n_v": 8, "rv_n_u": 6, "rv_n_v": 8}, "flow": {"hidden": 8, "blocks": 1, "steps": 1}}


def _sample(rng: np.random.Generator, radius: float) -> ModelInputs:
    points = (rng.normal(size=(90, 3)) * radius).astype(np.float32)
    targets = {s: (rng.normal(size=(50, 3)) * radius).astype(np.float32) for s in ("lv_endo", "lv_epi", "rv")}
    return ModelInputs(points, np.repeat(np.arange(3), 30), np.zeros(90, dtype=np.int64), targets, 0.01)


def test_standardised_codes_have_zero_mean_and_unit_spread():
    torch.manual_seed(0)
    model = NDM(NDMConfig.from_dict(TINY))
    points = torch.rand(5, 64, 3) - 0.5
    labels = torch.randint(0, 3, (5, 64))
    model.standardise_codes(points[:1], labels[:1])
    assert torch.equal(model.z_mean, torch.zeros(16))  # one cloud: nothing to standardise by
    model.standardise_codes(points, labels)
    z = model.encode(points, labels)
    torch.testing.assert_close(z.mean(0), torch.zeros(16), atol=1e-4, rtol=0)
    torch.testing.assert_close(z.std(0), torch.ones(16), atol=1e-4, rtol=0)


def test_training_config_round_trip_and_validation():
    config = TrainingConfig.from_dict({"stages": [{"name": "centre", "epochs": 2}], "resolution": [10, 20]})
    assert TrainingConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="unknown stage"):
        TrainingConfig.from_dict({"stages": [{"name": "twist", "epochs": 1}]})
    with pytest.raises(ValueError, match="unknown training key"):
        TrainingConfig.from_dict({"learning_rate": 1.0})


def test_a_stage_writes_its_checkpoint_and_log_and_the_next_resumes_from_it(tmp_path):
    rng = np.random.default_rng(0)
    train = [_sample(rng, r) for r in (0.3, 0.35, 0.4, 0.45)]
    training = TrainingConfig.from_dict({"stages": [{"name": "centre", "epochs": 1}, {"name": "a3", "epochs": 1}],
                                         "n_targets": 40, "resolution": [6, 8]})
    first = train_stage(StageSpec("centre", 1), training, train, train[:2], tmp_path / "0.pt", tmp_path / "0.csv",
                        model_config=TINY)
    assert first.stages_done == ["centre"] and float(first.model.z_scale.min()) < 1.0
    log = pd.read_csv(tmp_path / "0.csv")
    assert list(log["stage"]) == ["centre"] and np.isfinite(log["val_cd_mm"]).all()
    second = train_stage(StageSpec("a3", 1), training, train, train[:2], tmp_path / "1.pt", tmp_path / "1.csv",
                         init_checkpoint=tmp_path / "0.pt")
    assert second.stages_done == ["centre", "a3"]
    torch.testing.assert_close(second.model.z_mean, first.model.z_mean)
    assert load_checkpoint(tmp_path / "1.pt").stage == "a3"
