"""The synthetic HR cohort: population figures, anatomy invariants, oblique geometry and determinism."""

from __future__ import annotations

import json
from pathlib import Path

import nibabel as nib
import numpy as np
import pytest
from scipy import ndimage

from ndm.anatomy import PHASES, LabelMap
from ndm.io.nifti import load_label_map
from ndm.prepare.synthetic import (
    DEFAULT_LABELS,
    POPULATIONS,
    SPACING_MM,
    SyntheticSubject,
    assign_splits,
    generate_cohort,
    generate_subject,
    resolve_population,
    subject_ids,
    write_subject,
)

SEED = 11
N_NORMAL = 12
N_DILATED = 6


@pytest.fixture(scope="module")
def normal() -> list[SyntheticSubject]:
    return [generate_subject(i, SEED, "normal") for i in range(N_NORMAL)]


@pytest.fixture(scope="module")
def dilated() -> list[SyntheticSubject]:
    return [generate_subject(i, SEED, "dilated") for i in range(N_DILATED)]


def _mean(subjects: list[SyntheticSubject], key: str, phase: str | None = None) -> float:
    return float(np.mean([s.truth["phases"][phase][key] if phase else s.truth[key] for s in subjects]))


def _touches(mask: np.ndarray, other: np.ndarray) -> bool:
    """Whether ``mask`` has a face neighbour in ``other``."""
    return bool(np.any(ndimage.binary_dilation(mask) & other))


def test_normal_population_hits_its_targets(normal: list[SyntheticSubject]) -> None:
    spec = POPULATIONS["normal"]
    checks = {
        "lv_edv_ml": _mean(normal, "lv_blood_pool_ml", "ED"),
        "lv_myo_ml": _mean(normal, "lv_myocardium_ml", "ED"),
        "rv_edv_ml": _mean(normal, "rv_blood_pool_ml", "ED"),
        "lvef_pct": _mean(normal, "lvef_pct"),
        "rvef_pct": _mean(normal, "rvef_pct"),
    }
    for key, measured in checks.items():
        target = spec[key]
        assert abs(measured - target["mean"]) < target["sd"], (key, measured, target)
    assert 80.0 <= _mean(normal, "apex_base_length_mm", "ED") <= 95.0
    assert 6.5 <= _mean(normal, "wall_thickness_mm", "ED") <= 10.0
    assert 30.0 <= _mean(normal, "wall_thickening_pct") <= 50.0


def test_es_is_the_same_subject_contracted(normal: list[SyntheticSubject]) -> None:
    for s in normal:
        ed, es = s.truth["phases"]["ED"], s.truth["phases"]["ES"]
        np.testing.assert_array_equal(s.affines["ED"], s.affines["ES"])
        assert s.labels["ED"].shape == s.labels["ES"].shape
        assert es["lv_blood_pool_ml"] < ed["lv_blood_pool_ml"] and es["rv_blood_pool_ml"] < ed["rv_blood_pool_ml"]
        assert 0.9 < es["lv_myocardium_ml"] / ed["lv_myocardium_ml"] < 1.1
        shortening = 1.0 - es["apex_base_length_mm"] / ed["apex_base_length_mm"]
        assert 0.08 < shortening < 0.22, (s.subject, shortening)
        assert es["wall_thickness_mm"] > ed["wall_thickness_mm"]


def test_volumes_in_truth_are_voxel_counts(normal: list[SyntheticSubject]) -> None:
    voxel_ml = float(np.prod(SPACING_MM)) / 1000.0
    s = normal[0]
    for phase in PHASES:
        for name, value in DEFAULT_LABELS.as_dict().items():
            counted = np.count_nonzero(s.labels[phase] == value) * voxel_ml
            assert s.truth["phases"][phase][f"{name}_ml"] == pytest.approx(counted, abs=1e-5)
    json.dumps(s.truth)  # JSON-able as it stands


