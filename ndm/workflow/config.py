"""One typed view of the workflow config (``config.yaml`` merged with ``--configfile`` and ``--config``).

Every default of a key the workflow reads is stated here once (docs/config.md lists the same values);
``workflow/schemas/config.schema.yaml`` checks types and names before this view is built. The blocks that are
handed unchanged to the library (``slicing``, ``normalisation``, ``model``, ``training``, ``baselines.fit``)
stay plain dictionaries, so the rules' parameters are exactly what the config says.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from ndm.geometry.alignment import check_alignment
from ndm.io.formats import DEFAULT_MESH_FORMAT, MESH_FORMATS
from ndm.prepare.normalise import DEFAULT_EXTENT
from ndm.refine import RefineSettings
from ndm.train.config import TrainingConfig

SPLIT_CHOICES = ("all", "train", "val", "test")
BAD_INPUT_CHOICES = ("skip", "fail")
DEFAULT_RESULTS = "results"


def _choice(value: str, choices: tuple[str, ...], key: str) -> str:
    """``value`` when it is one of ``choices``; else a one-line ``ValueError`` naming ``key`` and the choices."""
    if value not in choices:
        raise ValueError(f"{key} is '{value}'; use {', '.join(choices[:-1])} or {choices[-1]}")
    return value


def require_model(name: str, models: Mapping[str, Any], key: str) -> str:
    """``name`` when it is a key of ``models``; else a one-line ``ValueError`` naming the config ``key``."""
    if name not in models:
        raise ValueError(f"{key} '{name}' is not under models: ({', '.join(models)})")
    return name


def _block(config: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    """The config block ``key``; an absent or empty (``null``) block reads as ``{}``."""
    return config.get(key) or {}


@dataclass(frozen=True)
class ModelSpec:
    """One entry of ``models:``: trained on the train split (validated on the val split) of ``cohorts``, or a
    pretrained model read from ``checkpoint`` (the shipped ``models/ndm_pretrained.pt``), which no rule trains.

    Attributes:
        name: the model's key (its folder under ``{results}/models/`` when trained).
        cohorts: the training cohorts (none for a pretrained model).
        training: overrides of the shared ``training:`` block.
        model: overrides of the shared ``model:`` block (``ndm.model.NDMConfig`` keys).
        ablation: trained only by the ``ablation`` target.
        checkpoint: a pretrained model's file (relative to the working directory); None: trained by the run.
        align: the global map its forward pass is finally aligned to the input points by (``RefineSettings.align``,
            ``ndm.geometry.alignment``).
    """

    name: str
    cohorts: tuple[str, ...]
    training: dict[str, Any] = field(default_factory=dict)
    model: dict[str, Any] = field(default_factory=dict)
    ablation: bool = False
    checkpoint: str | None = None
    align: str = RefineSettings.align

    @classmethod
    def from_dict(cls, name: str, spec: Mapping[str, Any]) -> "ModelSpec":
        """The entry ``models.NAME`` of the config: ``cohorts`` (trained) or ``checkpoint`` (pretrained)."""
        checkpoint = spec.get("checkpoint")
        if bool(spec.get("cohorts")) == (checkpoint is not None):
            raise ValueError(f"models.{name} needs either cohorts (a model the run trains) or checkpoint "
                             "(a pretrained model file), not both or neither")
        return cls(name, tuple(spec.get("cohorts") or ()), dict(_block(spec, "training")),
                   dict(_block(spec, "model")), bool(spec.get("ablation", cls.ablation)),
                   str(checkpoint) if checkpoint is not None else None,
                   check_alignment(str(spec.get("align", cls.align))))

    @property
    def pretrained(self) -> bool:
        """Read from a file, not trained by the run."""
        return self.checkpoint is not None


@dataclass(frozen=True)
class Method:
    """A method of the ``reconstruct`` rule: ``model``'s forward pass, then test-time refinement if ``refine``
    (a ``reconstruct.refined`` entry); a model's own method aligns its forward pass by the model's ``align``."""

    name: str
    model: str
    refine: RefineSettings | None = None
    align: str = RefineSettings.align

    @property
    def refine_params(self) -> dict[str, Any]:
        """The settings as the rule passes them (``RefineSettings`` keys; empty: the defaults, one forward pass)."""
        if self.refine is not None:
            return asdict(self.refine)
        return {} if self.align == RefineSettings.align else {"align": self.align}


@dataclass(frozen=True)
class EvaluateSettings:
    """``evaluate:``. ``methods`` defaults to every model; ``cohorts`` None: every target cohort with ground truth."""

    methods: tuple[str, ...]
    cohorts: tuple[str, ...] | None = None
    split: str = "test"
    n_points: int = 3000
    seed: int = 0
    residual: bool = True
    figure_subjects: int | tuple[str, ...] = 2

    @classmethod
    def from_dict(cls, block: Mapping[str, Any], models: Mapping[str, ModelSpec]) -> "EvaluateSettings":
        """The ``evaluate:`` block (``models``: for the default methods)."""
        chosen = block.get("figure_subjects", cls.figure_subjects)
        return cls(
            methods=tuple(block.get("methods") or models),
            cohorts=tuple(block["cohorts"]) if "cohorts" in block else None,
            split=_choice(block.get("split", cls.split), SPLIT_CHOICES, "evaluate.split"),
            n_points=int(block.get("n_points", cls.n_points)),
            seed=int(block.get("seed", cls.seed)),
            residual=bool(block.get("residual", cls.residual)),
            figure_subjects=chosen if isinstance(chosen, int) else tuple(chosen),
        )


@dataclass(frozen=True)
class RobustnessSettings:
    """``robustness:``: cohorts (None: the evaluated cohorts) and methods (None: ``evaluate.methods``)."""

    cohorts: tuple[str, ...] | None = None
    methods: tuple[str, ...] | None = None

    @classmethod
    def from_dict(cls, block: Mapping[str, Any]) -> "RobustnessSettings":
        """The ``robustness:`` block."""
        return cls(tuple(block["cohorts"]) if "cohorts" in block else None,
                   tuple(block["methods"]) if "methods" in block else None)


@dataclass(frozen=True)
class AtlasSettings:
    """``atlas:``: the method whose parameter functions form the atlas (default ``ndm``, else the first model),
    per cohort if ``models`` names one, and the subjects used (``all`` or one split).

    Attributes:
        model: the atlas method of every cohort not in ``models``.
        split: ``all`` or one split.
        models: cohort -> its atlas method (a model or a ``reconstruct.refined`` entry).
        groups: cohort -> the one clinical group (the generator truth's ``group``) that stands for the cohort in
            the all-cohorts atlas (``results/atlas/``); the other cohorts take all their atlas subjects.
        reference: the cohort the all-cohorts summary measures every other cohort against (default: the first
            configured cohort).
    """

    model: str
    split: str = "all"
    models: dict[str, str] = field(default_factory=dict)
    groups: dict[str, str] = field(default_factory=dict)
    reference: str | None = None

    @classmethod
    def from_dict(cls, block: Mapping[str, Any], models: Mapping[str, ModelSpec],
                  methods: Mapping[str, Method] | None = None) -> "AtlasSettings":
        """The ``atlas:`` block, its model checked against ``models`` and its per-cohort methods against
        ``methods`` (when there are any)."""
        default = "ndm" if "ndm" in models or not models else next(iter(models))
        model = block.get("model", default)
        if models:
            require_model(model, models, "atlas.model")
        per_cohort = dict(block.get("models") or {})
        for cohort, method in per_cohort.items():
            if methods and method not in methods:
                raise ValueError(f"atlas.models.{cohort} '{method}' is neither under models: nor "
                                 f"reconstruct.refined: ({', '.join(methods)})")
        return cls(model, _choice(block.get("split", cls.split), SPLIT_CHOICES, "atlas.split"), per_cohort,
                   dict(block.get("groups") or {}), block.get("reference"))

    def method(self, cohort: str) -> str:
        """The atlas method of ``cohort``: ``models[cohort]``, else ``model``."""
        return self.models.get(cohort, self.model)


@dataclass(frozen=True)
class CycleSettings:
    """``cycle:``: whole cardiac cycles, every frame of a contour series reconstructed by one method.

    Attributes:
        method: a model or a ``reconstruct.refined`` entry (default ``ndm``, else the first method).
        sheets: cohort -> its cycle sheet (TSV: subject, frame, gp, slices; ``ndm.cycle.read_cycle_sheet``).
    """

    method: str = "ndm"
    sheets: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, block: Mapping[str, Any], methods: Mapping[str, Method]) -> "CycleSettings":
        """The ``cycle:`` block, its method checked against ``methods`` (when there are any)."""
        default = "ndm" if "ndm" in methods or not methods else next(iter(methods))
        method = block.get("method", default)
        if methods and method not in methods:
            raise ValueError(f"cycle.method '{method}' is neither under models: nor reconstruct.refined: "
                             f"({', '.join(methods)})")
        return cls(method, {str(k): str(v) for k, v in (block.get("sheets") or {}).items()})


def _methods(models: Mapping[str, ModelSpec], refined: Mapping[str, Any]) -> dict[str, Method]:
    """Every model as a method, then each ``reconstruct.refined`` entry (its model checked)."""
    methods = {m: Method(m, m, align=spec.align) for m, spec in models.items()}
    for name, spec in refined.items():
        settings = dict(spec)
        model = require_model(settings.pop("model"), models, f"reconstruct.refined.{name}.model")
        methods[name] = Method(name, model, RefineSettings.from_dict(settings))
    return methods


@dataclass(frozen=True)
class WorkflowConfig:
    """The whole workflow config, typed; build it with :meth:`from_dict`.

    Attributes:
        raw: the config as Snakemake holds it (cohorts, and the blocks passed to the library unchanged).
        seed: one seed for the whole run.
        device: ``cpu`` or ``cuda`` (training; ``cuda`` also asks for ``gpu=1``).
        results: the output folder.
        on_bad_input: ``skip`` (leave rejected subjects out) or ``fail`` (stop with the reason).
        mesh_format: ``mesh_format``: the reconstruction folders keep their VTP files and, for another of
            ``ndm.io.formats.MESH_FORMATS``, get the same meshes in it beside them.
        cohorts_only: restrict the per-cohort targets to these cohorts (empty: all).
        extent: ``normalisation.extent``, the half-width of the normalised cube.
        qc_render: ``qc.render``, the per-subject QC pictures and the montage.
        models: ``models:`` by name.
        methods: the ``reconstruct`` rule's methods: every model and every ``reconstruct.refined`` entry.
        reconstruct_all: ``reconstruct.models``, methods that reconstruct every subject (default: every model).
        fidelity_methods: ``fidelity.methods`` (default: ``ndm`` and every refined method, where configured).
        template_model: ``baselines.template_model``.
        fit: ``baselines.fit`` (``ndm.baselines.fit.FitSettings`` keys, as given).
        mrnet: ``baselines.mrnet`` (``ndm.baselines.mrnet.MRNetSettings`` keys, as given); trained on the
            cohorts of ``template_model``.
        ablation_models: ``ablation.models``.
        evaluate: ``evaluate:``.
        robustness: ``robustness:``.
        atlas: ``atlas:``.
        cycle: ``cycle:``.
    """

    raw: Mapping[str, Any]
    seed: int = 0
    device: str = "cpu"
    results: str = DEFAULT_RESULTS
    on_bad_input: str = "skip"
    mesh_format: str = DEFAULT_MESH_FORMAT
    cohorts_only: tuple[str, ...] = ()
    extent: float = DEFAULT_EXTENT
    qc_render: bool = True
    models: dict[str, ModelSpec] = field(default_factory=dict)
    methods: dict[str, Method] = field(default_factory=dict)
    reconstruct_all: tuple[str, ...] = ()
    fidelity_methods: tuple[str, ...] = ()
    template_model: str = "ndm"
    fit: dict[str, Any] = field(default_factory=dict)
    mrnet: dict[str, Any] = field(default_factory=dict)
    ablation_models: tuple[str, ...] = ()
    evaluate: EvaluateSettings = EvaluateSettings(methods=())
    robustness: RobustnessSettings = RobustnessSettings()
    atlas: AtlasSettings = AtlasSettings("ndm")
    cycle: CycleSettings = CycleSettings()

    @classmethod
    def from_dict(cls, config: Mapping[str, Any]) -> "WorkflowConfig":
        """The typed view of ``config``; a bad value raises ``ValueError`` with one line naming the key."""
        reconstruct, baselines = _block(config, "reconstruct"), _block(config, "baselines")
        models = {name: ModelSpec.from_dict(name, spec) for name, spec in _block(config, "models").items()}
        methods = _methods(models, reconstruct.get("refined") or {})
        refined = [m for m, method in methods.items() if method.refine is not None]
        default_fidelity = tuple(m for m in ("ndm", *refined) if m in methods)
        return cls(
            raw=config,
            seed=int(config.get("seed", cls.seed)),
            device=config.get("device", cls.device),
            results=config.get("results", cls.results),
            on_bad_input=_choice(config.get("on_bad_input", cls.on_bad_input), BAD_INPUT_CHOICES, "on_bad_input"),
            mesh_format=_choice(config.get("mesh_format", cls.mesh_format), MESH_FORMATS, "mesh_format"),
            cohorts_only=tuple(config.get("cohorts_only") or cls.cohorts_only),
            extent=float(_block(config, "normalisation").get("extent", cls.extent)),
            qc_render=bool(_block(config, "qc").get("render", cls.qc_render)),
            models=models,
            methods=methods,
            reconstruct_all=tuple(reconstruct.get("models", models)),
            fidelity_methods=tuple(_block(config, "fidelity").get("methods", default_fidelity)),
            template_model=baselines.get("template_model", cls.template_model),
            fit=dict(baselines.get("fit", {})),
            mrnet=dict(baselines.get("mrnet", {})),
            ablation_models=tuple(_block(config, "ablation").get("models", cls.ablation_models)),
            evaluate=EvaluateSettings.from_dict(_block(config, "evaluate"), models),
            robustness=RobustnessSettings.from_dict(_block(config, "robustness")),
            atlas=AtlasSettings.from_dict(_block(config, "atlas"), models, methods),
            cycle=CycleSettings.from_dict(_block(config, "cycle"), methods),
        )

    @property
    def logs(self) -> str:
        """Job logs: ``logs`` for the default results folder, else ``{results}/logs`` (a variant keeps its own)."""
        return "logs" if self.results == DEFAULT_RESULTS else f"{self.results}/logs"

    @property
    def benchmarks(self) -> str:
        """Snakemake benchmark files, placed like :attr:`logs`."""
        return "benchmarks" if self.results == DEFAULT_RESULTS else f"{self.results}/benchmarks"

    @property
    def main_models(self) -> list[str]:
        """Models the ``atlas`` target trains (every model neither pretrained nor marked ``ablation``)."""
        return [m for m, spec in self.models.items() if not spec.ablation and not spec.pretrained]

    @property
    def trained_models(self) -> list[str]:
        """Models some target trains (every model but the pretrained ones)."""
        return [m for m, spec in self.models.items() if not spec.pretrained]

    @property
    def slicing(self) -> dict[str, Any]:
        """``slicing:`` as given (required by the schema)."""
        return self.raw["slicing"]

    @property
    def normalisation(self) -> dict[str, Any]:
        """``normalisation:`` as given (the library fills in what is left out)."""
        return self.raw.get("normalisation", {})

    @property
    def model(self) -> dict[str, Any]:
        """The shared ``model:`` block as given."""
        return self.raw.get("model", {})

    def model_spec(self, model: str) -> ModelSpec:
        """The entry of ``model`` under ``models:``; a one-line error for an unknown name."""
        return self.models[require_model(model, self.models, "model")]

    def training_settings(self, model: str) -> TrainingConfig:
        """``model``'s training: the shared ``training:`` block updated by the model's own overrides."""
        return TrainingConfig.from_dict({**self.raw.get("training", {}), **self.model_spec(model).training})

    def model_config(self, model: str) -> dict[str, Any]:
        """``model``'s network: the shared ``model:`` block updated by the model's own overrides."""
        return {**self.model, **self.model_spec(model).model}
