"""How much of a model's forward-pass error on the shipped real contours is pose: the rigid motion that best fits
its meshes to the contours.

    python bench/real_pose.py [MODEL.pt] [--out results/bench/real_pose.csv]

Each case of ``bench/real_fidelity.py`` (bivme-patient1 ED/ES, the six ToF patients) is reconstructed by the forward
pass (the shipped model by default); the meshes are then moved by the rigid motion that best fits them to the
contour points, found by label-aware ICP: every point's nearest vertex of its own surface's mesh
(``scipy.spatial.cKDTree``), then the least-squares rotation (``scipy.spatial.transform.Rotation.align_vectors``)
and translation, :data:`ICP_ITERATIONS` times. Printed per case: the pooled data fidelity (mm) before and after,
the rotation's angle, and how much of it tilts the model frame's long axis. Diagnostic only: the motion is fitted
to the very points it is measured on. Writes only ``--out``.
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd
import pyvista as pv
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ndm.anatomy import SURFACES
from ndm.evaluate.fidelity import point_distances
from ndm.io.atomic import write_csv
from ndm.io.gp import planes_from_slices, read_gp
from ndm.pretrained import SHIPPED_MODEL
from ndm.reconstruct import reconstruct_cloud
from ndm.train.checkpoint import load_checkpoint

from real_fidelity import _scores, cases
from sax_tilt import angle_deg

ICP_ITERATIONS = 30


def rigid_fit(meshes: dict[str, pv.PolyData], cloud: pd.DataFrame) -> tuple[Rotation, np.ndarray]:
    """The rotation ``R`` and translation ``t`` (mm) for which ``R p + t`` of every mesh vertex ``p`` best fits the
    cloud's points of the same label (label-aware point-to-vertex ICP)."""
    vertices = {s: np.asarray(meshes[s].points, float) for s in SURFACES}
    points = {s: cloud.loc[cloud["surface"] == s, ["x", "y", "z"]].to_numpy(float) for s in SURFACES}
    rotation, translation = Rotation.identity(), np.zeros(3)
    for _ in range(ICP_ITERATIONS):
        matched = [vertices[s][cKDTree(rotation.apply(vertices[s]) + translation).query(points[s])[1]]
                   for s in SURFACES]
        source, target = np.concatenate(matched), np.concatenate([points[s] for s in SURFACES])
        rotation = Rotation.align_vectors(target - target.mean(axis=0), source - source.mean(axis=0))[0]
        translation = target.mean(axis=0) - rotation.apply(source.mean(axis=0))
    return rotation, translation


def moved(meshes: dict[str, pv.PolyData], rotation: Rotation, translation: np.ndarray) -> dict[str, pv.PolyData]:
    out = {}
    for surface, mesh in meshes.items():
        out[surface] = mesh.copy()
        out[surface].points = rotation.apply(np.asarray(mesh.points, float)) + translation
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", default=str(SHIPPED_MODEL))
    parser.add_argument("--out", default="results/bench/real_pose.csv")
    args = parser.parse_args()
    checkpoint = load_checkpoint(args.model)
    rows = []
    for case in cases():
        gp = read_gp(case["gp"], case["slices"])
        result = reconstruct_cloud(gp.points, checkpoint, planes=planes_from_slices(gp.points, gp.slices),
                                   source=str(case["gp"]))
        rotation, translation = rigid_fit(result.meshes, gp.points)
        before = _scores(point_distances(gp.points, result.meshes))["pooled_mm"]
        after = _scores(point_distances(gp.points, moved(result.meshes, rotation, translation)))["pooled_mm"]
        long_axis = result.frame.rotation[2]
        tilt = angle_deg(rotation.apply(long_axis), long_axis)
        rows.append({"case": case["case"], "phase": case["phase"], "forward_mm": before, "rigid_mm": after,
                     "rotation_deg": np.degrees(rotation.magnitude()), "long_axis_tilt_deg": tilt})
        print(f"{case['case']:11s} {case['phase']}  forward {before:5.2f}  rigidly fitted {after:5.2f} mm  "
              f"rotation {rows[-1]['rotation_deg']:5.1f} deg, of it a long-axis tilt {tilt:5.1f}", flush=True)
    write_csv(args.out, pd.DataFrame(rows), "%.4f")


if __name__ == "__main__":
    main()
