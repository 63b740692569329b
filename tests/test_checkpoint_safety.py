"""Model files are data, never code: loading refuses pickled callables (ndm.train.checkpoint)."""

from __future__ import annotations

import pickle

import pytest
import torch

from ndm.errors import InputError
from ndm.train.checkpoint import FORMAT, Checkpoint, load_checkpoint
from tiny import tiny_model


class RunsAShellCommand:
    """Unpickling this object calls ``os.system(command)`` (what a hostile model file would do)."""

    def __init__(self, command: str):
        self.command = command

    def __reduce__(self):
        import os

        return os.system, (self.command,)


def test_a_checkpoint_round_trips_through_the_restricted_loader(tmp_path):
    model = tiny_model()
    Checkpoint(model, ["centre", "scale"], {"lr": 1e-3, "stages": [{"name": "centre", "epochs": 1}]}).save(
        tmp_path / "m.pt")
    loaded = load_checkpoint(tmp_path / "m.pt")
    assert loaded.stages_done == ["centre", "scale"] and loaded.training["lr"] == 1e-3
    for key, value in model.state_dict().items():
        assert torch.equal(loaded.model.state_dict()[key], value), key


def test_a_checkpoint_without_the_septal_power_decodes_as_it_was_trained(tmp_path):
    """Written before ``model.rv_septal_power`` existed: read with the half-ellipse septum (power 1), while the key
    of a new checkpoint is kept."""
    model = tiny_model()
    assert model.config.rv_septal_power == 2.0
    Checkpoint(model, ["centre"], {}).save(tmp_path / "new.pt")
    assert load_checkpoint(tmp_path / "new.pt").model.config.rv_septal_power == 2.0
    payload = torch.load(tmp_path / "new.pt", weights_only=True)
    del payload["model_config"]["rv_septal_power"]
    torch.save(payload, tmp_path / "old.pt")
    assert load_checkpoint(tmp_path / "old.pt").model.config.rv_septal_power == 1.0


@pytest.mark.parametrize("writer", ["torch", "pickle"])
def test_loading_refuses_a_pickled_callable_without_calling_it(tmp_path, writer):
    marker = tmp_path / "pwned"
    payload = {"format": FORMAT, "model_config": {}, "state_dict": {}, "stages_done": ["centre"],
               "training": {}, "extent": 0.85, "hook": RunsAShellCommand(f"touch {marker}")}
    path = tmp_path / "evil.pt"
    if writer == "torch":
        torch.save(payload, path)
    else:
        path.write_bytes(pickle.dumps(payload, protocol=2))
    with pytest.raises(InputError, match="evil.pt") as err:
        load_checkpoint(path)
    assert "not a readable model file" in str(err.value)
    assert not marker.exists()  # os.system was never called


def test_loading_names_the_file_for_other_formats_and_mismatches(tmp_path):
    torch.save({"format": "ndm-checkpoint/0", "state_dict": {}}, tmp_path / "old.pt")
    with pytest.raises(InputError, match=r"old\.pt.*ndm-checkpoint/0.*retrain"):
        load_checkpoint(tmp_path / "old.pt")
    torch.save({"format": FORMAT, "model_config": {}, "state_dict": {"encoder.bogus": torch.zeros(1)},
                "stages_done": ["centre"], "training": {}, "extent": 0.85}, tmp_path / "bad.pt")
    with pytest.raises(InputError, match=r"bad\.pt.*does not match"):
        load_checkpoint(tmp_path / "bad.pt")
    (tmp_path / "junk.pt").write_text("not a model")
    with pytest.raises(InputError, match="junk.pt"):
        load_checkpoint(tmp_path / "junk.pt")
