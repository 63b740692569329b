"""Training settings of one model (the ``training:`` block of the config, merged with a model's overrides)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from ndm.anatomy import SURFACES
from ndm.checks import reject_unknown_keys
from ndm.model import STAGES
from ndm.model.losses import DEFAULT_WEIGHTS
from ndm.prepare.acquisition import AcquisitionProtocol


@dataclass
class StageSpec:
    """One MSL stage: the component it adds (a name of ``ndm.model.STAGES``) and its epochs."""

    name: str
    epochs: int

    def __post_init__(self) -> None:
        if self.name not in STAGES:
            raise ValueError(f"unknown stage '{self.name}'; use one of {', '.join(STAGES)}")
        if self.epochs < 1:
            raise ValueError(f"stage {self.name}: epochs must be at least 1")


@dataclass(frozen=True)
class AugmentSettings:
    """``training.augment``: ``protocol`` (``ndm.prepare.acquisition.AcquisitionProtocol`` settings, default
    ``clinical``: every factor drawn) and ``n_points``, the size of each re-drawn cloud before the encoder
    resamples it (the workflow passes ``slicing.n_points``)."""

    protocol: dict[str, Any] = field(default_factory=lambda: {"name": "clinical"})
    n_points: int = 1200

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> "AugmentSettings | None":
        """``None`` (or ``false``) turns augmentation off; a mapping is checked key by key."""
        if not data:
            return None
        reject_unknown_keys(data, cls.__dataclass_fields__, "training.augment")
        settings = cls(**data)
        AcquisitionProtocol.from_dict(settings.protocol, "training.augment.protocol")
        if settings.n_points < len(SURFACES):
            raise ValueError(f"training.augment.n_points must be at least {len(SURFACES)}, got {settings.n_points}")
        return settings

    @property
    def acquisition(self) -> AcquisitionProtocol:
        return AcquisitionProtocol.from_dict(self.protocol, "training.augment.protocol")


@dataclass
class TrainingConfig:
    """How a model is trained.

    Attributes:
        stages: the MSL schedule, in order; each stage trains every component enabled so far.
        lr: Adam learning rate.
        encoder_lr_scale: the encoder's learning rate relative to ``lr`` (heads and flows use ``lr``).
        batch_size: subjects per step.
        supervision: ``dense`` (ground-truth meshes, the paper's NDM) or ``sparse`` (the input cloud, "Ours-un").
        n_targets: supervision points per surface and subject.
        weights: loss weights ``chamfer``, ``displacement`` (L_d), ``smoothness`` (L_s) and ``roughness`` (L_r,
            the parameter functions' curvature along u); a term left out takes ``DEFAULT_WEIGHTS``' value.
        phases: which phases train the model.
        resolution: ``(n_u, n_v)`` grid the surfaces are sampled at while training (None: the model's grid);
            a coarser grid trains faster, and the parameter functions still serve any resolution.
        lr_schedule: ``cosine`` (each stage's rates decay from ``lr`` to ``lr * lr_final_scale`` along a
            half cosine over its steps, so a stage ends on small, low-noise steps) or ``constant``.
        lr_final_scale: the rate at a stage's last step relative to its first (``cosine`` only).
        lr_warmup_steps: the rates rise linearly from 1 / ``lr_warmup_steps`` of their value to the full value over
            a stage's first steps (0: none). Each stage starts a new Adam, whose first steps move every parameter
            by about its rate whatever the gradient's size; rising into them spares what earlier stages learned.
        earlier_lr_scale: the rate of the heads enabled by earlier stages relative to ``lr`` (the heads a stage
            adds, and the flows at "flow", train at ``lr``): below 1, a stage refines what earlier stages
            learned instead of relearning it while its new component is still far from trained.
        keep_best: at a stage's end, restore the weights of its epoch with the lowest validation Chamfer
            (needs a validation split; without one the last epoch is kept).
        ema_decay: with ``d > 0``, the weights a stage validates, keeps and writes are an exponential moving
            average of its steps' weights, ``w_ema <- d w_ema + (1 - d) w`` after every step, started at the
            weights after the stage's first step (``torch.optim.swa_utils``); 0: the last step's weights. At batch 2 the
            step-to-step noise is large, and the average smooths it over about ``1 / (1 - d)`` steps.
        augment: acquisition augmentation (``AugmentSettings`` keys: ``protocol``, ``n_points``): every epoch
            re-draws each training subject's acquisition (``ndm.train.augment``); None: the prepared clouds.
        init_from: a model file (``model.pt``) whose weights start the first stage instead of a new model: every
            weight whose name and shape the configured model shares (those it adds start as a new model's), its
            code standardisation, and its finished stages before the first one listed (e.g. ``stages: [{name:
            flow, ...}]`` retrains the flow of a trained model). None: a new model.
    """

    stages: list[StageSpec] = field(default_factory=lambda: [StageSpec(s, 1) for s in STAGES])
    lr: float = 5e-4
    encoder_lr_scale: float = 1.0
    batch_size: int = 2
    supervision: str = "dense"
    n_targets: int = 1000
    weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    phases: tuple[str, ...] = ("ED", "ES")
    resolution: tuple[int, int] | None = None
    lr_schedule: str = "cosine"
    lr_final_scale: float = 0.05
    lr_warmup_steps: int = 0
    earlier_lr_scale: float = 1.0
    keep_best: bool = True
    ema_decay: float = 0.0
    augment: dict[str, Any] | None = None
    init_from: str | None = None

    def __post_init__(self) -> None:
        if self.augment is not None:
            AugmentSettings.from_dict(self.augment)  # a bad key fails when the config is read, not mid-training
        unknown = sorted(set(self.weights) - set(DEFAULT_WEIGHTS))
        if unknown:
            raise ValueError(f"training.weights: unknown term(s) {', '.join(unknown)}; "
                             f"the terms are {', '.join(DEFAULT_WEIGHTS)}")
        self.stages = [s if isinstance(s, StageSpec) else StageSpec(**s) for s in self.stages]
        if self.supervision not in ("dense", "sparse"):
            raise ValueError(f"supervision must be 'dense' or 'sparse', not {self.supervision!r}")
        if self.lr_schedule not in ("cosine", "constant"):
            raise ValueError(f"lr_schedule must be 'cosine' or 'constant', not {self.lr_schedule!r}")
        if self.earlier_lr_scale < 0:
            raise ValueError(f"earlier_lr_scale must be at least 0, not {self.earlier_lr_scale}")
        if self.lr_warmup_steps < 0:
            raise ValueError(f"lr_warmup_steps must be at least 0, not {self.lr_warmup_steps}")
        if not 0 <= self.ema_decay < 1:
            raise ValueError(f"ema_decay must be in [0, 1), not {self.ema_decay}")
        if not 0 < self.lr_final_scale <= 1:
            raise ValueError(f"lr_final_scale must be in (0, 1], not {self.lr_final_scale}")
        names = [s.name for s in self.stages]
        if len(set(names)) != len(names):
            raise ValueError(f"a stage appears twice in {names}")
        self.phases = tuple(self.phases)
        if self.resolution is not None:
            self.resolution = (int(self.resolution[0]), int(self.resolution[1]))

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> "TrainingConfig":
        data = dict(data or {})
        reject_unknown_keys(data, cls.__dataclass_fields__, "training")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["phases"] = list(self.phases)
        out["resolution"] = None if self.resolution is None else list(self.resolution)
        return out
