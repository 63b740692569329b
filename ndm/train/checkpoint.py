"""Checkpoints: the model's config and weights plus what a later stage or ``ndm reconstruct`` needs.

A checkpoint holds plain data only (dicts, lists, strings, numbers and tensors), and it is read with
``torch.load(..., weights_only=True)``: PyTorch's restricted unpickler, which refuses every other object, so a
model file passed on the command line can never run code (a pickle that would call e.g. ``os.system`` is
rejected with an ``InputError`` naming the file, before anything is called)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from ndm.errors import InputError
from ndm.io.atomic import atomic_path
from ndm.model import NDM, NDMConfig
from ndm.prepare.normalise import DEFAULT_EXTENT

FORMAT = "ndm-checkpoint/1"


@dataclass
class Checkpoint:
    """A trained (or partly trained) model.

    Attributes:
        model: the network, on the CPU.
        stages_done: names of the finished MSL stages, in order.
        training: the training settings as a plain dict.
        extent: the normalisation extent the inputs were scaled into.
    """

    model: NDM
    stages_done: list[str]
    training: dict[str, Any]
    extent: float = DEFAULT_EXTENT

    @property
    def stage(self) -> str:
        """The stage to run the model at: the last finished one."""
        return self.stages_done[-1]

    def save(self, path: str | Path) -> None:
        payload = {
            "format": FORMAT,
            "model_config": self.model.config.to_dict(),
            "state_dict": self.model.state_dict(),
            "stages_done": list(self.stages_done),
            "training": self.training,
            "extent": self.extent,
        }
        with atomic_path(path) as tmp:
            torch.save(payload, tmp)


LEGACY_SEPTAL_POWER = 1.0
"""``model.rv_septal_power`` of a checkpoint whose configuration does not name it (written before 2026-12-24)."""


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint written by :meth:`Checkpoint.save`; the model is in eval mode on the CPU."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "model file not found", "train one with the workflow or pass --model")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # weights_only refuses any object but plain data and tensors, without running it
        reason = " ".join(str(err).split())[:300]
        raise InputError(path, f"not a readable model file ({reason})", "pass a model.pt written by ndm") from None
    if not isinstance(payload, dict) or not str(payload.get("format", "")).startswith("ndm-checkpoint/"):
        raise InputError(path, "not an ndm model checkpoint", "pass a model.pt written by ndm")
    if payload["format"] != FORMAT:
        raise InputError(path, f"model file of format {payload['format']}, this ndm reads {FORMAT}",
                         "retrain the model with this version (snakemake reruns the train rules)")
    try:
        # written before the key existed: decoded as trained, with the half-ellipse septum
        model = NDM(NDMConfig.from_dict({"rv_septal_power": LEGACY_SEPTAL_POWER, **payload["model_config"]}))
        model.load_state_dict(payload["state_dict"])
    except (ValueError, RuntimeError, KeyError, TypeError) as err:
        raise InputError(path, f"model file does not match its configuration ({str(err)[:200]})",
                         "pass a model.pt written by ndm") from None
    model.eval()
    return Checkpoint(model, list(payload["stages_done"]), payload["training"], float(payload["extent"]))
