"""Volume-time curves of a reconstructed cycle and the phases found from them.

Per frame, the mesh volumes of :func:`ndm.evaluate.clinical.mesh_volumes` (mL; each surface's open boundary
loops fan-capped): ``lv_blood_ml`` (LV endocardium), ``lv_myo_ml`` (epicardium minus endocardium),
``rv_blood_ml`` (RV endocardium). End-diastole is the frame of the largest LV blood volume, end-systole the
frame of the smallest (the first such frame on a tie); frames are ordered by their time index, whatever order
the sheet lists them in.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from ndm.atlas.aggregate import derived_lengths, read_params
from ndm.atlas.summary import long_axis_rows
from ndm.evaluate.clinical import VOLUMES, ejection_fraction_pct, mesh_volumes

CURVE_COLUMNS: tuple[str, ...] = ("frame", *VOLUMES)
PARAMETER_COLUMNS: tuple[str, ...] = ("frame", "surface", "parameter", "u", "value")


def frame_name(frame: int) -> str:
    """The folder name of frame ``frame``: three digits at least (``7`` -> ``007``), as biv-me numbers files."""
    return f"{int(frame):03d}"


def volume_curve(recon_dirs: Mapping[int, str | Path]) -> pd.DataFrame:
    """``volumes.csv``: one row per frame (sorted by frame), the mesh volumes (mL) of its reconstruction folder."""
    rows = [{"frame": int(frame), **mesh_volumes(folder)} for frame, folder in recon_dirs.items()]
    return pd.DataFrame(rows, columns=list(CURVE_COLUMNS)).sort_values("frame").reset_index(drop=True)


def cycle_phases(curve: pd.DataFrame) -> dict[str, float | int]:
    """ED (largest LV blood volume) and ES (smallest) of a volume curve, and the indices at those frames.

    Returns ``ed_frame``, ``es_frame``, ``n_frames``, ``lv_edv_ml``, ``lv_esv_ml``, ``lv_ef_pct``,
    ``rv_edv_ml``, ``rv_esv_ml``, ``rv_ef_pct`` (RV volumes at the LV's ED and ES frames) and the RV's own
    extremes ``rv_max_frame``, ``rv_min_frame``.
    """
    if len(curve) < 2:
        raise ValueError(f"a cycle needs at least two frames; got {len(curve)}")
    ordered = curve.sort_values("frame", kind="stable").reset_index(drop=True)
    lv, rv = ordered["lv_blood_ml"].to_numpy(float), ordered["rv_blood_ml"].to_numpy(float)
    frames = ordered["frame"].to_numpy(int)
    ed, es = int(np.argmax(lv)), int(np.argmin(lv))
    return {"ed_frame": int(frames[ed]), "es_frame": int(frames[es]), "n_frames": len(frames),
            "lv_edv_ml": float(lv[ed]), "lv_esv_ml": float(lv[es]), "lv_ef_pct": ejection_fraction_pct(lv[ed], lv[es]),
            "rv_edv_ml": float(rv[ed]), "rv_esv_ml": float(rv[es]), "rv_ef_pct": ejection_fraction_pct(rv[ed], rv[es]),
            "rv_max_frame": int(frames[np.argmax(rv)]), "rv_min_frame": int(frames[np.argmin(rv)])}


def cyclic_frame_distance(a: int, b: int, n_frames: int) -> int:
    """Frames between ``a`` and ``b`` on a cycle of ``n_frames`` (the frames of one heartbeat repeat: the last
    frame is next to frame 0), e.g. 1 for frames 24 and 0 of 25."""
    if n_frames < 1:
        raise ValueError(f"a cycle has at least one frame; got {n_frames}")
    step = abs(int(a) - int(b)) % n_frames
    return min(step, n_frames - step)


def cycle_parameters(params: Mapping[int, str | Path | pd.DataFrame]) -> pd.DataFrame:
    """``parameters.csv`` of a cycle: the atlas's derived lengths (mm; :func:`ndm.atlas.aggregate.derived_lengths`)
    of every frame, columns :data:`PARAMETER_COLUMNS`, sorted by frame."""
    parts = []
    for frame, source in sorted(params.items()):
        table = source if isinstance(source, pd.DataFrame) else read_params(source)
        parts.append(derived_lengths(table).assign(frame=int(frame)))
    return pd.concat(parts, ignore_index=True).loc[:, list(PARAMETER_COLUMNS)]


def mid_row_series(parameters: pd.DataFrame) -> pd.DataFrame:
    """Per frame, the scalars of the parameter figure (mm): LV endocardial mid radius ``lv_r_mid``
    ((a1' + a2') / 2 at the mid row of :func:`ndm.atlas.summary.long_axis_rows`), LV epicardial length
    ``lv_length`` (a3' at the base minus a3' at the apex) and the RV free-wall and septal a1' at its mid row."""
    out = {}
    for surface in ("lv_endo", "rv"):
        rows = parameters[parameters["surface"] == surface]
        mid = long_axis_rows(rows["u"])["mid"]
        wide = rows[rows["u"] == mid].pivot_table(index="frame", columns="parameter", values="value",
                                                 aggfunc="first")
        if surface == "lv_endo":
            out["lv_r_mid"] = (wide["a1p"] + wide["a2p"]) / 2
        else:
            out["rv_a1_mid"], out["rv_a1_septal_mid"] = wide["a1p"], wide["a1p_septal"].abs()
    a3 = parameters[(parameters["surface"] == "lv_epi") & (parameters["parameter"] == "a3p")]
    out["lv_length"] = a3.groupby("frame")["value"].agg(lambda v: float(v.max() - v.min()))
    return pd.DataFrame(out).reset_index().rename(columns={"index": "frame"})
