"""Global alignment of labelled surfaces to points: exact maps from correspondences, known maps recovered by ICP on
an ellipsoid and a sphere, the affine's guards, and the forward output aligned without changing its topology."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
import torch
import yaml
from scipy.spatial import cKDTree

from ndm.anatomy import SURFACES
from ndm.geometry.alignment import MAX_ANISOTROPY, align_to_points, check_alignment, fit_transform
from ndm.reconstruct import reconstruct_cloud, write_reconstruction
from ndm.refine import RefineSettings
from ndm.train.checkpoint import Checkpoint
from ndm.workflow.config import WorkflowConfig
from test_ensemble import cloud_frame
from tiny import tiny_model


def rotation(axis: np.ndarray, degrees: float) -> np.ndarray:
    """(3, 3) rotation about ``axis`` by ``degrees`` (Rodrigues)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    a = np.radians(degrees)
    return np.eye(3) + np.sin(a) * cross + (1 - np.cos(a)) * cross @ cross


RNG = np.random.default_rng(3)
SOURCE = RNG.normal(size=(200, 3)) * [30.0, 20.0, 40.0]


@pytest.mark.parametrize("kind, matrix", [
    ("rigid", rotation([1, 2, 3], 17)),
    ("similarity", 1.2 * rotation([0, 1, 0], -40)),
    ("affine", np.array([[1.1, 0.05, 0.0], [0.0, 0.95, 0.1], [0.02, 0.0, 1.05]])),
])
def test_fit_transform_recovers_an_exact_map(kind, matrix):
    offset = np.array([5.0, -3.0, 12.0])
    found, found_offset = fit_transform(SOURCE, SOURCE @ matrix.T + offset, kind)
    np.testing.assert_allclose(found, matrix, atol=1e-9)
    np.testing.assert_allclose(found_offset, offset, atol=1e-7)


