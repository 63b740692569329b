"""Robustness study: how each acquisition factor alone moves every method's accuracy.

The test split is re-sliced at controlled levels of ONE factor at a time, every other factor at the paper
protocol (10 SAX + 3 LAX, no shift, no drop, HR pixels, no noise), plus one ``clinical`` level with every
factor drawn (``ndm.prepare.acquisition``). Each method reconstructs every level, and each reconstruction
is measured against the ground truth with ``distance_metrics`` (CD, P2F, HD95: the same samples as the
main table, without the EMD).

``robustness_table`` aggregates per-subject rows into ``method, factor, level, phase`` + means and SDs
over subjects of the surface-mean distances; ``robustness_figure`` draws one panel per factor, CD against
level, one line per method with ±SD error bars.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ndm.anatomy import PHASES, SURFACES, LabelMap  # noqa: E402
from ndm.evaluate.metrics import distance_metrics  # noqa: E402
from ndm.io.atomic import atomic_path  # noqa: E402
from ndm.io.mesh import load_mesh  # noqa: E402
from ndm.io.points import load_points  # noqa: E402
from ndm.methods import Runner  # noqa: E402
from ndm.prepare.acquisition import AcquisitionProtocol, acquisition_seed  # noqa: E402
from ndm.prepare.slicing import slice_subject  # noqa: E402
from ndm.reconstruct import read_planes, write_reconstruction  # noqa: E402

#: Distances of the robustness table (mm), in column order.
ROBUSTNESS_METRICS: tuple[str, ...] = ("cd_mm", "p2f_mm", "hd95_mm")
#: Per-subject row keys.
ROBUSTNESS_KEYS: tuple[str, ...] = ("method", "factor", "level", "subject", "phase")
#: Axis labels of the figure's factors.
FACTOR_LABELS: dict[str, str] = {
    "sax_count": "SAX slices", "shift_sd_mm": "in-plane shift SD (mm)", "missing_basal": "basal slice missing",
    "lax_views": "LAX views", "noise_px": "contour noise (pixels)", "sax_tilt_sd_deg": "SAX tilt SD (degrees)",
    "clinical": "all factors drawn",
}


@dataclass(frozen=True)
class RobustnessLevel:
    """One acquisition of the study: ``factor`` at ``level`` (a label), as acquisition-protocol settings."""

    factor: str
    level: str
    protocol: Mapping[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """Path-safe name, e.g. ``shift_sd_mm-2`` (the folder of its clouds and reconstructions)."""
        return f"{self.factor}-{self.level}".replace(".", "p")


#: Pixel size (mm) of the contour-noise levels: noise is in pixels, and the paper protocol keeps the mask's
#: 1.25 mm HR pixels, so that factor is studied at a mid clinical pixel (1.5-2.1 mm) instead.
NOISE_PIXEL_MM = 1.8
PAPER_LAX = ("lax4ch", "lax2ch", "lax3ch")


def default_levels() -> list[RobustnessLevel]:
    """The study of issue #13: one factor at a time at the paper protocol, then every factor drawn.

    SAX count {13, 10, 8, 6, 4}; in-plane shift SD per axis {0, 1, 2, 4} mm; basal slice missing {no, yes};
    LAX views {3, 1 (4ch), 0}; contour noise {0, 0.5, 1} pixel (at ``NOISE_PIXEL_MM``); the SAX stack's tilt
    off the LV long axis, per-axis SD {0, 8, 16} degrees (8: the clinical protocol's); ``clinical``.
    """
    paper = {"name": "paper"}
    levels = [RobustnessLevel("sax_count", str(n), {**paper, "sax_count": n}) for n in (13, 10, 8, 6, 4)]
    levels += [RobustnessLevel("shift_sd_mm", f"{sd:g}", {**paper, "shift_sd_mm": sd}) for sd in (0.0, 1.0, 2.0, 4.0)]
    levels += [RobustnessLevel("missing_basal", label, {**paper, "drop_slice": drop})
               for label, drop in (("no", "none"), ("yes", "basal"))]
    levels += [RobustnessLevel("lax_views", str(len(views)), {**paper, "lax_views": list(views)})
               for views in (PAPER_LAX, PAPER_LAX[:1], ())]
    levels += [RobustnessLevel("noise_px", f"{px:g}", {**paper, "noise_px": px, "pixel_mm": NOISE_PIXEL_MM})
               for px in (0.0, 0.5, 1.0)]
    levels += [RobustnessLevel("sax_tilt_sd_deg", f"{sd:g}", {**paper, "sax_tilt_sd_deg": sd})
               for sd in (0.0, 8.0, 16.0)]
    return levels + [RobustnessLevel("clinical", "drawn", {"name": "clinical"})]


def subject_distances(pred_dir: str | Path, gt_dir: str | Path, n_points: int, seed: int) -> dict[str, float]:
    """Surface-mean ``cd_mm``, ``p2f_mm``, ``hd95_mm`` of one reconstruction folder against its ground truth."""
    per_surface = [distance_metrics(load_mesh(Path(pred_dir) / f"{s}.vtp"), load_mesh(Path(gt_dir) / f"{s}.vtp"),
                                    n_points, seed) for s in SURFACES]
    return {k: float(np.mean([m[k] for m in per_surface])) for k in ROBUSTNESS_METRICS}


def slice_level(level: RobustnessLevel, cases: list[dict[str, str]], labels: LabelMap, n_points: int, seed: int,
                out_dir: str | Path) -> None:
    """Slice every case's label map at ``level``: ``out_dir/{subject}/{phase}/points.csv`` + ``planes.json``.

    Args:
        cases: dicts with ``subject``, ``phase`` and ``mask`` (its label map).
        labels: the cohort's label numbers.
        n_points: points per cloud (``slicing.n_points``).
        seed: the run seed; each case draws with ``acquisition_seed(seed, subject, phase)``, so every level
            of one subject shares the draws of the factors it does not fix.
    """
    protocol = AcquisitionProtocol.from_dict(dict(level.protocol), f"robustness level {level.name}")
    for case in cases:
        folder = Path(out_dir) / case["subject"] / case["phase"]
        slice_subject(case["mask"], labels, folder / "points.csv", folder / "planes.json", n_points=n_points,
                      seed=acquisition_seed(seed, case["subject"], case["phase"]), protocol=protocol)


def method_rows(run: Runner, method: str, levels: list[RobustnessLevel], cases: list[dict[str, str]],
                points_dirs: dict[str, str], n_points: int, seed: int, work_dir: str | Path) -> pd.DataFrame:
    """Reconstruct every level's clouds with one method and measure them: per-subject rows.

    Args:
        run: the method's runner (``ndm.methods``).
        levels: the study's levels; ``points_dirs`` maps each level name to its folder of clouds (``slice_level``).
        cases: dicts with ``subject``, ``phase`` and ``gt_dir`` (the ground-truth meshes).
        work_dir: where the reconstructions are written (kept for inspection).

    Returns:
        ``ROBUSTNESS_KEYS`` + ``ROBUSTNESS_METRICS`` (surface means), one row per level and case.
    """
    rows = []
    for level in levels:
        for case in cases:
            folder = Path(points_dirs[level.name]) / case["subject"] / case["phase"]
            cloud, planes = load_points(folder / "points.csv", min_points_per_surface=3), read_planes(folder / "planes.json")
            out = Path(work_dir) / level.name / case["subject"] / case["phase"]
            write_reconstruction(run(cloud, planes, str(folder / "points.csv")), out)
            rows.append({"method": method, "factor": level.factor, "level": level.level, "subject": case["subject"],
                         "phase": case["phase"], **subject_distances(out, case["gt_dir"], n_points, seed)})
    return pd.DataFrame(rows, columns=[*ROBUSTNESS_KEYS, *ROBUSTNESS_METRICS])


def robustness_table(rows: pd.DataFrame, levels: list[RobustnessLevel]) -> pd.DataFrame:
    """``method, factor, level, phase, n_subjects`` + each metric's mean and ``_sd`` over subjects.

    Args:
        rows: per-subject rows, ``ROBUSTNESS_KEYS`` + ``ROBUSTNESS_METRICS`` (surface means).
        levels: the study's levels, in the order the table lists them.
    """
    columns = ["method", "factor", "level", "phase", "n_subjects", *ROBUSTNESS_METRICS,
               *[f"{m}_sd" for m in ROBUSTNESS_METRICS]]
    if rows.empty:
        return pd.DataFrame(columns=columns)
    grouped = rows.groupby(["method", "factor", "level", "phase"], sort=False)
    table = grouped[list(ROBUSTNESS_METRICS)].mean().join(
        grouped[list(ROBUSTNESS_METRICS)].std(ddof=1).add_suffix("_sd")).join(
        grouped["subject"].nunique().rename("n_subjects")).reset_index()
    order = {(lv.factor, lv.level): k for k, lv in enumerate(levels)}
    methods = list(pd.unique(rows["method"]))
    table["_level"] = [order.get((f, str(lv)), len(order)) for f, lv in zip(table["factor"], table["level"])]
    table["_method"] = [methods.index(m) for m in table["method"]]
    table["_phase"] = [PHASES.index(p) if p in PHASES else len(PHASES) for p in table["phase"]]
    return table.sort_values(["_method", "_level", "_phase"]).reset_index(drop=True)[columns]


def robustness_figure(table: pd.DataFrame, levels: list[RobustnessLevel], out_png: str | Path) -> None:
    """One panel per factor: mean CD over both phases against level, one line per method, ±SD bars."""
    factors = list(dict.fromkeys(lv.factor for lv in levels))
    fig, axes = plt.subplots(1, len(factors), figsize=(3.2 * len(factors), 3.4), sharey=True, squeeze=False)
    both = table.groupby(["method", "factor", "level"], sort=False)[["cd_mm", "cd_mm_sd"]].mean().reset_index()
    for ax, factor in zip(axes[0], factors):
        labels = [lv.level for lv in levels if lv.factor == factor]
        for method, group in both[both["factor"] == factor].groupby("method", sort=False):
            at = group.set_index("level").reindex(labels)
            ax.errorbar(np.arange(len(labels)), at["cd_mm"], yerr=at["cd_mm_sd"], marker="o", capsize=3,
                        label=method)
        ax.set_xticks(np.arange(len(labels)), labels)
        ax.set_xlabel(FACTOR_LABELS.get(factor, factor))
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("CD, mean of ED and ES (mm)")
    handles = {label: h for ax in axes[0] for h, label in zip(*ax.get_legend_handles_labels())}
    fig.suptitle("Robustness to the acquisition (test split; other factors at the paper protocol)")
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    if handles:
        fig.legend(list(handles.values()), list(handles), loc="upper right", fontsize=8, ncol=len(handles))
    with atomic_path(out_png) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
