"""Figures of a reconstructed cycle: the volume-time curves and the parameter functions over time.

Sized as the atlas figures (:mod:`ndm.atlas.plots`): 14 x 6 in at 100 dpi, fonts >= 9 pt.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ndm.atlas.plots import DPI, LABELS, SIZE_IN, STYLE, _save, _u_ticks  # noqa: E402

CURVES = {"lv_blood_ml": ("LV", "tab:red"), "rv_blood_ml": ("RV", "tab:blue")}
#: The u-functions drawn per frame (surface, parameter, title), coloured by time.
FUNCTIONS = (("lv_endo", "a1p", "LV endocardium: a1'(u)"), ("lv_endo", "a3p", "LV endocardium: a3'(u)"),
             ("rv", "a1p", "RV: a1'(u) free wall"))
#: The per-frame scalars of :func:`ndm.cycle.curve.mid_row_series` (column, label).
SERIES = (("lv_r_mid", "LV mid radius (a1'+a2')/2 [mm]"), ("lv_length", "LV length a3'(base)-a3'(apex) [mm]"),
          ("rv_a1_mid", "RV mid a1' [mm]"))


def volume_figure(curve: pd.DataFrame, phases: dict, out_png: str | Path, title: str = "") -> None:
    """LV and RV blood volume (mL) against frame, ED and ES of the LV curve marked."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(SIZE_IN[0] / 2, SIZE_IN[1]), dpi=DPI)
        for column, (name, colour) in CURVES.items():
            ax.plot(curve["frame"], curve[column], "o-", color=colour, label=f"{name} blood volume")
        for key, name, style in (("ed_frame", "ED", "-"), ("es_frame", "ES", "--")):
            ax.axvline(phases[key], color="0.3", linestyle=style, linewidth=1.2,
                       label=f"{name}: frame {phases[key]}")
        ax.set_xlabel("frame")
        ax.set_ylabel("volume [mL] (capped mesh)")
        ax.set_title(title or "Volume-time curves")
        ax.grid(True, alpha=0.3)
        ax.legend(frameon=False)
        fig.tight_layout()
        _save(fig, [out_png])


def parameter_figure(parameters: pd.DataFrame, series: pd.DataFrame, phases: dict, out_png: str | Path,
                     title: str = "") -> None:
    """Top row: u-functions of every frame, coloured by time (viridis, first frame dark); bottom row: the
    mid-row scalars against frame, ED and ES marked."""
    frames = np.sort(parameters["frame"].unique())
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 1.0, len(frames)))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 3, figsize=SIZE_IN, dpi=DPI, squeeze=False)
        fig.suptitle(title or "Parameter functions over the cycle", fontsize=12, x=0.01, ha="left")
        for ax, (surface, name, heading) in zip(axes[0], FUNCTIONS):
            rows = parameters[(parameters["surface"] == surface) & (parameters["parameter"] == name)]
            for frame, colour in zip(frames, colours):
                part = rows[rows["frame"] == frame].sort_values("u")
                ax.plot(part["u"], part["value"], color=colour, linewidth=1.0)
            _u_ticks(ax, rows["u"].to_numpy(float))
            ax.set_title(heading)
            ax.set_ylabel(LABELS[name])
            ax.set_xlabel("u [rad]")
            ax.grid(True, alpha=0.3)
        mappable = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(frames.min(), frames.max()))
        fig.colorbar(mappable, ax=list(axes[0]), label="frame", fraction=0.02, pad=0.01)
        for ax, (column, label) in zip(axes[1], SERIES):
            ax.plot(series["frame"], series[column], "o-", color="tab:purple", label="free wall")
            if column == "rv_a1_mid":
                ax.plot(series["frame"], series["rv_a1_septal_mid"], "o--", color="tab:purple", label="septal |a1'|")
                ax.legend(frameon=False)
            for key, style in (("ed_frame", "-"), ("es_frame", "--")):
                ax.axvline(phases[key], color="0.3", linestyle=style, linewidth=1.0)
            ax.set_ylabel(label)
            ax.set_xlabel("frame (ED solid line, ES dashed)")
            ax.grid(True, alpha=0.3)
        _save(fig, [out_png])
