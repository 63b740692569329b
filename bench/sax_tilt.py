"""How far real SAX stacks are tilted off the LV's long axis, the figure behind the clinical protocol's SAX tilt.

    python bench/sax_tilt.py [--out results/bench/sax_tilt.csv]

For each shipped real stack, the angle (degrees) between its SAX normal and an estimate of the LV's long axis:

- the 14 contour frames (bivme-patient1 ED/ES, the six ToF patients' ED/ES; config/bivme.tsv, config/tof.tsv): the
  SAX normal of the slice file against the principal axis of the peer's fitted LV endocardium shipped with them;
- ukbb-demo1 ED/ES (a 12-slice SAX segmentation, 10 mm apart): the volume's slice normal against
  ``find_heart_axes`` of the label map itself (apex to the centre of the basal opening; coarse at 10 mm).

The principal-axis estimate is itself off the anatomical axis, so it is calibrated on the default cohort's test
split under the paper protocol, whose SAX normal IS the LV long axis: the same angle there is the estimate's own
error. Treating both as 2-D isotropic Gaussian tilts (Rayleigh magnitudes, median = sigma sqrt(2 ln 2)), the
stacks' own per-axis SD is ``sqrt(sigma_real^2 - sigma_estimate^2)``. Prints both sets and the estimate; writes
only ``--out``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ndm.anatomy import LABEL_PRESETS, PHASES, LabelMap
from ndm.evaluate.fidelity import load_meshes
from ndm.io.atomic import write_csv
from ndm.io.gp import planes_from_slices, read_gp
from ndm.io.mesh import load_mesh
from ndm.io.nifti import load_label_map
from ndm.prepare.acquisition import CLINICAL_SAX_TILT_SD_DEG
from ndm.prepare.heart_axes import find_heart_axes
from ndm.prepare.normalise import long_axis_from_planes
from ndm.prepare.pipeline import PreparedPaths, prepare_subject
from ndm.prepare.synthetic.cohort import generate_planned_subject, write_subject
from ndm.workflow import WorkflowPlan

from real_fidelity import cases

REPO = Path(__file__).resolve().parents[1]
UKBB = REPO.parent / "shared" / "data" / "real" / "ukbb-demo1"
RAYLEIGH_MEDIAN = np.sqrt(2.0 * np.log(2.0))


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (degrees, 0-90) between two unsigned directions."""
    return float(np.degrees(np.arccos(min(1.0, abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))))))


def principal_axis(points: np.ndarray) -> np.ndarray:
    """``(3,)`` unit principal axis of ``(N, 3)`` points (mesh vertices of an LV endocardium)."""
    return np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2][0]


def contour_frames() -> list[dict]:
    """The 14 contour frames: SAX normal against the peer LV endocardium's principal axis."""
    rows = []
    for case in cases():
        gp = read_gp(case["gp"], case["slices"])
        normal = long_axis_from_planes(planes_from_slices(gp.points, gp.slices))
        endo = np.asarray(load_meshes(case["peer"])["lv_endo"].points)
        rows.append({"set": "real", "case": case["case"], "phase": case["phase"],
                     "estimate": "peer lv_endo principal axis", "tilt_deg": angle_deg(normal, principal_axis(endo))})
    return rows


def ukbb_stacks() -> list[dict]:
    """ukbb-demo1's SAX stacks: the slice normal against the label map's own heart axes."""
    rows = []
    for phase in PHASES:
        volume = load_label_map(UKBB / f"seg_sa_{phase}.nii.gz")
        axes = find_heart_axes(volume, LabelMap.from_mapping(LABEL_PRESETS["ukbb"]))
        rows.append({"set": "real", "case": "ukbb1", "phase": phase, "estimate": "heart axes of the label map",
                     "tilt_deg": angle_deg(volume.affine[:3, 2], axes.long_axis)})
    return rows


def synthetic_calibration(workdir: Path) -> list[dict]:
    """The default cohort's test split under the paper protocol: the principal-axis estimate's own error."""
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    plan = WorkflowPlan.from_config({**config, "results": str(workdir)})
    seed = plan.config.seed
    settings, labels = plan.prepare.synthetic_settings("synthetic"), LabelMap.from_mapping(
        plan.cohorts.labels("synthetic"))
    rows = []
    for subject in plan.cohorts.subjects("synthetic", "test"):
        masks = write_subject(generate_planned_subject(subject, seed, settings, labels), workdir / "data")
        for phase in PHASES:
            paths = PreparedPaths.in_folder(workdir / subject / phase)
            prepare_subject(masks[phase], labels, paths, dict(plan.config.slicing), dict(plan.config.normalisation),
                            seed, (subject, phase))
            normal = long_axis_from_planes(json.loads(paths.planes_json.read_text()))
            endo = np.asarray(load_mesh(paths.gt_dir / "lv_endo.vtp").points)
            rows.append({"set": "synthetic", "case": subject, "phase": phase,
                         "estimate": "ground-truth lv_endo principal axis",
                         "tilt_deg": angle_deg(normal, principal_axis(endo))})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/bench/sax_tilt.csv")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as workdir:
        table = pd.DataFrame(contour_frames() + ukbb_stacks() + synthetic_calibration(Path(workdir)))
    print(table.to_string(index=False, float_format="%.1f"))
    principal = table[table["estimate"].str.contains("principal")]
    medians = principal.groupby("set")["tilt_deg"].median()
    sigma = medians / RAYLEIGH_MEDIAN
    own = np.sqrt(max(sigma["real"] ** 2 - sigma["synthetic"] ** 2, 0.0))
    print(f"median angle: real stacks {medians['real']:.1f} deg, synthetic (estimate's own error) "
          f"{medians['synthetic']:.1f} deg; per-axis SD real {sigma['real']:.1f}, estimate {sigma['synthetic']:.1f}, "
          f"so the stacks' own tilt SD is about {own:.1f} deg (mean tilt {own * np.sqrt(np.pi / 2):.1f}); "
          f"the clinical protocol draws {CLINICAL_SAX_TILT_SD_DEG:.1f} "
          f"(mean {CLINICAL_SAX_TILT_SD_DEG * np.sqrt(np.pi / 2):.1f})")
    write_csv(args.out, table, "%.3f")


if __name__ == "__main__":
    main()