def test_rigid_fit_of_a_scaled_cloud_has_no_scale_and_similarity_finds_it():
    target = 1.5 * SOURCE
    rigid, _ = fit_transform(SOURCE, target, "rigid")
    similarity, _ = fit_transform(SOURCE, target, "similarity")
    np.testing.assert_allclose(rigid, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(similarity, 1.5 * np.eye(3), atol=1e-9)


def test_a_mirror_is_never_returned():
    mirror = np.diag([-1.0, 1.0, 1.0])
    for kind in ("rigid", "similarity", "affine"):
        matrix, _ = fit_transform(SOURCE, SOURCE @ mirror.T, kind)
        assert np.linalg.det(matrix) > 0, kind


def test_an_affine_stretched_past_the_bound_falls_back_to_the_similarity():
    stretch = np.diag([MAX_ANISOTROPY ** 2 * 1.1, 1.0, 1.0])
    affine, offset = fit_transform(SOURCE, SOURCE @ stretch.T, "affine")
    similarity, similarity_offset = fit_transform(SOURCE, SOURCE @ stretch.T, "similarity")
    np.testing.assert_allclose(affine, similarity)
    np.testing.assert_allclose(offset, similarity_offset)
    singular = np.linalg.svd(affine, compute_uv=False)
    assert singular.max() == pytest.approx(singular.min())
    within = np.diag([1.2, 1.0, 1.0])
    np.testing.assert_allclose(fit_transform(SOURCE, SOURCE @ within.T, "affine")[0], within, atol=1e-9)


def test_unknown_alignment_is_refused():
    assert check_alignment("affine") == "affine"
    with pytest.raises(ValueError, match="rigid, similarity, affine"):
        check_alignment("projective")


def surfaces() -> dict[str, np.ndarray]:
    """Two labelled surfaces, dense vertices: a lumpy ellipsoid (radii 40, 30, 50 mm times 1 + 0.15 sin(2 theta)
    cos(3 phi), so that no affine map carries it onto itself) and a sphere (radius 15 mm) beside it."""
    sphere = pv.Sphere(radius=1, theta_resolution=90, phi_resolution=90).points
    theta, phi = np.arctan2(sphere[:, 1], sphere[:, 0]), np.arccos(np.clip(sphere[:, 2], -1, 1))
    lumpy = sphere * (1 + 0.15 * np.sin(2 * theta) * np.cos(3 * phi))[:, None] * [40.0, 30.0, 50.0]
    small = pv.Sphere(radius=15, center=(60, 0, 0), theta_resolution=60, phi_resolution=60).points
    return {"a": np.asarray(lumpy, float), "b": np.asarray(small, float)}


@pytest.mark.parametrize("kind, matrix", [
    ("rigid", rotation([0.3, 1, 0.2], 6)),
    ("similarity", 1.06 * rotation([1, 0, 1], -5)),
    ("affine", np.diag([1.05, 0.97, 1.08]) @ rotation([0, 0, 1], 2)),
])
def test_icp_recovers_a_known_map_from_sparse_points_of_each_surface(kind, matrix):
    offset = np.array([2.0, -1.5, 3.0])
    vertices = surfaces()
    rng = np.random.default_rng(0)
    points = {s: v[rng.choice(len(v), 300, replace=False)] @ matrix.T + offset for s, v in vertices.items()}
    found, found_offset = align_to_points(vertices, points, kind, iterations=60)
    probe = vertices["a"][::50]
    error = np.linalg.norm(probe @ found.T + found_offset - (probe @ matrix.T + offset), axis=1)
    assert error.max() < 0.01  # mm: the points are mapped vertices, so the exact map is a fixed point


def test_icp_without_points_or_with_none_is_the_identity():
    vertices = surfaces()
    for matrix, offset in (align_to_points(vertices, {}, "affine"),
                           align_to_points(vertices, {"a": vertices["a"] + 5.0}, "none")):
        np.testing.assert_array_equal(matrix, np.eye(3))
        np.testing.assert_array_equal(offset, np.zeros(3))


def test_a_surface_without_points_follows_the_others():
    vertices = surfaces()
    shift = np.array([0.0, 2.0, 0.0])
    matrix, offset = align_to_points(vertices, {"a": vertices["a"][::7] + shift, "b": np.empty((0, 3))}, "rigid")
    np.testing.assert_allclose(vertices["b"] @ matrix.T + offset, vertices["b"] + shift, atol=1e-6)


def test_the_reconstruction_is_its_unaligned_self_carried_by_the_written_map(tmp_path, one_thread):
    """``reconstruct_cloud`` with ``align: affine`` gives the ``none`` output mapped by ``Reconstruction.alignment``
    (model frame) and the meshes mapped by ``alignment.json``'s world map; faces unchanged, the points nearer."""
    checkpoint = Checkpoint(tiny_model().eval(), ["centre", "scale", "a1a2", "a3", "flow"], {})
    cloud = cloud_frame()
    plain = reconstruct_cloud(cloud, checkpoint, None, RefineSettings(align="none"), 0)
    aligned = reconstruct_cloud(cloud, checkpoint, None, RefineSettings(align="affine"), 0)
    assert plain.alignment is None and aligned.alignment.shape == (4, 4)
    assert np.linalg.det(aligned.alignment[:3, :3]) > 0
    matrix = torch.as_tensor(aligned.alignment[:3, :3], dtype=torch.float32)
    offset = torch.as_tensor(aligned.alignment[:3, 3], dtype=torch.float32)
    write_reconstruction(aligned, tmp_path)
    world = np.array(json.loads((tmp_path / "alignment.json").read_text())["world_mm"])
    for s in SURFACES:
        torch.testing.assert_close(aligned.output[s].vertices, plain.output[s].vertices @ matrix.T + offset)
        np.testing.assert_array_equal(aligned.meshes[s].faces, plain.meshes[s].faces)
        mapped = np.asarray(plain.meshes[s].points) @ world[:3, :3].T + world[:3, 3]
        np.testing.assert_allclose(aligned.meshes[s].points, mapped, atol=1e-3)
    assert mean_point_distance(aligned.meshes, cloud) < mean_point_distance(plain.meshes, cloud)


def mean_point_distance(meshes: dict, cloud) -> float:
    """Mean over surfaces of the mean distance (mm) of the cloud's points to their surface's nearest vertex."""
    return float(np.mean([cKDTree(meshes[s].points).query(cloud.loc[cloud.surface == s, ["x", "y", "z"]])[0].mean()
                          for s in SURFACES]))


def test_a_models_alignment_reaches_its_method_and_a_bad_one_is_refused():
    """config.yaml: `nmf` keeps Neural Mesh Flow's own output (`align: none`), the NDM models take the default, the
    refined methods fit the pose themselves; an unknown kind is a one-line error."""
    config = yaml.safe_load((Path(__file__).resolve().parents[1] / "config.yaml").read_text())
    methods = WorkflowConfig.from_dict(config).methods
    assert methods["nmf"].refine_params == {"align": "none"}
    assert methods["ndm"].refine_params == {} and RefineSettings.from_dict({}).align == "affine"
    assert methods["ndm_refined"].refine.align == "none" == RefineSettings.recommended().align
    config["models"]["ndm"]["align"] = "projective"
    with pytest.raises(ValueError, match="alignment must be one of"):
        WorkflowConfig.from_dict(config)
