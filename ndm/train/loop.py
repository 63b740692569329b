"""One MSL stage of training: read the previous stage's checkpoint, train, validate, write a new checkpoint."""

from __future__ import annotations

import copy
import logging
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from ndm.anatomy import SURFACES
from ndm.errors import InputError
from ndm.geometry import chamfer_mm
from ndm.io.atomic import atomic_path
from ndm.model import NDM, NDMConfig, ndm_loss
from ndm.model.stages import STAGES
from ndm.prepare.model_inputs import ModelInputs
from ndm.prepare.normalise import DEFAULT_EXTENT
from ndm.train.checkpoint import Checkpoint, load_checkpoint
from ndm.train.config import StageSpec, TrainingConfig
from ndm.train.data import make_batch

log = logging.getLogger(__name__)


#: cuBLAS needs a fixed workspace for deterministic matrix products on CUDA >= 10.2 (PyTorch's
#: "Reproducibility" notes); ``:4096:8`` is the documented setting. It must be set before the first cuBLAS call.
CUBLAS_WORKSPACE = ":4096:8"


def seed_everything(seed: int) -> None:
    """Seed torch and make every kernel deterministic, on the CPU and on CUDA.

    Sets ``CUBLAS_WORKSPACE_CONFIG`` (unless the user set it) so that
    ``torch.use_deterministic_algorithms(True)`` really holds for cuBLAS, and turns off the cuDNN
    autotuner. Operations without a deterministic implementation warn instead of failing
    (``warn_only``); none is used by the NDM on the CPU. The forward pass does not depend on the number of
    threads (bitwise, tested); gradients differ by float32 rounding between thread counts (about 1e-9 of
    their norm, the encoder's reductions are chunked per thread), so training is reproducible bit for bit
    at a fixed thread count only (the workflow trains with 1). CPU and GPU results differ in the last bits.
    """
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", CUBLAS_WORKSPACE)
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    torch.backends.cudnn.benchmark = False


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


def model_from(path: str | Path, model_config: dict | None, first_stage: str) -> tuple[NDM, list[str]]:
    """``training.init_from``: a new model of ``model_config`` holding every weight (and the code standardisation) of
    the checkpoint at ``path`` whose name and shape it shares, and that checkpoint's finished stages before
    ``first_stage``. A one-line ``InputError`` when a weight of the checkpoint has no place in the model."""
    previous = load_checkpoint(path)
    model = NDM(NDMConfig.from_dict(model_config))
    own = model.state_dict()
    foreign = [k for k, v in previous.model.state_dict().items() if k not in own or own[k].shape != v.shape]
    if foreign:
        raise InputError(path, f"{len(foreign)} weight(s) do not fit the configured model (first: {foreign[0]})",
                         "start from a model.pt of the same network (model: keys), or set training.init_from: null")
    model.load_state_dict(previous.model.state_dict(), strict=False)
    return model, [s for s in previous.stages_done if STAGES.index(s) < STAGES.index(first_stage)]


def lr_factor(step: int, total_steps: int, training: TrainingConfig) -> float:
    """Learning-rate multiplier at optimiser ``step`` (0-based) of a stage of ``total_steps`` steps: the schedule's
    decay times the linear warm-up ``min(1, (step + 1) / lr_warmup_steps)``."""
    warmup = min(1.0, (step + 1) / training.lr_warmup_steps) if training.lr_warmup_steps else 1.0
    if training.lr_schedule == "constant" or total_steps <= 1:
        return warmup
    final = training.lr_final_scale
    decay = 0.5 * (1.0 + math.cos(math.pi * min(step, total_steps - 1) / (total_steps - 1)))
    return warmup * (final + (1.0 - final) * decay)


def parameter_groups(model: NDM, stage: str, training: TrainingConfig) -> list[dict]:
    """Adam parameter groups of ``stage``: the encoder at ``lr * encoder_lr_scale``, the components the stage
    introduces at ``lr``, the heads of earlier stages at ``lr * earlier_lr_scale`` (empty groups left out)."""
    encoder = {id(p) for p in model.encoder.parameters()}
    introduced = {id(p) for p in model.introduced_parameters(stage)}
    parameters = model.trainable_parameters(stage)
    groups = [([p for p in parameters if id(p) in encoder], training.encoder_lr_scale),
              ([p for p in parameters if id(p) in introduced], 1.0),
              ([p for p in parameters if id(p) not in encoder | introduced], training.earlier_lr_scale)]
    return [{"params": ps, "lr": training.lr * scale} for ps, scale in groups if ps]


def _train_epoch(model: NDM, stage: str, training: TrainingConfig, batches: list[list[ModelInputs]],
                 optimiser: torch.optim.Optimizer, schedule: torch.optim.lr_scheduler.LRScheduler,
                 rng: np.random.Generator, device: torch.device, averaged: AveragedModel | None = None
                 ) -> dict[str, float]:
    """One pass over ``batches`` (lists of subjects): one Adam step each, then the moving average's update
    (``averaged``, if any); returns the mean of each loss part."""
    sums: dict[str, float] = {}
    for samples in batches:
        batch = make_batch(samples, model.config.encoder.n_points, training.supervision, training.n_targets,
                           rng, normals=bool(training.weights.get("normal"))).to(device)
        output = model(batch.points, batch.labels, stage=stage, resolution=training.resolution)
        total, parts = ndm_loss(output, batch.targets, training.weights, stage, target_normals=batch.target_normals)
        optimiser.zero_grad()
        total.backward()
        optimiser.step()
        schedule.step()
        if averaged is not None:
            averaged.update_parameters(model)
        for key, value in parts.items():
            sums[key] = sums.get(key, 0.0) + float(value)
    return {k: v / max(len(batches), 1) for k, v in sums.items()}


