"""Training plumbing: code standardisation, settings round trip, one stage written and resumed."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from ndm.errors import InputError
from ndm.model import NDM, NDMConfig
from ndm.prepare.model_inputs import ModelInputs
from ndm.train.checkpoint import load_checkpoint
from ndm.train.config import StageSpec, TrainingConfig
from ndm.train.loop import lr_factor, model_from, train_stage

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
    with pytest.raises(ValueError, match=r"unknown key\(s\) training\.learning_rate"):
        TrainingConfig.from_dict({"learning_rate": 1.0})
    with pytest.raises(ValueError, match="training.weights: unknown term.*roughnes;"):
        TrainingConfig.from_dict({"weights": {"chamfer": 1.0, "roughnes": 1e-6}})
    assert TrainingConfig().weights["roughness"] == 0.0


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


def test_init_from_starts_a_new_network_from_a_trained_ones_weights(tmp_path):
    """``training.init_from``: the flow of a trained model retrained with a data-reading flow. The shared weights and
    the code standardisation are the trained model's at the start (with zero data weights the untrained stage gives
    its surfaces exactly), the finished stages before the first listed one are kept, and a model file whose weights
    do not fit the configured network is refused with a one-line error."""
    rng = np.random.default_rng(0)
    train = [_sample(rng, r) for r in (0.3, 0.35, 0.4, 0.45)]
    base = TrainingConfig.from_dict({"stages": [{"name": "centre", "epochs": 1}, {"name": "flow", "epochs": 1}],
                                     "n_targets": 40, "resolution": [6, 8]})
    first = train_stage(StageSpec("centre", 1), base, train, [], tmp_path / "0.pt", tmp_path / "0.csv",
                        model_config=TINY)
    trained = train_stage(StageSpec("flow", 1), base, train, [], tmp_path / "1.pt", tmp_path / "1.csv",
                          init_checkpoint=tmp_path / "0.pt")
    reading = {**TINY, "flow": {**TINY["flow"], "data_widths": [0.1], "data_grid": 8}}
    retrain = TrainingConfig.from_dict({**base.to_dict(), "stages": [{"name": "flow", "epochs": 1}],
                                        "init_from": str(tmp_path / "1.pt")})
    model, stages = model_from(retrain.init_from, reading, "flow")
    assert stages == ["centre"] and torch.equal(model.z_scale, first.model.z_scale)
    points, labels = torch.rand(1, 64, 3) - 0.5, torch.randint(0, 3, (1, 64))
    with torch.no_grad():
        torch.testing.assert_close(model(points, labels)["rv"].vertices, trained.model(points, labels)["rv"].vertices,
                                   rtol=0, atol=0)
    again = train_stage(StageSpec("flow", 1), retrain, train, [], tmp_path / "2.pt", tmp_path / "2.csv",
                        model_config=reading)
    assert again.stages_done == ["centre", "flow"] and again.model.config.flow.data_widths == (0.1,)
    with pytest.raises(InputError, match="do not fit the configured model.*training.init_from"):
        model_from(tmp_path / "1.pt", {**TINY, "latent": 8}, "flow")


def test_cosine_schedule_runs_from_the_full_rate_to_the_final_scale():
    cosine = TrainingConfig.from_dict({"lr_schedule": "cosine", "lr_final_scale": 0.1})
    factors = [lr_factor(step, 11, cosine) for step in range(11)]
    assert factors[0] == pytest.approx(1.0) and factors[-1] == pytest.approx(0.1)
    assert factors[5] == pytest.approx(0.55)  # half way down the half cosine: the mean of the two ends
    assert all(a > b for a, b in zip(factors, factors[1:]))
    constant = TrainingConfig.from_dict({"lr_schedule": "constant"})
    assert {lr_factor(step, 11, constant) for step in range(11)} == {1.0}
    with pytest.raises(ValueError, match="lr_schedule"):
        TrainingConfig.from_dict({"lr_schedule": "step"})


def test_warmup_rises_linearly_into_the_schedule():
    """With ``lr_warmup_steps`` 4 the first steps run at 1/4, 2/4, 3/4 of the schedule's rate, then the schedule."""
    cosine = TrainingConfig.from_dict({"lr_schedule": "cosine", "lr_final_scale": 0.1})
    warm = TrainingConfig.from_dict({"lr_schedule": "cosine", "lr_final_scale": 0.1, "lr_warmup_steps": 4})
    for step, fraction in enumerate([0.25, 0.5, 0.75, 1.0, 1.0, 1.0]):
        assert lr_factor(step, 11, warm) == pytest.approx(fraction * lr_factor(step, 11, cosine))
    constant = TrainingConfig.from_dict({"lr_schedule": "constant", "lr_warmup_steps": 2})
    assert [lr_factor(step, 5, constant) for step in range(3)] == [0.5, 1.0, 1.0]
    with pytest.raises(ValueError, match="lr_warmup_steps"):
        TrainingConfig.from_dict({"lr_warmup_steps": -1})


