"""Known-bad inputs for the input QC: one good synthetic subject and one subject per kind of broken file.

``mask_cohort(folder)`` writes a sheet cohort of label maps (labels 1/2/3); ``contour_cohort(folder, gp_dir)``
a contour cohort from a real guide-point frame. Each returns the sheet path and, per subject, the expected
QC status and a fragment of the reason.
"""

from __future__ import annotations

from pathlib import Path

import nibabel as nib
import numpy as np
import pandas as pd

from ndm.anatomy import PHASES, LabelMap
from ndm.io.nifti import save_label_map
from ndm.prepare.synthetic import generate_subject

LABELS = LabelMap(lv_blood_pool=1, lv_myocardium=2, rv_blood_pool=3)
GOOD = "good01"


def _save_raw(path: Path, data: np.ndarray, affine: np.ndarray, sform_rows: float | None = None) -> None:
    """Write a NIfTI with nibabel directly (headers the project's writer would never produce): with
    ``sform_rows`` the sform (code 1, qform code 0) is filled with that value, the pixel spacing kept."""
    data = np.asarray(data, np.int16)
    if sform_rows is None:
        nib.save(nib.Nifti1Image(data, affine), str(path))
        return
    header = nib.Nifti1Header()
    header.set_data_dtype(np.int16)
    header.set_data_shape(data.shape)
    header.set_zooms(tuple(np.linalg.norm(affine[:3, :3], axis=0)))
    header["sform_code"], header["qform_code"] = 1, 0
    for row in ("srow_x", "srow_y", "srow_z"):
        header[row] = [sform_rows] * 4
    nib.save(nib.Nifti1Image(data, None, header=header), str(path))


def _two_lv_pieces(data: np.ndarray) -> np.ndarray:
    """The LV blood pool cut in two by a slab of background across its long extent."""
    out = data.copy()
    ii, jj, kk = np.nonzero(out == LABELS.lv_blood_pool)
    axis = int(np.argmax([np.ptp(ii), np.ptp(jj), np.ptp(kk)]))
    coords = (ii, jj, kk)[axis]
    middle = int(np.median(coords))
    index = [slice(None)] * 3
    index[axis] = slice(middle - 2, middle + 3)
    slab = out[tuple(index)]
    slab[slab == LABELS.lv_blood_pool] = 0
    slab[slab == LABELS.lv_myocardium] = 0
    return out


def mask_cohort(folder: Path) -> tuple[Path, dict[str, tuple[str, str]]]:
    """A sheet with one good subject and ten bad ones (both phases each); returns (sheet, expected)."""
    folder.mkdir(parents=True, exist_ok=True)
    subject = generate_subject(0, 0, "normal", LABELS, subject_id=GOOD)
    good = {phase: (subject.labels[phase], subject.affines[phase]) for phase in PHASES}
    expected = {GOOD: ("ok", "")}
    rows = []

    def add(name: str, status: str, reason: str, write) -> None:
        expected[name] = (status, reason)
        for phase in PHASES:
            path = folder / f"{name}_{phase}.nii.gz"
            write(path, *good[phase])
            rows.append({"subject": name, "phase": phase, "mask": path.name})

    add(GOOD, "ok", "", lambda p, d, a: save_label_map(p, d, a))
    add("notnifti", "rejected", "not a readable NIfTI", lambda p, d, a: p.write_text("subject\tphase\nx\tED\n"))

    def truncated(p, d, a):
        save_label_map(p, d, a)
        p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    add("truncated", "rejected", "truncated or corrupt", truncated)
    add("twod", "rejected", "expected a 3-D label map", lambda p, d, a: _save_raw(p, d[:, :, d.shape[2] // 2], a))
    add("empty", "rejected", "mask is empty", lambda p, d, a: save_label_map(p, np.zeros_like(d), a))
    add("norv", "rejected", "label(s) absent: rv_blood_pool = 3",
        lambda p, d, a: save_label_map(p, np.where(d == 3, 0, d), a))
    add("wronglabels", "rejected", "wrong label numbers",
        lambda p, d, a: save_label_map(p, np.select([d == 1, d == 2, d == 3], [10, 20, 30], 0), a))
    add("nanaffine", "warning", "affine holds NaN", lambda p, d, a: _save_raw(p, d, a, sform_rows=np.nan))
    add("zeroaffine", "warning", "affine is singular", lambda p, d, a: _save_raw(p, d, a, sform_rows=0.0))
    add("twolv", "rejected", "lv_blood_pool in 2 disconnected pieces",
        lambda p, d, a: save_label_map(p, _two_lv_pieces(d), a))

    def absurd_spacing(p, d, a):
        scaled = a.copy()
        scaled[:3, :3] *= 40.0
        save_label_map(p, d, scaled)
    add("hugespacing", "rejected", "voxel spacing", absurd_spacing)
    sheet = folder / "sheet.tsv"
    pd.DataFrame(rows).assign(split="test").to_csv(sheet, sep="\t", index=False)
    return sheet, expected


def contour_cohort(folder: Path, gp_dir: Path, frame: str = "000") -> tuple[Path, dict[str, tuple[str, str]]]:
    """A contour sheet: the real frame as the good subject, and a missing column, NaN coordinates and an
    empty surface (RV points removed) as bad ones (one phase, ED, each)."""
    folder.mkdir(parents=True, exist_ok=True)
    source = pd.read_csv(gp_dir / f"GPFile_{frame}.txt", sep="\t")
    slices = gp_dir / "SliceInfoFile.txt"
    variants = {
        "gpgood": ("ok", "", source),
        "gpnocolumn": ("rejected", "missing column(s) frameID", source.drop(columns=["frameID"])),
        "gpnan": ("rejected", "NaN coordinates", source.assign(x=np.where(np.arange(len(source)) % 7 == 0, np.nan,
                                                                         source["x"]))),
        "gpnorv": ("rejected", "rv has 0 point(s)",
                   source[~source["contour type"].str.contains("RV_FREEWALL|RV_SEPTUM")]),
    }
    rows = []
    for name, (_, _, table) in variants.items():
        path = folder / f"{name}.txt"
        table.to_csv(path, sep="\t", index=False)
        rows.append({"subject": name, "phase": "ED", "gp": path.name, "slices": str(slices), "split": "test"})
    sheet = folder / "contours.tsv"
    pd.DataFrame(rows).to_csv(sheet, sep="\t", index=False)
    return sheet, {name: (status, reason) for name, (status, reason, _) in variants.items()}


def assert_qc_outcome(workdir: Path, cohort: str, expected: dict[str, tuple[str, str]], prepared: set[str]) -> None:
    """After a run in ``workdir``: ``results/{cohort}/qc.csv`` gives every subject of ``expected`` its status and
    a reason containing the expected fragment, and exactly the subjects whose status is in ``prepared`` have a
    prepared ED cloud."""
    qc = pd.read_csv(workdir / f"results/{cohort}/qc.csv").fillna("")
    assert set(qc["subject"]) == set(expected)
    for row in qc.itertuples():
        status, reason = expected[row.subject]
        assert row.status == status and reason in row.reason, (row.subject, row.reason)
    for subject, (status, _) in expected.items():
        assert (workdir / f"results/{cohort}/points/{subject}/ED/points.csv").exists() == (status in prepared), subject
