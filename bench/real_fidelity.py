"""Data fidelity of a trained model on the shipped real contours (bivme-patient1 ED/ES, the six ToF patients).

    python bench/real_fidelity.py MODEL.pt [--refine-steps 100] [--refine KEY=VALUE ...]
                                  [--out results/bench/real_fidelity.csv]

Each case is imported as it is (``ndm.io.gp.read_gp``: duplicates removed, the biventricular epicardium split),
reconstructed by the forward pass (and with ``--refine-steps N`` refined as ``ndm_refined`` is; ``--refine lr=0.1
--refine resolution=[20,40]`` sets any other key of ``reconstruct.refined``, values in YAML), and measured
by ``ndm.evaluate.fidelity``: the exact point-to-triangle distance of every deduplicated input point to the mesh
of its label. Printed per case: ``pooled`` (all labels, the measure of issue #13) and ``lvendo_rv`` (LV
endocardial and RV points only, the measure the ToF peer figure of 1.24 mm uses), and the same for the peer
meshes shipped with each case, and ``ndm_si``: the largest self-intersection (``ndm.geometry.intersection``) of the
three reconstructed surfaces (0 for a fold-free reconstruction). Reads the cases of config/bivme.tsv and config/tof.tsv; writes only ``--out``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ndm.anatomy import SURFACES
from ndm.cohorts import read_sheet
from ndm.evaluate.fidelity import load_meshes, point_distances
from ndm.geometry.intersection import self_intersection
from ndm.io.atomic import write_csv
from ndm.io.gp import read_gp, planes_from_slices
from ndm.io.mesh import triangles
from ndm.reconstruct import reconstruct_cloud
from ndm.refine import RefineSettings
from ndm.train.checkpoint import load_checkpoint

#: The shipped contour cohorts of config/real.yaml: bivme-patient1 ED/ES, then the six ToF patients.
SHEETS = [Path(__file__).resolve().parents[1] / "config" / name for name in ("bivme.tsv", "tof.tsv")]


def cases() -> list[dict]:
    """The shipped contour cases, read from the cohort sheets: name, phase, GP file, slice file, peer meshes."""
    out = []
    for sheet in SHEETS:
        for row in read_sheet(sheet, {"test": 1.0}, 0, kind="contours").itertuples():
            out.append({"case": row.subject, "phase": row.phase, "gp": row.gp, "slices": row.slices,
                        "peer": {s: getattr(row, f"peer_{s}") for s in SURFACES}})
    return out


def _scores(distances: dict[str, np.ndarray]) -> dict[str, float]:
    pooled = np.concatenate(list(distances.values()))
    lvendo_rv = np.concatenate([distances["lv_endo"], distances["rv"]])
    return {"pooled_mm": float(pooled.mean()), "lvendo_rv_mm": float(lvendo_rv.mean()),
            **{f"{s}_mm": float(d.mean()) for s, d in distances.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--refine-steps", type=int, default=0)
    parser.add_argument("--refine", action="append", default=[], metavar="KEY=VALUE",
                        help="another refinement setting (ndm.refine.RefineSettings), value in YAML; repeatable")
    parser.add_argument("--out", default="results/bench/real_fidelity.csv")
    args = parser.parse_args()
    checkpoint = load_checkpoint(args.model)
    chosen = dict(item.split("=", 1) for item in args.refine)
    refine = RefineSettings.from_dict({"steps": args.refine_steps,
                                       **{key: yaml.safe_load(value) for key, value in chosen.items()}})
    rows = []
    for case in cases():
        gp = read_gp(case["gp"], case["slices"])
        planes = planes_from_slices(gp.points, gp.slices)
        started = time.perf_counter()
        result = reconstruct_cloud(gp.points, checkpoint, None, refine, 0, planes, source=str(case["gp"]))
        seconds = time.perf_counter() - started
        ours = _scores(point_distances(gp.points, result.meshes))
        peer = _scores(point_distances(gp.points, load_meshes(case["peer"])))
        rows.append({"case": case["case"], "phase": case["phase"], "n_points": len(gp.points),
                     **{f"ndm_{k}": v for k, v in ours.items()}, **{f"peer_{k}": v for k, v in peer.items()},
                     "ndm_si": max(self_intersection(*triangles(m)) for m in result.meshes.values()),
                     "seconds": seconds})
        print(f"{case['case']:15s} {case['phase']}  pooled {ours['pooled_mm']:5.2f} (peer {peer['pooled_mm']:5.2f})"
              f"  lvendo+rv {ours['lvendo_rv_mm']:5.2f} (peer {peer['lvendo_rv_mm']:5.2f})  SI {rows[-1]['ndm_si']:.4f}"
              f"  {seconds:5.1f} s",
              flush=True)
    table = pd.DataFrame(rows)
    tof = table["case"] != "patient1"
    print(f"bivme-patient1 pooled ED/ES: {' / '.join(f'{v:.2f}' for v in table.loc[~tof, 'ndm_pooled_mm'])} mm; "
          f"ToF mean over 12 frames: pooled {table.loc[tof, 'ndm_pooled_mm'].mean():.2f}, lvendo+rv "
          f"{table.loc[tof, 'ndm_lvendo_rv_mm'].mean():.2f} (peer {table.loc[tof, 'peer_lvendo_rv_mm'].mean():.2f}) mm; "
          f"largest SI {table['ndm_si'].max():.4f}")
    write_csv(args.out, table, "%.4f")


if __name__ == "__main__":
    main()
