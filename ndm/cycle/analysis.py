"""One subject's cycle from its per-frame reconstructions: ``volumes.csv``, ``parameters.csv``, ``phases.json``,
``volumes.png`` and ``parameters.png`` (every file written atomically)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Mapping

from ndm.atlas.aggregate import write_csv
from ndm.cycle.curve import cycle_parameters, cycle_phases, mid_row_series, volume_curve
from ndm.cycle.plots import parameter_figure, volume_figure
from ndm.io.atomic import write_json

log = logging.getLogger(__name__)


def analyse_cycle(recon_dirs: Mapping[int, str | Path], volumes_csv: str | Path, parameters_csv: str | Path,
                  phases_json: str | Path, volumes_png: str | Path, parameters_png: str | Path,
                  title: str = "") -> dict:
    """Measure and draw the cycle whose frame ``f`` is reconstructed in ``recon_dirs[f]`` (meshes in mm and
    ``params.csv``); returns the phases (:func:`ndm.cycle.curve.cycle_phases`)."""
    curve = volume_curve(recon_dirs)
    phases = cycle_phases(curve)
    parameters = cycle_parameters({f: Path(d) / "params.csv" for f, d in recon_dirs.items()})
    series = mid_row_series(parameters)
    write_csv(volumes_csv, curve.merge(series, on="frame", how="left"))
    write_csv(parameters_csv, parameters)
    write_json(phases_json, phases)
    volume_figure(curve, phases, volumes_png, title=f"{title}: volume-time curves" if title else "")
    parameter_figure(parameters, series, phases, parameters_png,
                     title=f"{title}: parameter functions over the cycle" if title else "")
    log.info("%d frames: ED frame %d (LV %.1f mL), ES frame %d (LV %.1f mL), LV EF %.1f %%", phases["n_frames"],
             phases["ed_frame"], phases["lv_edv_ml"], phases["es_frame"], phases["lv_esv_ml"], phases["lv_ef_pct"])
    return phases
