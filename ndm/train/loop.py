"""One MSL stage of training: read the previous stage's checkpoint, train, validate, write a new checkpoint."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ndm.anatomy import SURFACES
from ndm.evaluate.metrics import chamfer_mm
from ndm.io.atomic import atomic_path
from ndm.model import NDM, NDMConfig, ndm_loss
from ndm.prepare.model_inputs import ModelInputs
from ndm.train.checkpoint import Checkpoint, load_checkpoint
from ndm.train.config import StageSpec, TrainingConfig
from ndm.train.data import make_batch

log = logging.getLogger(__name__)


def seed_everything(seed: int) -> None:
    """Seed torch and make CPU kernels deterministic."""
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True, warn_only=True)


def validation_chamfer_mm(model: NDM, stage: str, samples: list[ModelInputs], n_points: int,
                          device: torch.device) -> dict[str, float]:
    """Mean symmetric Chamfer (mm) between predicted vertices and ground-truth samples, per surface and pooled."""
    per_surface: dict[str, list[float]] = {s: [] for s in SURFACES}
    rng = np.random.default_rng(0)
    model.eval()
    with torch.no_grad():
        for sample in samples:
            batch = make_batch([sample], n_points, "dense", 2000, rng).to(device)
            output = model(batch.points, batch.labels, stage=stage)
            for surface in SURFACES:
                pred = output.surfaces[surface].vertices[0].cpu().numpy()
                per_surface[surface].append(chamfer_mm(pred, sample.targets[surface]) / sample.scale_per_mm)
    result = {f"val_cd_{s}_mm": float(np.mean(v)) for s, v in per_surface.items()}
    result["val_cd_mm"] = float(np.mean(list(result.values())))
    return result


def train_stage(stage: StageSpec, training: TrainingConfig, train: list[ModelInputs], val: list[ModelInputs],
                out_checkpoint: str | Path, out_log: str | Path, init_checkpoint: str | Path | None = None,
                model_config: dict | None = None, seed: int = 0, device: str = "cpu", threads: int = 1,
                extent: float = 0.85) -> Checkpoint:
    """Train every component enabled at ``stage.name`` for ``stage.epochs`` epochs.

    Starts from ``init_checkpoint`` (the previous stage), or from a new model built from ``model_config``.
    Writes the checkpoint and a per-epoch CSV (stage, epoch, losses, validation Chamfer in mm) atomically.
    """
    torch.set_num_threads(max(1, threads))
    stage_number = [s.name for s in training.stages].index(stage.name)
    seed_everything(seed * 1000 + stage_number)
    if init_checkpoint is not None:
        previous = load_checkpoint(init_checkpoint)
        model, stages_done = previous.model, previous.stages_done
    else:
        model, stages_done = NDM(NDMConfig.from_dict(model_config)), []
        everyone = make_batch(train, model.config.encoder.n_points, training.supervision, 1, np.random.default_rng(seed))
        model.standardise_codes(everyone.points, everyone.labels)
    dev = torch.device(device)
    model.to(dev)
    encoder = {id(p) for p in model.encoder.parameters()}
    parameters = model.trainable_parameters(stage.name)
    optimiser = torch.optim.Adam([
        {"params": [p for p in parameters if id(p) in encoder], "lr": training.lr * training.encoder_lr_scale},
        {"params": [p for p in parameters if id(p) not in encoder], "lr": training.lr},
    ])
    rng = np.random.default_rng(seed * 1000 + stage_number)
    n_points = model.config.encoder.n_points
    rows = []
    for epoch in range(1, stage.epochs + 1):
        model.train()
        started = time.perf_counter()
        order = rng.permutation(len(train))
        sums: dict[str, float] = {}
        steps = 0
        for first in range(0, len(order), training.batch_size):
            samples = [train[i] for i in order[first:first + training.batch_size]]
            batch = make_batch(samples, n_points, training.supervision, training.n_targets, rng).to(dev)
            output = model(batch.points, batch.labels, stage=stage.name, resolution=training.resolution)
            total, parts = ndm_loss(output, batch.targets, training.weights, stage.name)
            optimiser.zero_grad()
            total.backward()
            optimiser.step()
            steps += 1
            for key, value in parts.items():
                sums[key] = sums.get(key, 0.0) + float(value)
        row = {"stage": stage.name, "epoch": epoch, **{k: v / max(steps, 1) for k, v in sums.items()}}
        row["loss"] = row.pop("total")
        row.update(validation_chamfer_mm(model, stage.name, val, n_points, dev) if val else {})
        row["seconds"] = time.perf_counter() - started
        row["samples_per_second"] = len(train) / row["seconds"]
        rows.append(row)
        log.info("stage %s epoch %d/%d loss %.5f val CD %s mm (%.1f s)", stage.name, epoch, stage.epochs,
                 row["loss"], f"{row['val_cd_mm']:.3f}" if "val_cd_mm" in row else "n/a", row["seconds"])
    model.to("cpu")
    checkpoint = Checkpoint(model, stages_done + [stage.name], training.to_dict(), extent)
    checkpoint.save(out_checkpoint)
    with atomic_path(out_log) as tmp:
        pd.DataFrame(rows).to_csv(tmp, index=False)
    return checkpoint
