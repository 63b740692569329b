"""The `ndm` command on good input, its start-up cost, and how it reports OS errors.

Bad input, row by row for every sub-command, is in ``test_cli_bad_inputs.py``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
import pyvista as pv

from analytic import analytic_heart
from ndm.cli import _user_path
from ndm.io.nifti import save_label_map
from ndm.prepare.slicing import slice_subject


def test_metrics_command_prints_one_json_object(tmp_path, ndm_cli):
    pv.Icosphere(radius=30.0, nsub=4).save(tmp_path / "a.vtp")
    pv.Icosphere(radius=32.0, nsub=4).save(tmp_path / "b.vtp")
    proc = ndm_cli("metrics", str(tmp_path / "a.vtp"), str(tmp_path / "b.vtp"), "--points", "1000")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert {"cd_mm", "emd_mm", "p2f_mm", "nc", "enf", "si", "hd95_mm"} <= set(result)
    assert abs(result["p2f_mm"] - 2.0) < 0.05 and result["si"] == 0.0


def test_help_imports_none_of_the_heavy_stages():
    """The reason the command functions import lazily: ``ndm --help`` stays at ~0.05 s instead of ~2.5 s."""
    code = ("import sys\nfrom ndm.cli import build_parser\nbuild_parser().format_help()\n"
            "print(sorted(m for m in ('torch', 'pyvista', 'scipy', 'skimage', 'pandas') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "[]", proc.stdout + proc.stderr


def test_help_exits_0(ndm_cli):
    proc = ndm_cli("slice", "--help")
    assert proc.returncode == 0 and "--points" in proc.stdout and proc.stderr == ""


def test_os_errors_are_the_users_only_on_the_users_paths(tmp_path):
    data = tmp_path / "data"
    args = argparse.Namespace(command="slice", mask=data / "m.nii.gz", out=data / "p.csv", planes=None, seed=0)
    replace = IsADirectoryError(21, "Is a directory", str(data / ".p.planes.json.x1.tmp.json"), None,
                                str(data / "p.planes.json"))
    inside = PermissionError(13, "Permission denied", str(data / "m.nii.gz" / "x"))
    above = NotADirectoryError(20, "Not a directory", str(tmp_path))
    elsewhere = PermissionError(13, "Permission denied", "/usr/lib/python3/site.py")
    unrelated_sibling = PermissionError(13, "Permission denied", str(data / "notes.txt"))
    no_name = OSError(28, "No space left on device")
    assert _user_path(replace, args) == data / "p.csv"  # not the mask beside it
    assert _user_path(inside, args) == data / "m.nii.gz"
    assert _user_path(above, args) == data / "m.nii.gz"
    for err in (elsewhere, unrelated_sibling, no_name):
        assert _user_path(err, args) is None



def test_fit_round_trips_an_analytic_heart(tmp_path, ndm_cli):
    """`ndm fit` on the contours of analytic ellipsoids: the fitted LV surfaces lie on the ellipsoids, and the
    folder holds what `ndm reconstruct` writes, with `--format obj` the same meshes as OBJ beside the VTP."""
    heart = analytic_heart()
    mask = tmp_path / "heart.nii.gz"
    save_label_map(mask, heart.volume.data, heart.volume.affine)
    slice_subject(mask, heart.labels, tmp_path / "p.csv", tmp_path / "p.planes.json", n_points=1200, seed=0)
    proc = ndm_cli("fit", str(tmp_path / "p.csv"), "--planes", str(tmp_path / "p.planes.json"),
                   "--out", str(tmp_path / "fit"), "--steps", "30", "--resolution", "20x40", "--format", "obj")
    assert proc.returncode == 0, proc.stderr
    assert {p.name for p in (tmp_path / "fit").iterdir()} >= {"lv_endo.vtp", "lv_epi.vtp", "rv.vtp", "combined.vtp",
                                                              "params.csv", "frame.json"}
    for surface in ("lv_endo", "lv_epi"):
        vertices = np.asarray(pv.read(tmp_path / "fit" / f"{surface}.vtp").points)
        assert np.median(heart.distance(surface, vertices)) < 1.5, surface
    for stem in ("lv_endo", "lv_epi", "rv", "combined"):
        vtp, obj = pv.read(tmp_path / "fit" / f"{stem}.vtp"), pv.read(tmp_path / "fit" / f"{stem}.obj")
        assert np.allclose(obj.points, vtp.points, atol=1e-4) and obj.n_cells == vtp.n_cells, stem
    assert f"(and {tmp_path / 'fit' / 'lv_endo.obj'})" in proc.stdout
