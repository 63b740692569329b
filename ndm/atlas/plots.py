"""Fig. 8 of the NDM paper: the population's parameter functions against u, mean curves with SD bands.

Figures are sized for reading at 100 % on a laptop: 14 x 6 in at 100 dpi (1400 x 600 px), fonts >= 9 pt.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ndm.anatomy import PHASES  # noqa: E402
from ndm.atlas.aggregate import LENGTHS, group_atlases  # noqa: E402
from ndm.io.atomic import atomic_path  # noqa: E402

SIZE_IN: tuple[float, float] = (14.0, 6.0)
DPI = 100
PHASE_COLOURS = {"ED": "tab:blue", "ES": "tab:red"}
COHORT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:gray")
SURFACE_TITLES = {"lv_endo": "LV endocardium", "lv_epi": "LV epicardium", "rv": "RV endocardium"}
LABELS = {
    "a1p": "a1'(u) = a0 a1 cos u  [mm]",
    "a2p": "a2'(u) = a0 a2 cos u  [mm]",
    "a3p": "a3'(u) = a0 a3 sin u  [mm]",
    "exo": "e_xo(u)  [mm]",
    "eyo": "e_yo(u)  [mm]",
    "a1p_septal": "a1'_septal(u)  [mm]",
}
RV_LABELS = dict(LABELS, a1p="a1'(u) free wall  [mm]", a1p_septal="a1'(u) septal  [mm]")
RV_PARAMETERS = ("a1p", "a1p_septal", "a2p", "a3p", "exo", "eyo")
NAMES = {"a1p": "a1'(u)", "a2p": "a2'(u)", "a3p": "a3'(u)", "exo": "e_xo(u)", "eyo": "e_yo(u)",
         "a1p_septal": "a1'(u) septal"}
RV_NAMES = dict(NAMES, a1p="a1'(u) free wall")
U_LABEL = "u [rad]  (apex -π/2 → base)"
STYLE = {"font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "legend.fontsize": 10,
         "xtick.labelsize": 9, "ytick.labelsize": 9}


def _band(ax: plt.Axes, rows: pd.DataFrame, colour: str, label: str, linestyle: str = "-",
          alpha: float = 0.25) -> None:
    rows = rows.sort_values("u")
    u, mean, sd = (rows[c].to_numpy(float) for c in ("u", "mean", "sd"))
    ax.plot(u, mean, color=colour, linestyle=linestyle, linewidth=1.8, label=label)
    ax.fill_between(u, mean - sd, mean + sd, color=colour, alpha=alpha, linewidth=0)


def _u_ticks(ax: plt.Axes, u: np.ndarray) -> None:
    lo, hi = float(np.nanmin(u)), float(np.nanmax(u))
    ticks = [t for t in (-np.pi / 2, -np.pi / 3, -np.pi / 6, 0.0, np.pi / 6, np.pi / 3, np.pi / 2)
             if lo - 1e-3 <= t <= hi + 1e-3]
    names = {-np.pi / 2: "-π/2", -np.pi / 3: "-π/3", -np.pi / 6: "-π/6", 0.0: "0", np.pi / 6: "π/6",
             np.pi / 3: "π/3", np.pi / 2: "π/2"}
    ax.set_xticks(ticks, [names[t] for t in ticks])
    ax.set_xlim(lo, hi)


def _save(fig: plt.Figure, paths: list[str | Path]) -> None:
    for path in paths:
        fmt = Path(path).suffix.lstrip(".")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=DPI)
    plt.close(fig)


def _grid(surfaces: list[str], parameters_by_row: list[tuple[str, ...]], title: str) -> tuple[plt.Figure, np.ndarray]:
    n_cols = max(len(p) for p in parameters_by_row)
    fig, axes = plt.subplots(len(parameters_by_row), n_cols, figsize=SIZE_IN, dpi=DPI, squeeze=False)
    fig.suptitle(title, fontsize=12, x=0.01, ha="left")
    return fig, axes


def fig8(atlas: pd.DataFrame, out_png: str | Path, out_pdf: str | Path | None = None,
         title: str = "") -> None:
    """LV endocardium and epicardium (rows) x a1', a2', a3', e_xo, e_yo (columns): mean +- SD, ED and ES."""
    with plt.rc_context(STYLE):
        surfaces = ["lv_endo", "lv_epi"]
        fig, axes = _grid(surfaces, [LENGTHS] * 2, title or "Parameter functions of the LV (mean ± SD)")
        for r, surface in enumerate(surfaces):
            for c, name in enumerate(LENGTHS):
                ax = axes[r, c]
                for phase in PHASES:
                    rows = atlas[(atlas["surface"] == surface) & (atlas["parameter"] == name)
                                 & (atlas["phase"] == phase)]
                    if len(rows):
                        n = int(rows["n"].max())
                        _band(ax, rows, PHASE_COLOURS[phase], f"{phase} (n = {n})")
                _finish(ax, atlas[atlas["surface"] == surface]["u"].to_numpy(float), LABELS[name],
                        f"{SURFACE_TITLES[surface]}: {NAMES[name]}", last_row=r == len(surfaces) - 1)
        _legend(fig, axes)
        fig.tight_layout(rect=(0, 0, 1, 0.91))
        _save(fig, [out_png] + ([out_pdf] if out_pdf else []))


