"""Synthetic high-resolution (HR) bi-ventricular label maps with known anatomy, for tests and CPU-sized runs.

Each subject is an ED and an ES label map on one oblique voxel grid of 1.25 x 1.25 x 2.0 mm (the UK Digital
Heart HR protocol), stored as int16 with the structure numbers of a :class:`~ndm.anatomy.LabelMap`, and a
truth JSON with its clinical group and the clinical indices measured on the written maps.

One job per module: :mod:`.populations` (presets ``normal``, ``dcm`` (alias ``dilated``), ``hcm``,
``minf``, ``arv``, ``mixed``; overrides; a subject's draws), :mod:`.anatomy` (the implicit fields),
:mod:`.solve` (volumes -> radii and thicknesses), :mod:`.raster` (the oblique grid and the labels),
:mod:`.measure` (clinical indices of any label map, synthetic or real), :mod:`.subject` (one subject and its
truth) and :mod:`.cohort` (ids, splits, files and the sheet). Figures against real hearts and published
ranges: ``docs/generator.md``.
"""

from .cohort import assign_splits, generate_cohort, generate_planned_subject, sheet_rows, subject_ids, write_subject
from .populations import GROUPS, POPULATIONS, population_group, resolve_population
from .raster import SPACING_MM
from .subject import DEFAULT_LABELS, SyntheticSubject, generate_subject

__all__ = [
    "DEFAULT_LABELS", "GROUPS", "POPULATIONS", "SPACING_MM", "SyntheticSubject", "assign_splits",
    "generate_cohort", "generate_planned_subject", "generate_subject", "population_group", "resolve_population",
    "sheet_rows", "subject_ids", "write_subject",
]
