"""The shipped pretrained NDM: ``models/ndm_pretrained.pt`` (card: ``models/README.md``; recipe: config/full.yaml).

``ndm reconstruct`` uses it when no ``--model`` is given; the workflow's ``ndm_pretrained`` method reads it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from ndm.anatomy import PHASES, LabelMap
from ndm.errors import InputError
from ndm.evaluate.mask_cases import mask_case_cd
from ndm.methods import model_runner
from ndm.prepare.synthetic.cohort import generate_planned_subject, write_subject
from ndm.workflow import WorkflowPlan

#: The shipped model file, beside the package in the repository (an editable install finds it there).
SHIPPED_MODEL = Path(__file__).resolve().parents[1] / "models" / "ndm_pretrained.pt"
#: The card's synthetic figures, per test subject, phase and surface (``synthetic_test_cd`` of the shipped model).
CARD_TABLE = SHIPPED_MODEL.with_name("ndm_pretrained_test_cd.csv")


def shipped_model() -> Path:
    """The shipped model's path; a one-line ``InputError`` when this installation has no ``models/`` folder."""
    if not SHIPPED_MODEL.is_file():
        raise InputError(SHIPPED_MODEL, "the shipped pretrained model is not in this installation",
                         "install from the repository (pip install -e .) or pass --model MODEL.pt")
    return SHIPPED_MODEL


def synthetic_test_cd(checkpoint: str | Path, workdir: str | Path, config: Mapping[str, Any]) -> pd.DataFrame:
    """The card's synthetic figures: CD (mm) of ``checkpoint``'s forward pass on the test split of ``config``'s
    cohort ``synthetic``, regenerated and prepared here as the workflow does (same seed, generator settings,
    slicing, normalisation) and measured as the evaluation does (``evaluate.n_points`` samples, ``evaluate.seed``).

    Args:
        checkpoint: an NDM ``model.pt``.
        workdir: an empty folder for the masks, ground truth and clouds.
        config: the workflow config (``config.yaml`` as loaded), whose ``results`` is replaced by ``workdir``.

    Returns:
        One row per test subject, phase and surface: ``subject, phase, surface, cd_mm``.
    """
    plan = WorkflowPlan.from_config({**config, "results": str(workdir)})
    cohort, seed, evaluate = "synthetic", plan.config.seed, plan.config.evaluate
    settings, labels = plan.prepare.synthetic_settings(cohort), LabelMap.from_mapping(plan.cohorts.labels(cohort))
    runners = {"model": model_runner(checkpoint, seed=seed)}
    rows = []
    for subject_id in plan.cohorts.subjects(cohort, "test"):
        masks = write_subject(generate_planned_subject(subject_id, seed, settings, labels), Path(workdir) / "data")
        for phase in PHASES:
            rows += mask_case_cd(masks[phase], labels, runners, Path(workdir) / subject_id / phase,
                                 plan.config.slicing, plan.config.normalisation, seed, (subject_id, phase),
                                 evaluate.n_points, evaluate.seed)
    return pd.DataFrame(rows)[["subject", "phase", "surface", "cd_mm"]]