def test_each_structure_is_one_component_with_the_right_neighbours(
        normal: list[SyntheticSubject], dilated: list[SyntheticSubject]) -> None:
    lab = DEFAULT_LABELS
    for s in normal + dilated:
        for phase in PHASES:
            data = s.labels[phase]
            assert data.dtype == np.int16
            assert set(np.unique(data).tolist()) == {0, *lab.as_dict().values()}
            for value in lab.as_dict().values():
                assert ndimage.label(data == value)[1] == 1, (s.subject, phase, value)
            blood, myo, rv, bg = (data == lab.lv_blood_pool, data == lab.lv_myocardium,
                                  data == lab.rv_blood_pool, data == 0)
            assert _touches(blood, bg), "the LV blood pool must open to background at the base"
            assert _touches(rv, myo), "the RV blood must border the LV myocardium at the septum"
            assert _touches(rv, bg), "the RV free wall is unlabelled: RV blood borders background"
            assert not _touches(rv, blood)
        # the grid is just big enough: about 10 mm of background on every side of the heart (ED or ES)
        heart = (s.labels["ED"] > 0) | (s.labels["ES"] > 0)
        for axis, step in enumerate(SPACING_MM):
            occupied = np.flatnonzero(np.any(heart, axis=tuple(a for a in range(3) if a != axis)))
            margins = np.array([occupied[0], heart.shape[axis] - 1 - occupied[-1]]) * step
            assert np.all((margins >= 7.0) & (margins <= 10.0 + 2.0 * step + 1.0)), (s.subject, axis, margins)


def test_affine_is_oblique_with_exact_hr_spacing(normal: list[SyntheticSubject], tmp_path: Path) -> None:
    for s in normal:
        rotation_scale = s.affines["ED"][:3, :3]
        np.testing.assert_allclose(np.linalg.norm(rotation_scale, axis=0), SPACING_MM, atol=1e-12)
        axis_vox = (rotation_scale / np.asarray(SPACING_MM)).T @ np.asarray(s.truth["long_axis_world"])
        angles = np.degrees(np.arccos(np.clip(np.abs(axis_vox), 0.0, 1.0)))
        assert np.all(angles > 15.0), (s.subject, angles)
        assert np.count_nonzero(np.abs(rotation_scale) > 1e-3) > 3  # not a diagonal (axis-aligned) affine
    paths = write_subject(normal[0], tmp_path)
    img = nib.load(str(paths["ED"]))
    assert tuple(float(z) for z in img.header.get_zooms()) == SPACING_MM
    loaded = load_label_map(paths["ED"])
    np.testing.assert_array_equal(loaded.data, normal[0].labels["ED"])
    np.testing.assert_allclose(loaded.affine, normal[0].affines["ED"], atol=1e-4)


def test_subjects_differ_in_place_orientation_and_size(normal: list[SyntheticSubject]) -> None:
    assert len({round(s.truth["phases"]["ED"]["lv_blood_pool_ml"], 3) for s in normal}) == len(normal)
    assert len({s.labels["ED"].shape for s in normal}) > 1
    axes = np.array([s.truth["long_axis_world"] for s in normal])
    origins = np.array([s.affines["ED"][:3, 3] for s in normal])
    assert np.min(np.abs(axes @ axes.T)[np.triu_indices(len(normal), 1)]) < 0.9
    assert np.ptp(origins, axis=0).min() > 20.0


def test_same_seed_gives_byte_identical_files_and_subjects_differ(tmp_path: Path) -> None:
    sheet = generate_cohort(tmp_path / "cohort", n=2, seed=5)
    alone = write_subject(generate_subject(1, 5), tmp_path / "alone")
    again = write_subject(generate_subject(1, 5), tmp_path / "again")
    for phase in PHASES:
        data = alone[phase].read_bytes()
        assert data == again[phase].read_bytes()
        assert data == (tmp_path / "cohort" / "masks" / f"sub-001_{phase}.nii.gz").read_bytes()
        assert data != (tmp_path / "cohort" / "masks" / f"sub-000_{phase}.nii.gz").read_bytes()
    assert (tmp_path / "alone/truth/sub-001.json").read_bytes() == (tmp_path / "cohort/truth/sub-001.json").read_bytes()

    lines = sheet.read_text().splitlines()
    assert lines[0].split("\t") == ["subject", "phase", "mask", "split"]
    rows = [line.split("\t") for line in lines[1:]]
    assert [(r[0], r[1]) for r in rows] == [(sid, p) for sid in ("sub-000", "sub-001") for p in PHASES]
    for row in rows:
        assert not Path(row[2]).is_absolute() and (sheet.parent / row[2]).is_file()