def fig8_rv(atlas: pd.DataFrame, out_png: str | Path, title: str = "") -> None:
    """The RV's parameter functions (free-wall and septal a1', a2', a3', e_xo, e_yo), ED and ES, 2 x 3."""
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 3, figsize=SIZE_IN, dpi=DPI, squeeze=False)
        fig.suptitle(title or "Parameter functions of the RV endocardium (mean ± SD)", fontsize=12, x=0.01,
                     ha="left")
        rv = atlas[atlas["surface"] == "rv"]
        for k, name in enumerate(RV_PARAMETERS):
            ax = axes.flat[k]
            for phase in PHASES:
                rows = rv[(rv["parameter"] == name) & (rv["phase"] == phase)]
                if len(rows):
                    _band(ax, rows, PHASE_COLOURS[phase], f"{phase} (n = {int(rows['n'].max())})")
            _finish(ax, rv["u"].to_numpy(float), RV_LABELS[name], "RV: " + RV_NAMES[name],
                    last_row=k >= 3)
        _legend(fig, axes)
        fig.tight_layout(rect=(0, 0, 1, 0.91))
        _save(fig, [out_png])


def fig8_cohorts(atlases: Mapping[str, pd.DataFrame] | pd.DataFrame, out_png: str | Path,
                 phases: tuple[str, ...] = PHASES, what: str = "cohort") -> None:
    """Cohorts (or the groups of one cohort, ``what="group"``) overlaid: one colour each, ED solid with an SD
    band, ES dashed with a lighter band; the legend gives each one's n."""
    if isinstance(atlases, pd.DataFrame):
        atlases = {c: t for c, t in atlases.groupby("cohort", sort=False)}
    styles = {"ED": ("-", 0.22), "ES": ("--", 0.10)}
    with plt.rc_context(STYLE):
        surfaces = ["lv_endo", "lv_epi"]
        fig, axes = _grid(surfaces, [LENGTHS] * 2, f"Parameter functions of the LV by {what} (mean ± SD; "
                          + ", ".join(f"{p} {'solid' if styles[p][0] == '-' else 'dashed'}" for p in phases) + ")")
        for r, surface in enumerate(surfaces):
            for c, name in enumerate(LENGTHS):
                ax = axes[r, c]
                for k, (cohort, atlas) in enumerate(atlases.items()):
                    colour = COHORT_COLOURS[k % len(COHORT_COLOURS)]
                    for phase in phases:
                        rows = atlas[(atlas["surface"] == surface) & (atlas["parameter"] == name)
                                     & (atlas["phase"] == phase)]
                        if len(rows):
                            linestyle, alpha = styles[phase]
                            _band(ax, rows, colour, f"{cohort} {phase} (n = {int(rows['n'].max())})",
                                  linestyle, alpha)
                u_all = np.concatenate([t.loc[t["surface"] == surface, "u"].to_numpy(float)
                                        for t in atlases.values()])
                _finish(ax, u_all, LABELS[name], f"{SURFACE_TITLES[surface]}: {NAMES[name]}",
                        last_row=r == len(surfaces) - 1)
        _legend(fig, axes)
        fig.tight_layout(rect=(0, 0, 1, 0.91))
        _save(fig, [out_png])


def fig8_groups(long: pd.DataFrame, groups: Mapping[str, str], out_png: str | Path,
                order: tuple[str, ...] = ("normal",)) -> None:
    """One cohort's clinical groups overlaid (``results/{cohort}/atlas/fig8_groups.png``): the atlas of each
    group's subjects (``groups``: subject -> group; ``order`` first) drawn as :func:`fig8_cohorts` draws cohorts."""
    fig8_cohorts(group_atlases(long, groups, order), out_png, what="group")


def _finish(ax: plt.Axes, u: np.ndarray, ylabel: str, title: str, last_row: bool) -> None:
    _u_ticks(ax, u)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if last_row:
        ax.set_xlabel(U_LABEL)


def _legend(fig: plt.Figure, axes: np.ndarray) -> None:
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=min(len(labels), 6),
                   frameon=False)