def train_stage(stage: StageSpec, training: TrainingConfig, train: list[ModelInputs], val: list[ModelInputs],
                out_checkpoint: str | Path, out_log: str | Path, init_checkpoint: str | Path | None = None,
                model_config: dict | None = None, seed: int = 0, device: str = "cpu", threads: int = 1,
                extent: float = DEFAULT_EXTENT, augment: Callable[[int], list[ModelInputs]] | None = None
                ) -> Checkpoint:
    """Train every component enabled at ``stage.name`` for ``stage.epochs`` epochs.

    With ``augment`` (``ndm.train.augment``), epoch ``e`` of stage ``k`` trains on ``augment(1000 k + e)``, the
    training subjects under that epoch's drawn acquisition (same order and length as ``train``), instead of
    ``train``; validation always uses the prepared clouds. With ``training.ema_decay`` the validated, kept and
    written weights are the moving average of the stage's steps.

    Starts from ``init_checkpoint`` (the previous stage), or from ``training.init_from``'s weights (``model_from``),
    or from a new model built from ``model_config``.
    The rates follow ``training.lr_schedule``; with ``training.keep_best`` the checkpoint holds the epoch with
    the lowest validation Chamfer. Writes the checkpoint and a per-epoch CSV (stage, epoch, losses,
    validation Chamfer in mm, ``kept``: the epoch the checkpoint holds) atomically.
    """
    torch.set_num_threads(max(1, threads))
    stage_number = [s.name for s in training.stages].index(stage.name)
    seed_everything(seed * 1000 + stage_number)
    if init_checkpoint is not None:
        previous = load_checkpoint(init_checkpoint)
        model, stages_done = previous.model, previous.stages_done
    elif training.init_from is not None:
        model, stages_done = model_from(training.init_from, model_config, stage.name)
    else:
        model, stages_done = NDM(NDMConfig.from_dict(model_config)), []
        everyone = make_batch(train, model.config.encoder.n_points, training.supervision, 1, np.random.default_rng(seed))
        model.standardise_codes(everyone.points, everyone.labels)
    dev = torch.device(device)
    model.to(dev)
    optimiser = torch.optim.Adam(parameter_groups(model, stage.name, training))
    rng = np.random.default_rng(seed * 1000 + stage_number)
    n_points = model.config.encoder.n_points
    steps_per_epoch = math.ceil(len(train) / training.batch_size)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda step: lr_factor(step, stage.epochs * steps_per_epoch, training))
    averaged = (AveragedModel(model, multi_avg_fn=get_ema_multi_avg_fn(training.ema_decay))
                if training.ema_decay else None)
    evaluated = model if averaged is None else averaged.module  # the weights validated, kept and written
    rows = []
    best: tuple[float, int, dict] | None = None  # (validation CD, epoch, weights)
    for epoch in range(1, stage.epochs + 1):
        model.train()
        started = time.perf_counter()
        order = rng.permutation(len(train))
        epoch_train = train if augment is None else augment(1000 * stage_number + epoch)
        batches = [[epoch_train[i] for i in order[first:first + training.batch_size]]
                   for first in range(0, len(order), training.batch_size)]
        means = _train_epoch(model, stage.name, training, batches, optimiser, schedule, rng, dev, averaged)
        row = {"stage": stage.name, "epoch": epoch, **means}
        row["loss"] = row.pop("total")
        row.update(validation_chamfer_mm(evaluated, stage.name, val, n_points, dev) if val else {})
        row["seconds"] = time.perf_counter() - started
        row["samples_per_second"] = len(train) / row["seconds"]
        rows.append(row)
        log.info("stage %s epoch %d/%d loss %.5f val CD %s mm (%.1f s)", stage.name, epoch, stage.epochs,
                 row["loss"], f"{row['val_cd_mm']:.3f}" if "val_cd_mm" in row else "n/a", row["seconds"])
        if training.keep_best and "val_cd_mm" in row and (best is None or row["val_cd_mm"] < best[0]):
            best = (row["val_cd_mm"], epoch, copy.deepcopy(evaluated.state_dict()))
    kept_epoch = stage.epochs if best is None else best[1]
    for row in rows:
        row["kept"] = row["epoch"] == kept_epoch
    if best is not None:
        model.load_state_dict(best[2])
    elif averaged is not None:
        model.load_state_dict(evaluated.state_dict())
    model.to("cpu")
    checkpoint = Checkpoint(model, stages_done + [stage.name], training.to_dict(), extent)
    checkpoint.save(out_checkpoint)
    with atomic_path(out_log) as tmp:
        pd.DataFrame(rows).to_csv(tmp, index=False)
    return checkpoint
