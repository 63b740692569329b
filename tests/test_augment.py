"""Acquisition augmentation: each epoch a new, seeded acquisition of every training subject."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from ndm.anatomy import SURFACES
from ndm.geometry import point_to_mesh_mm
from ndm.io.mesh import triangles
from ndm.prepare.acquisition import acquisition_seed, draw_acquisition
from ndm.prepare.normalise import estimate_frame
from ndm.prepare.pipeline import PreparedPaths, prepare_subject, slicing_protocol
from ndm.prepare.synthetic import DEFAULT_LABELS, generate_subject, write_subject
from ndm.train.augment import AugmentSource, augmented_inputs, drawn_cloud, epoch_inputs
from ndm.train.config import AugmentSettings, StageSpec, TrainingConfig
from ndm.train.loop import train_stage
from tiny import TRAIN_TINY, random_inputs

PAPER_SLICING = {"n_points": 600, "n_sax": 10, "lax_angles_deg": {"lax4ch": 0.0, "lax2ch": 60.0, "lax3ch": 120.0}}


@pytest.fixture(scope="module")
def mask(tmp_path_factory) -> Path:
    """One synthetic subject's ED mask."""
    work = tmp_path_factory.mktemp("augment")
    write_subject(generate_subject(0, 0), work)
    return work / "masks" / "sub-000_ED.nii.gz"


@pytest.fixture(scope="module")
def source(mask) -> AugmentSource:
    """The subject prepared with the paper protocol (meshes, planes with heart axes, model inputs, frame)."""
    work = mask.parent.parent / "prepared"
    out = PreparedPaths.in_folder(work)
    prepare_subject(mask, DEFAULT_LABELS, out, PAPER_SLICING, {"n_gt_points": 1000}, 0)
    return AugmentSource.load("sub-000", "ED", out.gt_dir, out.planes_json, out.inputs_npz, out.frame_json)


def test_epochs_differ_and_the_same_seed_repeats(source):
    settings = AugmentSettings(n_points=600)
    first, again, other = (augmented_inputs(source, settings, seed=0, epoch=e) for e in (0, 0, 1))
    assert np.array_equal(first.points, again.points) and np.array_equal(first.surface, again.surface)
    assert first.points.shape != other.points.shape or not np.allclose(first.points, other.points)
    other_seed = augmented_inputs(source, settings, seed=1, epoch=0)
    assert first.points.shape != other_seed.points.shape or not np.allclose(first.points, other_seed.points)
    assert [len(x.points) for x in epoch_inputs([source, source], settings, 0, 3)] == [len(augmented_inputs(
        source, settings, 0, 3).points)] * 2


def test_cloud_lies_on_the_surfaces_and_targets_share_its_frame(source):
    """Without shifts and noise every contour point lies on its ground-truth surface (to within the pixel
    resampling of the contour); the targets are the same world samples in each epoch's frame."""
    settings = AugmentSettings(protocol={"name": "clinical", "shift_sd_mm": 0.0, "noise_px": 0.0}, n_points=600)
    cloud, sax_normal = drawn_cloud(source, settings, seed=0, epoch=2)
    for surface in SURFACES:
        points = cloud.loc[cloud["surface"] == surface, ["x", "y", "z"]].to_numpy(float)
        assert len(points) > 0, surface
        assert point_to_mesh_mm(points, *triangles(source.meshes[surface])).max() < 0.2, surface
    tilt = draw_acquisition(settings.acquisition, source.axes, acquisition_seed(0, "sub-000", "ED", 2)).sax_tilt_deg
    assert np.hypot(*tilt) > 1.0
    assert np.degrees(np.arccos(sax_normal @ source.axes.long_axis)) == pytest.approx(np.hypot(*tilt)), \
        "the frame takes the tilted stack's normal, as a real scan gives it, not the LV's own axis"
    inputs = augmented_inputs(source, settings, seed=0, epoch=2)
    frame = estimate_frame(cloud, long_axis=sax_normal)
    np.testing.assert_allclose(inputs.points, frame.to_model(cloud[["x", "y", "z"]].to_numpy(float)), atol=1e-6)
    for surface in SURFACES:
        np.testing.assert_allclose(inputs.targets[surface], frame.to_model(source.targets_mm[surface]), atol=1e-6)
    assert inputs.scale_per_mm == pytest.approx(frame.scale)


def test_settings_parse_and_reject_unknown_keys():
    assert AugmentSettings.from_dict(None) is None and AugmentSettings.from_dict({}) is None
    assert AugmentSettings.from_dict({"protocol": {"name": "clinical"}}).acquisition.name == "clinical"
    with pytest.raises(ValueError, match=r"training\.augment\.seeds"):
        AugmentSettings.from_dict({"seeds": 3})
    with pytest.raises(ValueError, match="training.augment.protocol"):
        AugmentSettings.from_dict({"protocol": {"name": "clinical", "shifts": 2}})


def test_slicing_protocol_of_the_config():
    assert slicing_protocol(PAPER_SLICING) is None  # the fixed planes, as before
    assert slicing_protocol({**PAPER_SLICING, "protocol": "clinical"}).name == "clinical"
    drawn = slicing_protocol({**PAPER_SLICING, "acquisition": {"shift_sd_mm": 2.0}})
    assert drawn.name == "paper" and drawn.shift_sd_mm == 2.0
    with pytest.raises(ValueError, match=r"slicing\.acquisition\.shifts"):
        slicing_protocol({**PAPER_SLICING, "protocol": "clinical", "acquisition": {"shifts": 1}})


def test_clinical_preparation_draws_per_subject_phase(tmp_path, mask):
    """Two subject names, same mask and seed: different drawn acquisitions, each recorded in its planes JSON."""
    work = tmp_path
    drawn = []
    for subject in ("a", "b"):
        out = PreparedPaths.in_folder(work / subject)
        prepare_subject(mask, DEFAULT_LABELS, out, {**PAPER_SLICING, "protocol": "clinical"}, {"n_gt_points": 200},
                        0, (subject, "ED"))
        drawn.append(json.loads(out.planes_json.read_text())["acquisition"])
    assert drawn[0]["protocol"]["name"] == "clinical" and drawn[0] != drawn[1]


def test_a_stage_trains_each_epoch_on_that_epochs_draw(tmp_path):
    """train_stage asks the augmentation for 1000 k + e (stage k, epoch e) and trains on what it returns."""
    rng = np.random.default_rng(0)
    train = [random_inputs(rng, r) for r in (0.3, 0.35, 0.4, 0.45)]
    shifted = [dataclasses.replace(x, points=x.points + 0.05) for x in train]
    asked: list[int] = []

    def augment(epoch: int):
        asked.append(epoch)
        return shifted

    training = TrainingConfig.from_dict({"stages": [{"name": "centre", "epochs": 1}, {"name": "scale", "epochs": 3}],
                                         "n_targets": 40, "resolution": [6, 8]})
    train_stage(StageSpec("scale", 3), training, train, train[:2], tmp_path / "1.pt", tmp_path / "1.csv",
                model_config=TRAIN_TINY, augment=augment)
    assert asked == [1001, 1002, 1003]
