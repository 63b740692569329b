"""Names shared by every stage: surfaces, phases, views and the per-cohort label map."""

from __future__ import annotations

from dataclasses import dataclass

SURFACES: tuple[str, ...] = ("lv_endo", "lv_epi", "rv")
PHASES: tuple[str, ...] = ("ED", "ES")
VIEWS: tuple[str, ...] = ("sax", "lax")
STRUCTURES: tuple[str, ...] = ("lv_blood_pool", "lv_myocardium", "rv_blood_pool")


@dataclass(frozen=True)
class LabelMap:
    """Integer label of each structure in a cohort's segmentation masks (never assumed in code)."""

    lv_blood_pool: int
    lv_myocardium: int
    rv_blood_pool: int

    @classmethod
    def from_mapping(cls, mapping: dict[str, int]) -> "LabelMap":
        """Build from ``{"lv_blood_pool": 1, ...}``; raises ``ValueError`` naming a missing key."""
        missing = [name for name in STRUCTURES if name not in mapping]
        if missing:
            raise ValueError(f"label map lacks {', '.join(missing)}; give all of {', '.join(STRUCTURES)}")
        values = {name: int(mapping[name]) for name in STRUCTURES}
        if len(set(values.values())) != len(values):
            raise ValueError(f"label map assigns one number to two structures: {values}")
        if any(v <= 0 for v in values.values()):
            raise ValueError(f"labels must be positive integers (0 is background): {values}")
        return cls(**values)

    @classmethod
    def parse(cls, text: str) -> "LabelMap":
        """Parse the command-line form ``lv_blood_pool=1,lv_myocardium=2,rv_blood_pool=4``."""
        mapping: dict[str, int] = {}
        for item in text.split(","):
            key, sep, value = item.partition("=")
            if not sep or not value.strip().lstrip("-").isdigit():
                raise ValueError(f"cannot read label '{item}': write NAME=INTEGER, e.g. lv_blood_pool=1")
            mapping[key.strip()] = int(value)
        return cls.from_mapping(mapping)

    def as_dict(self) -> dict[str, int]:
        return {name: getattr(self, name) for name in STRUCTURES}
