"""The preparation of one subject and phase in one pass over its mask: ground truth, sparse cloud, model inputs.

The same functions serve the single-step commands (``ndm mesh``, ``ndm slice``, ``ndm normalise``); here
the mask is read and its heart axes found once.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ndm.anatomy import SURFACES, LabelMap
from ndm.io.label_check import checked_structures
from ndm.io.nifti import load_label_map
from ndm.prepare.acquisition import AcquisitionProtocol, acquisition_seed
from ndm.prepare.ground_truth import write_ground_truth
from ndm.prepare.heart_axes import find_heart_axes
from ndm.prepare.model_inputs import write_model_inputs
from ndm.prepare.normalise import DEFAULT_EXTENT
from ndm.prepare.slicing import slice_subject


@dataclass(frozen=True)
class PreparedPaths:
    """Where one subject-phase's preparation goes: ``gt_dir/{surface}.vtp``, the cloud and its planes, the
    normalised model inputs and their frame."""

    gt_dir: Path
    points_csv: Path
    planes_json: Path
    inputs_npz: Path
    frame_json: Path

    @classmethod
    def in_folder(cls, folder: str | Path) -> PreparedPaths:
        """One subject-phase prepared into ``folder``: ``gt/``, ``points.csv``, ``planes.json``, ``input.npz``,
        ``frame.json``."""
        folder = Path(folder)
        return cls(folder / "gt", folder / "points.csv", folder / "planes.json", folder / "input.npz",
                   folder / "frame.json")

    @classmethod
    def of_phase(cls, output: Any, index: int) -> PreparedPaths:
        """Phase ``index`` of a preparation job's outputs: lists ``gt`` (the surfaces of every phase, phase-major),
        ``points``, ``planes``, ``npz`` and ``frame`` (one per phase), as the preparation rules name them."""
        return cls(Path(output.gt[index * len(SURFACES)]).parent, Path(output.points[index]),
                   Path(output.planes[index]), Path(output.npz[index]), Path(output.frame[index]))


def slicing_protocol(slicing: dict) -> AcquisitionProtocol | None:
    """The acquisition protocol of ``slicing`` (config ``slicing.protocol`` + ``slicing.acquisition``), or
    ``None`` for ``paper`` without overrides: the fixed planes of ``n_sax`` / ``lax_angles_deg``."""
    name = slicing.get("protocol", "paper")
    overrides = dict(slicing.get("acquisition") or {})
    if name == "paper" and not overrides:
        return None
    return AcquisitionProtocol.from_dict({"name": name, **overrides}, "slicing.acquisition")


def prepare_subject(mask: str | Path, labels: LabelMap, out: PreparedPaths, slicing: dict, normalisation: dict,
                    seed: int, case: tuple[str, str] = ("", "")) -> None:
    """Mask -> ground-truth meshes, SAX/LAX sparse cloud (``slicing`` keys as in the config), model inputs.

    With a drawn protocol (``slicing.protocol: clinical``) each subject-phase ``case`` gets its own draw,
    seeded by ``acquisition_seed(seed, subject, phase)``, recorded in the planes JSON.
    """
    volume = checked_structures(load_label_map(mask), labels)  # other structures (atria, vessels) -> background
    axes = find_heart_axes(volume, labels)
    write_ground_truth(volume, labels, out.gt_dir, axes)
    protocol = slicing_protocol(slicing)
    if protocol is None:
        slice_subject(volume, labels, out.points_csv, out.planes_json, n_points=slicing["n_points"], seed=seed,
                      misalignment_mm=slicing.get("misalignment_mm", 0.0), lax_angles_deg=slicing["lax_angles_deg"],
                      n_sax=slicing["n_sax"], in_plane_spacing_mm=slicing.get("in_plane_spacing_mm"), axes=axes)
    else:
        slice_subject(volume, labels, out.points_csv, out.planes_json, n_points=slicing["n_points"],
                      seed=acquisition_seed(seed, *case), axes=axes, protocol=protocol)
    write_model_inputs(out.points_csv, out.inputs_npz, out.frame_json, gt_dir=out.gt_dir,
                       n_gt_points=normalisation.get("n_gt_points", 2000), seed=seed,
                       extent=normalisation.get("extent", DEFAULT_EXTENT), planes_json=out.planes_json)
