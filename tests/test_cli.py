"""The `ndm` command on bad input: one line naming the file, a non-zero exit, no partial output."""

from __future__ import annotations

import nibabel as nib
import numpy as np
import pytest

from ndm.io.nifti import save_label_map

LABELS = "lv_blood_pool=1,lv_myocardium=2,rv_blood_pool=3"


def _good_labels() -> np.ndarray:
    data = np.zeros((30, 30, 20), np.int16)
    data[8:22, 8:22, 4:16] = 2
    data[11:19, 11:19, 4:16] = 1
    data[22:27, 8:22, 6:14] = 3
    return data


def _make(case: str, path):
    affine = np.diag([1.25, 1.25, 2.0, 1.0])
    if case == "not_nifti":
        path.write_text("this is not an image\n")
    elif case == "truncated":
        noisy = _good_labels()
        noisy[0:4] = np.random.default_rng(1).integers(0, 3, noisy[0:4].shape)
        save_label_map(path, noisy, affine)
        path.write_bytes(path.read_bytes()[:-300])
    elif case == "two_d":
        nib.save(nib.Nifti1Image(np.ones((30, 30), np.int16), affine), path)
    elif case == "empty":
        save_label_map(path, np.zeros((30, 30, 20), np.int16), affine)
    elif case in ("missing_label", "wrong_labels"):
        data = _good_labels()
        if case == "missing_label":
            data[data == 3] = 0
        else:
            data = np.where(data > 0, data + 4, 0).astype(np.int16)
        save_label_map(path, data, affine)


CASES = {
    "not_nifti": "not a readable NIfTI",
    "truncated": "truncated or corrupt",
    "two_d": "3-D",
    "empty": "empty",
    "missing_label": "rv_blood_pool",
    "wrong_labels": "lv_blood_pool",
}


@pytest.mark.parametrize("command", ["mesh", "slice"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_mask_gives_one_clear_line_and_no_output(tmp_path, ndm_cli, case, command):
    mask = tmp_path / f"{case}.nii.gz"
    _make(case, mask)
    out = tmp_path / "out"
    target = out / "points.csv" if command == "slice" else out
    proc = ndm_cli(command, str(mask), "--labels", LABELS, "--out", str(target))
    assert proc.returncode != 0
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert str(mask) in lines[0] and CASES[case] in lines[0]
    assert not out.exists() or not any(p.is_file() for p in out.rglob("*"))


def test_bad_label_argument_is_rejected(tmp_path, ndm_cli):
    proc = ndm_cli("mesh", str(tmp_path / "x.nii.gz"), "--labels", "lv_blood_pool=1", "--out", str(tmp_path))
    assert proc.returncode != 0 and "lv_myocardium" in proc.stderr


def test_metrics_command_prints_one_json_object(tmp_path, ndm_cli):
    import json

    import pyvista as pv

    pv.Icosphere(radius=30.0, nsub=4).save(tmp_path / "a.vtp")
    pv.Icosphere(radius=32.0, nsub=4).save(tmp_path / "b.vtp")
    proc = ndm_cli("metrics", str(tmp_path / "a.vtp"), str(tmp_path / "b.vtp"), "--points", "1000")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert set(result) == {"cd_mm", "emd_mm", "p2f_mm", "nc", "enf", "si", "hd95_mm"}
    assert abs(result["p2f_mm"] - 2.0) < 0.05 and result["si"] == 0.0
