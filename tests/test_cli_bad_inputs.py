"""Every ``ndm`` sub-command on bad input, through the installed console script (issue #12).

Each row of :data:`CASES` is one bad value of one argument. The contract: exit status 2, exactly one
non-empty line on stderr, naming the offending argument or file, no Python traceback, and no output file
left behind. :data:`WARNING_CASES` checks that an input in the wrong unit (metres, micrometres, x 1000) gets
one WARNING line and the command goes on; the last test that ``python -m ndm`` behaves like the console script.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import nibabel as nib
import numpy as np
import pandas as pd
import pyvista as pv
import pytest

from ndm.anatomy import SURFACES, LabelMap
from ndm.cli import SLICE_MIN_POINTS, SLICE_PLANES
from ndm.io.nifti import save_label_map
from ndm.prepare.slicing import LAX_ANGLES_DEG, slice_subject

LABELS = "lv_blood_pool=1,lv_myocardium=2,rv_blood_pool=3"
AFFINE = np.diag([1.25, 1.25, 2.0, 1.0])
GP_HEADER = "x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"
#: Broken label maps (a placeholder each) and the words the error line must hold, for mesh and slice alike.
MASK_CASES = {
    "notnifti": "not a readable NIfTI",
    "truncated": "truncated or corrupt",
    "twod": "3-D",
    "zeros": "empty",
    "norv": "rv_blood_pool",
    "wronglabels": "lv_blood_pool",
}


def _good_labels() -> np.ndarray:
    """A box-shaped heart: myocardium around an LV blood pool, an RV beside it (labels 1/2/3)."""
    data = np.zeros((30, 30, 20), np.int16)
    data[8:22, 8:22, 4:16] = 2
    data[11:19, 11:19, 4:16] = 1
    data[22:27, 8:22, 6:14] = 3
    return data


#: (row id, arguments with {placeholders} for the files of :func:`inputs`, fragments the error line must hold).
#: ``{out}`` is a folder of the row's own that must hold no file afterwards.
CASES: list[tuple[str, str, tuple[str, ...]]] = [
    ("no-command", "", ("no command given", "synth")),
    ("unknown-command", "frobnicate", ("frobnicate",)),
    ("unknown-option", "synth --n 1 --out {out} --colour red", ("--colour",)),
    ("synth-missing-n", "synth --out {out}", ("--n",)),
    ("synth-n-0", "synth --n 0 --out {out}", ("--n", "'0'")),
    ("synth-n-negative", "synth --n -1 --out {out}", ("--n", "'-1'")),
    ("synth-n-text", "synth --n abc --out {out}", ("--n", "'abc'")),
    ("synth-population", "synth --n 1 --population athletic --out {out}", ("--population", "athletic", "normal")),
    ("synth-seed-negative", "synth --n 1 --seed -3 --out {out}", ("--seed",)),
    ("synth-seed-float", "synth --n 1 --seed 1.5 --out {out}", ("--seed",)),
    ("synth-out-under-file", "synth --n 1 --out {afile}/cohort", ("--out", "{afile}")),
    ("synth-out-read-only", "synth --n 1 --out {readonly}/cohort", ("--out", "{readonly}")),
    ("mesh-missing-file", "mesh {out}/absent.nii.gz --labels " + LABELS + " --out {out}", ("absent.nii.gz",)),
    ("mesh-folder", "mesh {folder} --labels " + LABELS + " --out {out}", ("mask", "{folder}", "folder")),
    ("mesh-empty-file", "mesh {empty} --labels " + LABELS + " --out {out}", ("{empty}", "empty")),
    ("mesh-labels-incomplete", "mesh {mask} --labels lv_blood_pool=1 --out {out}", ("--labels", "lv_myocardium")),
    ("mesh-labels-garbage", "mesh {mask} --labels lv=one --out {out}", ("--labels", "NAME=INTEGER")),
    ("mesh-out-is-file", "mesh {mask} --labels " + LABELS + " --out {afile}", ("--out", "{afile}", "is a file")),
    ("mesh-out-occupied", "mesh {mask} --labels " + LABELS + " --out {occupied}", ("{occupied}", "lv_endo.vtp")),
    ("slice-points-0", "slice {mask} --labels " + LABELS + " --out {out}/p.csv --points 0",
     ("--points", f">= {SLICE_MIN_POINTS}")),
    ("slice-points-negative", "slice {mask} --labels " + LABELS + " --out {out}/p.csv --points -1", ("--points",)),
    ("slice-points-too-few", "slice {mask} --labels " + LABELS + " --out {out}/p.csv --points 10",
     ("--points", f">= {SLICE_MIN_POINTS}", "planes")),
    ("slice-misalignment-negative", "slice {mask} --labels " + LABELS + " --out {out}/p.csv --misalignment-mm -2",
     ("--misalignment-mm", ">= 0")),
    ("slice-misalignment-nan", "slice {mask} --labels " + LABELS + " --out {out}/p.csv --misalignment-mm nan",
     ("--misalignment-mm",)),
    ("slice-out-is-folder", "slice {mask} --labels " + LABELS + " --out {folder}", ("--out", "{folder}", "folder")),
    ("slice-out-read-only", "slice {mask} --labels " + LABELS + " --out {readonly}/p.csv", ("--out", "{readonly}")),
    ("slice-planes-occupied", "slice {mask} --labels " + LABELS + " --out {occupied}/p.csv",
     ("{occupied}", "p.planes.json")),
    ("normalise-missing", "normalise {out}/absent.csv --out {out}/x.npz", ("points", "absent.csv", "not found")),
    ("normalise-bad-columns", "normalise {badcloud} --out {out}/x.npz", ("{badcloud}", "missing column")),
    ("normalise-nifti", "normalise {mask} --out {out}/x.npz", ("{mask}", "CSV")),
    ("normalise-gt-missing", "normalise {cloud} --out {out}/x.npz --gt {out}/gt", ("--gt", "folder not found")),
    ("normalise-out-under-file", "normalise {cloud} --out {afile}/x.npz", ("--out", "{afile}")),
    ("fit-missing-cloud", "fit {out}/none.csv --out {out}", ("{out}/none.csv",)),
    ("fit-not-a-cloud", "fit {notnifti} --out {out}", ("{notnifti}",)),
    ("fit-steps-0", "fit {cloud} --out {out} --steps 0", ("--steps",)),
    ("fit-resolution-small", "fit {cloud} --out {out} --resolution 1x2", ("--resolution",)),
    ("fit-out-under-a-file", "fit {cloud} --out {cloud}/recon", ("--out",)),
    ("fit-format-unknown", "fit {cloud} --out {out} --format VTP", ("--format", "'VTP'", "vtp, vtk, obj, stl or ply")),
    ("reconstruct-format-unknown", "reconstruct {cloud} --model {model} --out {out} --format xyz",
     ("--format", "'xyz'", "vtp, vtk, obj, stl or ply")),
    ("reconstruct-model-missing", "reconstruct {cloud} --model {out}/model.pt --out {out}", ("--model", "model.pt")),
    ("reconstruct-not-a-model", "reconstruct {cloud} --model {model} --out {out}",
     ("{model}", "not a readable model")),
    ("reconstruct-resolution-small", "reconstruct {cloud} --model {model} --out {out} --resolution 1x2",
     ("--resolution", "1x2")),
    ("reconstruct-resolution-text", "reconstruct {cloud} --model {model} --out {out} --resolution abc",
     ("--resolution", "abc")),
    ("reconstruct-refine-steps", "reconstruct {cloud} --model {model} --out {out} --refine-steps -5",
     ("--refine-steps", ">= 0")),
    ("reconstruct-refine-lr-0", "reconstruct {cloud} --model {model} --out {out} --refine-lr 0",
     ("--refine-lr", "> 0")),
    ("reconstruct-refine-lr-negative", "reconstruct {cloud} --model {model} --out {out} --refine-lr -1",
     ("--refine-lr",)),
    ("reconstruct-refine-twice", "reconstruct {cloud} --model {model} --out {out} --refine --refine-steps 5",
     ("--refine-steps", "not allowed with", "--refine")),
    ("reconstruct-planes-not-json", "reconstruct {cloud} --model {model} --out {out} --planes {badcloud}",
     ("--planes", "{badcloud}", "planes JSON")),
    ("reconstruct-planes-wrong-shape", "reconstruct {cloud} --model {model} --out {out} --planes {wrongplanes}",
     ("--planes", "{wrongplanes}")),
    ("metrics-not-a-mesh", "metrics {notmesh} {mesh}", ("{notmesh}", "not a readable mesh")),
    ("metrics-nifti", "metrics {mask} {mesh}", ("{mask}", "not a surface mesh", "ImageData")),
    ("metrics-missing-gt", "metrics {mesh} {out}/gt.vtp", ("gt", "not found")),
    ("metrics-points-0", "metrics {mesh} {mesh} --points 0", ("--points",)),
    ("import-gp-nifti", "import-gp {mask} --out {out}/p.csv", ("{mask}", "not a biv-me guide-point file")),
    ("import-gp-text", "import-gp {badcloud} --out {out}/p.csv", ("{badcloud}", "not a biv-me guide-point file")),
    ("import-gp-text-coordinates", "import-gp {gptext} --out {out}/p.csv", ("{gptext}", "text in x, y, z")),
    ("import-gp-slices-missing", "import-gp {gp} --slices {out}/SliceInfoFile.txt --out {out}/p.csv",
     ("--slices", "SliceInfoFile.txt")),
    ("import-gp-slices-binary", "import-gp {gp} --slices {mask} --out {out}/p.csv", ("{mask}", "not a text file")),
    ("import-gp-slices-not-slices", "import-gp {gp} --slices {badcloud} --out {out}/p.csv",
     ("{badcloud}", "slice record")),
    ("import-gp-out-under-file", "import-gp {gp} --out {afile}/p.csv", ("--out", "{afile}")),
    ("import-gp-landmarks-folder", "import-gp {gp} --out {out}/p.csv --landmarks {folder}",
     ("--landmarks", "{folder}")),
    ("mesh-preset-misfit", "mesh {mask} --labels ndm --out {out}",
     ("{mask}", "rv_blood_pool=4", "presets that fit: ukbb")),
    ("slice-unknown-preset", "slice {mask} --labels kaggle --out {out}/p.csv", ("--labels", "kaggle", "ukbb")),
    ("import-stack-missing-file", "import-stack {out}/absent.nii.gz --labels ukbb --out {out}/p.csv",
     ("sax", "absent.nii.gz")),
    ("import-stack-not-nifti", "import-stack {notnifti} --labels ukbb --out {out}/p.csv",
     ("{notnifti}", "not a readable NIfTI")),
    ("import-stack-no-labels", "import-stack {mask} --out {out}/p.csv", ("--labels",)),
    ("import-stack-unknown-preset", "import-stack {mask} --labels kaggle --out {out}/p.csv",
     ("--labels", "kaggle", "ukbb, mnms, acdc, mmwhs, ndm")),
    ("import-stack-preset-misfit", "import-stack {mask} --labels mmwhs --out {out}/p.csv",
     ("{mask}", "lv_blood_pool=500", "presets that fit: ukbb, mnms, acdc")),
    ("import-stack-empty", "import-stack {zeros} --labels ukbb --out {out}/p.csv", ("{zeros}", "empty")),
    ("import-stack-lax-missing", "import-stack {mask} --lax {out}/la.nii.gz --labels ukbb --out {out}/p.csv",
     ("--lax", "la.nii.gz")),
    ("import-stack-lax-not-nifti", "import-stack {mask} --lax {notnifti} --labels ukbb --out {out}/p.csv",
     ("{notnifti}", "not a readable NIfTI")),
    ("import-stack-lax-labels-garbage", "import-stack {mask} --labels ukbb --lax-labels lv=one --out {out}/p.csv",
     ("--lax-labels", "NAME=INTEGER")),
    ("import-stack-out-under-file", "import-stack {mask} --labels ukbb --out {afile}/p.csv", ("--out", "{afile}")),
    ("import-stack-planes-occupied", "import-stack {mask} --labels ukbb --out {occupied}/p.csv",
     ("{occupied}", "p.planes.json")),
    *[(f"{command}-{kind}", f"{command} {{{kind}}} --labels {LABELS} --out {{out}}{target}", (f"{{{kind}}}", words))
      for command, target in (("mesh", ""), ("slice", "/p.csv")) for kind, words in MASK_CASES.items()],
]


def _write_masks(root: Path) -> dict[str, Path]:
    """The good label map and one file per entry of :data:`MASK_CASES`."""
    files = {name: root / f"{name}.nii.gz" for name in ("mask", *MASK_CASES)}
    good = _good_labels()
    save_label_map(files["mask"], good, AFFINE)
    files["notnifti"].write_text("this is not an image\n")
    noisy = good.copy()
    noisy[0:4] = np.random.default_rng(1).integers(0, 3, noisy[0:4].shape)
    save_label_map(files["truncated"], noisy, AFFINE)
    files["truncated"].write_bytes(files["truncated"].read_bytes()[:-300])
    nib.save(nib.Nifti1Image(np.ones((30, 30), np.int16), AFFINE), str(files["twod"]))
    save_label_map(files["zeros"], np.zeros_like(good), AFFINE)
    save_label_map(files["norv"], np.where(good == 3, 0, good), AFFINE)
    save_label_map(files["wronglabels"], np.where(good > 0, good + 4, 0), AFFINE)
    return files


def _write_inputs(root: Path) -> dict[str, Path]:
    """One file per kind of bad (and good) input the rows name, keyed by placeholder."""
    files = _write_masks(root)
    files.update({name.split(".")[0]: root / name for name in (
        "empty.nii.gz", "afile.txt", "badcloud.csv", "model.pt", "notmesh.vtp", "mesh.vtp", "gp.txt", "gptext.txt",
        "wrongplanes.json", "cloud.csv")})
    files["empty"].touch()
    files["afile"].write_text("a plain file\n")
    files["badcloud"].write_text("a,b\n1,2\n")
    files["model"].write_text("not a checkpoint\n")
    files["notmesh"].write_text("not a mesh\n")
    pv.Icosphere(radius=30.0, nsub=2).save(files["mesh"])
    rows = [(0, 0, 0, "SAX_LV_ENDOCARDIAL", 1), (30, 0, 0, "SAX_LV_EPICARDIAL", 1), (60, 0, 0, "SAX_RV_FREEWALL", 1)]
    files["gp"].write_text(GP_HEADER + "".join(f"{x}\t{y}\t{z}\t{t}\t{f}\t1.0\t0\n" for x, y, z, t, f in rows))
    files["gptext"].write_text(GP_HEADER + "1\ttwo\t3\tSAX_LV_ENDOCARDIAL\t1\t1.0\t0\n")
    files["wrongplanes"].write_text(json.dumps({"planes": [{"name": "sax00"}]}))
    slice_subject(files["mask"], LabelMap.parse(LABELS), files["cloud"], root / "cloud.planes.json",
                  n_points=400, seed=0)
    files.update(_write_wrong_units(root, files))
    return files


def _write_wrong_units(root: Path, files: dict[str, Path]) -> dict[str, Path]:
    """Good inputs in the wrong unit: the cloud x 1000 and in metres, the GP file in metres, the mask's voxel
    sizes in micrometres."""
    scaled = {}
    for name, factor in (("cloud_x1000", 1000.0), ("cloud_metres", 0.001)):
        cloud = pd.read_csv(files["cloud"])
        cloud[["x", "y", "z"]] *= factor
        scaled[name] = root / f"{name}.csv"
        cloud.to_csv(scaled[name], index=False)
    table = pd.read_csv(files["gp"], sep="\t")
    table[["x", "y", "z"]] *= 0.001
    scaled["gp_metres"] = root / "gp_metres.txt"
    table.to_csv(scaled["gp_metres"], sep="\t", index=False)
    scaled["mask_um"] = root / "mask_um.nii.gz"
    save_label_map(scaled["mask_um"], _good_labels(), AFFINE @ np.diag([1000.0, 1000.0, 1000.0, 1.0]))
    scaled["mask_metres"] = root / "mask_metres.nii.gz"
    save_label_map(scaled["mask_metres"], _good_labels(), AFFINE @ np.diag([0.001, 0.001, 0.001, 1.0]))
    return scaled


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, str]:
    """Placeholder -> path of every file and folder the rows name (``{out}`` is filled in per row)."""
    root = tmp_path_factory.mktemp("bad_inputs")
    files = _write_inputs(root)
    folder, occupied, readonly = root / "folder", root / "occupied", root / "readonly"
    folder.mkdir()
    (occupied / "lv_endo.vtp").mkdir(parents=True)
    (occupied / "p.planes.json").mkdir()
    readonly.mkdir()
    readonly.chmod(stat.S_IRUSR | stat.S_IXUSR)
    if os.access(readonly, os.W_OK):  # root writes anywhere on disk: /proc refuses new entries even to root
        readonly = Path("/proc")
    places = {name: str(path) for name, path in files.items()}
    places.update(folder=str(folder), occupied=str(occupied), readonly=str(readonly))
    yield places
    (root / "readonly").chmod(stat.S_IRWXU)


def _stderr_lines(proc: subprocess.CompletedProcess) -> list[str]:
    return [line for line in proc.stderr.splitlines() if line.strip()]


@pytest.mark.parametrize("row, argv, fragments", CASES, ids=[case[0] for case in CASES])
def test_bad_input_gives_one_line_exit_2_and_no_output(tmp_path, ndm_cli, inputs, row, argv, fragments):
    places = dict(inputs, out=str(tmp_path / "out"))
    proc = ndm_cli(*[arg.format(**places) for arg in argv.split()])
    lines = _stderr_lines(proc)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and len(lines) == 1, proc.stderr
    assert lines[0].startswith("ndm"), lines[0]
    for fragment in fragments:
        assert fragment.format(**places) in lines[0], lines[0]
    assert not any(p.is_file() for p in tmp_path.rglob("*")), sorted(tmp_path.rglob("*"))
    assert not any(p.is_file() for p in Path(inputs["occupied"]).rglob("*"))


def test_the_table_covers_every_command():
    commands = {argv.split()[0] for _, argv, _ in CASES if argv}
    assert commands >= {"synth", "mesh", "slice", "normalise", "reconstruct", "fit", "metrics", "import-gp",
                        "import-stack"}
    assert len(CASES) >= 30


def test_slice_minimum_is_one_point_per_surface_and_plane():
    assert SLICE_PLANES == 10 + len(LAX_ANGLES_DEG)
    assert SLICE_MIN_POINTS == SLICE_PLANES * len(SURFACES)


#: (row id, arguments, the fix the WARNING line names, exit status): an input in the wrong unit is reported
#: by every command that reads one, and the command goes on (reconstruct then fails on the bad model file).
WARNING_CASES: list[tuple[str, str, str, int]] = [
    ("normalise-x1000", "normalise {cloud_x1000} --out {out}/input.npz", "divide them by 1000", 0),
    ("normalise-metres", "normalise {cloud_metres} --out {out}/input.npz", "multiply them by 1000", 0),
    ("import-gp-metres", "import-gp {gp_metres} --out {out}/p.csv", "multiply them by 1000", 0),
    ("mesh-micrometres", "mesh {mask_um} --labels " + LABELS + " --out {out}", "divide them by 1000", 0),
    ("import-stack-micrometres", "import-stack {mask_um} --labels ukbb --out {out}/p.csv", "divide them by 1000", 0),
    ("reconstruct-x1000", "reconstruct {cloud_x1000} --model {model} --out {out}", "divide them by 1000", 2),
]


@pytest.mark.parametrize("row, argv, hint, status", WARNING_CASES, ids=[case[0] for case in WARNING_CASES])
def test_input_in_the_wrong_unit_warns_and_the_command_goes_on(tmp_path, ndm_cli, inputs, row, argv, hint, status):
    places = dict(inputs, out=str(tmp_path / "out"))
    proc = ndm_cli(*[arg.format(**places) for arg in argv.split()])
    lines = _stderr_lines(proc)
    assert proc.returncode == status and "Traceback" not in proc.stderr, proc.stderr
    source = places[argv.split()[1].strip("{}")]
    assert lines[0].startswith("WARNING") and source in lines[0] and hint in lines[0], lines
    if status == 0:
        assert len(lines) == 1 and any(p.is_file() for p in (tmp_path / "out").rglob("*")), lines
    else:
        assert len(lines) == 2 and lines[1].startswith(f"ndm {argv.split()[0]}: error:"), lines


@pytest.mark.parametrize("argv", ["mesh {mask_metres} --labels " + LABELS + " --out {out}",
                                  "slice {mask_metres} --labels " + LABELS + " --out {out}/p.csv"])
def test_label_map_in_metres_stops_with_the_unit_fix(tmp_path, ndm_cli, inputs, argv):
    """Voxels 1,000 times too small: warnings (degenerate affine, not heart-sized), then one error line."""
    places = dict(inputs, out=str(tmp_path / "out"))
    proc = ndm_cli(*[arg.format(**places) for arg in argv.split()])
    lines = _stderr_lines(proc)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert all(line.startswith("WARNING") for line in lines[:-1]), lines
    assert lines[-1].startswith(f"ndm {argv.split()[0]}: error: {places['mask_metres']}") and \
        "multiply by 1000" in lines[-1], lines
    assert not (tmp_path / "out").exists() or not any(p.is_file() for p in (tmp_path / "out").rglob("*"))


def test_heart_sized_cloud_runs_without_a_word(tmp_path, ndm_cli, inputs):
    proc = ndm_cli("normalise", inputs["cloud"], "--out", str(tmp_path / "input.npz"))
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


def test_python_dash_m_gives_the_same_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ndm", "synth", "--n", "0", "--out", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        "ndm synth: error: argument --n: expected an integer >= 1, got '0'"]