def test_dilated_population_is_larger_weaker_and_rounder(normal: list[SyntheticSubject],
                                                         dilated: list[SyntheticSubject]) -> None:
    assert _mean(dilated, "lv_blood_pool_ml", "ED") > _mean(normal, "lv_blood_pool_ml", "ED") + 40.0
    assert _mean(dilated, "lvef_pct") < _mean(normal, "lvef_pct") - 15.0
    assert _mean(dilated, "rvef_pct") < _mean(normal, "rvef_pct")
    assert _mean(dilated, "wall_thickness_mm", "ED") < _mean(normal, "wall_thickness_mm", "ED")
    assert _mean(dilated, "sphericity_index", "ED") > _mean(normal, "sphericity_index", "ED")
    spec = POPULATIONS["dilated"]
    for key, measured in (("lv_edv_ml", _mean(dilated, "lv_blood_pool_ml", "ED")), ("lvef_pct", _mean(dilated, "lvef_pct"))):
        assert abs(measured - spec[key]["mean"]) < spec[key]["sd"], (key, measured)


def test_label_numbers_come_from_the_label_map(normal: list[SyntheticSubject]) -> None:
    labels = LabelMap(lv_blood_pool=5, lv_myocardium=7, rv_blood_pool=2)
    custom = generate_subject(3, SEED, labels=labels)
    default = normal[3]
    for phase in PHASES:
        remapped = np.zeros_like(default.labels[phase])
        for name, value in DEFAULT_LABELS.as_dict().items():
            remapped[default.labels[phase] == value] = getattr(labels, name)
        np.testing.assert_array_equal(custom.labels[phase], remapped)


def test_population_overrides() -> None:
    name, spec = resolve_population("normal", {"lv_edv_ml": {"mean": 200.0}, "lvef_pct": 50, "size_correlation": 0.0})
    assert name == "normal" and spec["lv_edv_ml"] == {"mean": 200.0, "sd": 30.0}
    assert spec["lvef_pct"]["mean"] == 50.0 and spec["size_correlation"] == 0.0
    assert POPULATIONS["normal"]["lv_edv_ml"]["mean"] == 145.0  # presets are not modified
    name, spec = resolve_population({"base": "dilated", "name": "mild", "lvef_pct": {"mean": 45.0}})
    assert name == "mild" and spec["lv_edv_ml"] == POPULATIONS["dilated"]["lv_edv_ml"] and spec["lvef_pct"]["mean"] == 45.0
    for bad in ({"lv_edv": 1.0}, {"lv_edv_ml": {"median": 1.0}}, {"size_correlation": {"mean": 1.0}}):
        with pytest.raises(ValueError):
            resolve_population("normal", bad)
    with pytest.raises(ValueError, match="unknown population"):
        resolve_population("athletic")


def test_subject_ids_and_splits() -> None:
    assert subject_ids(3) == ["sub-000", "sub-001", "sub-002"]
    assert subject_ids(1000)[-1] == "sub-999"
    assert subject_ids(1001)[0] == "sub-0000" and subject_ids(1001)[-1] == "sub-1000"
    fractions = {"train": 0.6, "val": 0.2, "test": 0.2}
    splits = assign_splits(10, fractions, seed=3)
    assert list(splits) == subject_ids(10)
    assert sorted(splits.values()).count("train") == 6 and list(splits.values()).count("test") == 2
    assert splits == assign_splits(10, fractions, seed=3) and splits != assign_splits(10, fractions, seed=4)
    small = assign_splits(4, {"train": 0.8, "val": 0.1, "test": 0.1}, seed=0)
    assert sorted(small.values()) == ["test", "train", "train", "val"]
    assert list(assign_splits(1, fractions, seed=0).values()) == ["train"]
    assert "val" not in assign_splits(5, {"train": 0.8, "val": 0.0, "test": 0.2}, seed=0).values()
    with pytest.raises(ValueError):
        assign_splits(5, {"train": 0.7, "test": 0.2}, seed=0)