def test_introduced_parameters_are_only_what_the_stage_adds():
    model = NDM(NDMConfig.from_dict(TINY))
    ids = lambda params: {id(p) for p in params}  # noqa: E731
    a1a2 = ids(model.introduced_parameters("a1a2"))
    expected = ids(p for s in model.heads for name in ("a1", "a2", "a1_septal") if name in model.heads[s].mlps
                   for p in model.heads[s].mlps[name].parameters())
    assert a1a2 == expected and a1a2 <= ids(model.trainable_parameters("a1a2"))
    assert ids(model.introduced_parameters("flow")) == ids(model.flows.parameters())
    assert not ids(model.introduced_parameters("a1a2")) & ids(model.encoder.parameters())


def test_the_written_weights_are_the_moving_average_of_the_steps(tmp_path, monkeypatch):
    """With ``ema_decay`` d the checkpoint holds w_1 after the first step, then d w + (1 - d) w_k after step k,
    recomputed here from the weights of every step; without it, the last step's weights."""
    from torch.optim.swa_utils import AveragedModel
    rng = np.random.default_rng(2)
    train = [_sample(rng, r) for r in (0.3, 0.35, 0.4, 0.45, 0.5, 0.55)]
    steps, original = [], AveragedModel.update_parameters

    def recorded(self, model):
        steps.append({k: v.detach().clone() for k, v in model.state_dict().items()})
        original(self, model)

    monkeypatch.setattr(AveragedModel, "update_parameters", recorded)
    decay = 0.6
    training = TrainingConfig.from_dict({"stages": [{"name": "centre", "epochs": 2}], "n_targets": 40,
                                         "resolution": [6, 8], "lr": 0.05, "keep_best": False,
                                         "ema_decay": decay})
    written = train_stage(StageSpec("centre", 2), training, train, [], tmp_path / "0.pt", tmp_path / "0.csv",
                          model_config=TINY).model.state_dict()
    assert len(steps) == 6, "3 steps an epoch at batch 2, 2 epochs"
    changed = [k for k in written if not torch.equal(steps[0][k], steps[-1][k])]
    assert changed, "the steps moved some weights"
    for name in written:
        expected = steps[0][name].clone()
        for step in steps[1:]:
            expected = decay * expected + (1 - decay) * step[name]
        torch.testing.assert_close(written[name], expected, rtol=1e-5, atol=1e-7)
    assert any(not torch.allclose(written[k], steps[-1][k]) for k in changed), "the average is not the last step"
    with pytest.raises(ValueError, match="ema_decay"):
        TrainingConfig.from_dict({"ema_decay": 1.0})


def test_earlier_components_are_frozen_at_rate_zero_and_the_best_epoch_is_kept(tmp_path, monkeypatch):
    """The validation Chamfer of each epoch is replaced by a known sequence whose minimum is epoch 2 of 4, so
    the test does not depend on where a real validation curve bottoms out (it did before the last epoch with
    one set of library versions and kept falling with another); each epoch's weights are recorded when validated."""
    rng = np.random.default_rng(1)
    train = [_sample(rng, r) for r in (0.3, 0.35, 0.4, 0.45)]
    val = [_sample(rng, 0.3)]
    training = TrainingConfig.from_dict({"stages": [{"name": "centre", "epochs": 1}, {"name": "a3", "epochs": 4}],
                                         "n_targets": 40, "resolution": [6, 8], "lr": 0.05,
                                         "earlier_lr_scale": 0.0, "keep_best": True})
    train_stage(StageSpec("centre", 1), training, train, val, tmp_path / "0.pt", tmp_path / "0.csv",
                model_config=TINY)
    before = load_checkpoint(tmp_path / "0.pt").model
    known, weights = iter([5.0, 2.0, 3.0, 4.0]), []

    def recorded(model, stage, samples, n_points, device):
        weights.append({k: v.detach().clone() for k, v in model.state_dict().items()})
        return {"val_cd_mm": next(known)}

    monkeypatch.setattr("ndm.train.loop.validation_chamfer_mm", recorded)
    after = train_stage(StageSpec("a3", 4), training, train, val, tmp_path / "1.pt", tmp_path / "1.csv",
                        init_checkpoint=tmp_path / "0.pt").model
    for s in before.heads:
        for old, new in zip(before.heads[s].mlps["centre"].parameters(), after.heads[s].mlps["centre"].parameters()):
            torch.testing.assert_close(new, old, rtol=0, atol=0)
    assert any(not torch.equal(old, new) for s in before.heads
               for old, new in zip(before.heads[s].mlps["a3"].parameters(), after.heads[s].mlps["a3"].parameters()))
    log = pd.read_csv(tmp_path / "1.csv")
    assert list(log["val_cd_mm"]) == [5.0, 2.0, 3.0, 4.0] and list(log["kept"]) == [False, True, False, False]
    kept = load_checkpoint(tmp_path / "1.pt").model.state_dict()
    assert len(weights) == 4 and not all(torch.equal(weights[1][k], weights[3][k]) for k in kept)
    for name, value in kept.items():
        torch.testing.assert_close(value, weights[1][name], rtol=0, atol=0)   # epoch 2's weights, restored
