"""The multi-stage learning (MSL) schedule: each stage enables one more component of the model."""

from __future__ import annotations

STAGES: tuple[str, ...] = ("centre", "scale", "rotation", "a3", "offsets", "a1a2", "flow")

# Parameter (head) name -> the stage that enables it. Disabled heads output their prior value.
COMPONENT_STAGE: dict[str, str] = {
    "centre": "centre",
    "a0": "scale",
    "quaternion": "rotation",
    "a3": "a3",
    "exo": "offsets",
    "eyo": "offsets",
    "a1": "a1a2",
    "a2": "a1a2",
    "a1_septal": "a1a2",
}


def stage_index(stage: str) -> int:
    """Position of ``stage`` in ``STAGES``; raises ``ValueError`` naming the valid stages."""
    if stage not in STAGES:
        raise ValueError(f"unknown stage '{stage}'; use one of {', '.join(STAGES)}")
    return STAGES.index(stage)


def enabled(component: str, stage: str) -> bool:
    """Whether ``component`` (a key of ``COMPONENT_STAGE`` or ``"flow"``) is active at ``stage``."""
    owner = "flow" if component == "flow" else COMPONENT_STAGE[component]
    return stage_index(owner) <= stage_index(stage)
