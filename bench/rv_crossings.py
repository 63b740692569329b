"""Where the refinement's crossing guard costs data fidelity: per shipped real contour case, each surface's fidelity
with the guard (what ``ndm_refined`` writes) and without it, and how close the model's sheets come to each other.

    python bench/rv_crossings.py [MODEL.pt] [--out results/bench/rv_crossings.csv]

Each case (config/bivme.tsv, config/tof.tsv; MODEL default: the shipped model) is refined with
``RefineSettings.recommended()``. The fitted kernel flows are recorded as ``ndm.refine.deformed`` receives them,
so the same flows are also applied without the guard (``ndm.refine.deformed`` quietens the centres near triangles
that cross and re-applies the flow; unguarded, those meshes self-intersect and could not be written). Printed per
case and surface: the crossing faces of the unguarded mesh, the fidelity (mm) guarded and unguarded, and the
smallest distance (mm) between two vertices of the model's surface on sheets facing each other
(``ndm.geometry.spatial.facing_pairs`` within 1 mm), the thin tips where flat triangles cross first. Writes only
``--out``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import torch

import ndm.refine
from ndm.evaluate.fidelity import point_distances
from ndm.geometry.intersection import crossing_faces
from ndm.geometry.spatial import facing_pairs
from ndm.io.atomic import write_csv
from ndm.io.gp import planes_from_slices, read_gp
from ndm.io.mesh import triangles
from ndm.reconstruct import meshes_in_world, reconstruct_cloud
from ndm.refine import RefineSettings
from ndm.train.checkpoint import load_checkpoint
from real_fidelity import cases

SHIPPED = Path(__file__).resolve().parents[1] / "models" / "ndm_pretrained.pt"
FACING_RADIUS_MM = 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", default=str(SHIPPED))
    parser.add_argument("--out", default="results/bench/rv_crossings.csv")
    args = parser.parse_args()
    checkpoint = load_checkpoint(args.model)
    recorded: list = []
    guarded = ndm.refine.deformed

    def recording(output, flows):
        recorded.append((output, flows))
        return guarded(output, flows)

    ndm.refine.deformed = recording
    rows = []
    for case in cases():
        gp = read_gp(case["gp"], case["slices"])
        recorded.clear()
        result = reconstruct_cloud(gp.points, checkpoint, None, RefineSettings.recommended(), 0,
                                   planes_from_slices(gp.points, gp.slices), source=str(case["gp"]))
        (base, flows), = recorded
        with torch.no_grad():
            free = replace(base, surfaces={**base.surfaces, **{
                s: replace(base[s], vertices=flow(base[s].vertices[0])[None]) for s, flow in flows.items()}})
        unguarded, model_meshes = meshes_in_world(free, result.frame), meshes_in_world(base, result.frame)
        with_guard, without = point_distances(gp.points, result.meshes), point_distances(gp.points, unguarded)
        for s, mesh in unguarded.items():
            vertices, faces = triangles(mesh)
            model_vertices = triangles(model_meshes[s])[0]
            pairs = facing_pairs(model_vertices, faces, FACING_RADIUS_MM)
            gap = (np.linalg.norm(model_vertices[pairs[:, 0]] - model_vertices[pairs[:, 1]], axis=1).min()
                   if len(pairs) else np.nan)
            rows.append({"case": case["case"], "phase": case["phase"], "surface": s,
                         "crossing_faces": int(crossing_faces(vertices, faces).sum()),
                         "guarded_mm": float(with_guard[s].mean()), "unguarded_mm": float(without[s].mean()),
                         "facing_gap_mm": float(gap)})
            print(f"{case['case']:12s} {case['phase']} {s:8s} crossing {rows[-1]['crossing_faces']:4d}  fidelity "
                  f"{rows[-1]['guarded_mm']:.2f} guarded, {rows[-1]['unguarded_mm']:.2f} unguarded  "
                  f"closest facing sheets {gap:.2f} mm", flush=True)
    table = pd.DataFrame(rows)
    print(table.groupby("surface")[["crossing_faces", "guarded_mm", "unguarded_mm", "facing_gap_mm"]].mean()
          .round(3).to_string())
    write_csv(args.out, table, "%.4f")


if __name__ == "__main__":
    main()
