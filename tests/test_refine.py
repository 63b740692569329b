"""Test-time refinement: zero steps is the forward pass; refinement moves the surfaces onto the input points."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv
import torch

from ndm.anatomy import SURFACES
from ndm.geometry.differentiable import nearest_faces, point_to_mesh
from ndm.model import roughness_loss
from ndm.refine import RefineSettings, data_terms, refine_prediction
from tiny import random_cloud, tiny_model


def test_zero_steps_is_the_forward_pass(one_thread):
    model = tiny_model().eval()
    points, labels = random_cloud()
    with torch.no_grad():
        expected = model(points, labels, stage="flow")
    got = refine_prediction(model, points, labels, "flow", RefineSettings(steps=0)).output
    for s in SURFACES:
        torch.testing.assert_close(got[s].vertices, expected[s].vertices)


def exact_distance(targets: torch.Tensor, surface) -> float:
    """Mean exact point-to-triangle distance of targets (1, M, 3) to a decoded surface."""
    return float(point_to_mesh(targets[0], surface.vertices[0], surface.faces).mean())


def grown_prior_surfaces():
    """The tiny model, its input cloud, its forward pass at 12 x 24 and, per surface, that pass's vertices
    (1, V, 3) scaled by 1.1 about their centroid."""
    model = tiny_model().eval()
    points, labels = random_cloud()
    with torch.no_grad():
        start = model(points, labels, stage="flow", resolution=(12, 24))
    grown = {}
    for s in SURFACES:
        v = start[s].vertices
        centre = v.mean(1, keepdim=True)
        grown[s] = centre + 1.1 * (v - centre)
    return model, points, labels, start, grown


@pytest.mark.parametrize("flow_steps, flow_method", [(None, "rk4"), (1, "rk4"), (1, "midpoint")])
def test_refinement_fits_surfaces_grown_by_ten_percent(one_thread, flow_steps, flow_method):
    """Targets: the model's own prior surfaces scaled by 1.1 about their centroid, as clouds of vertices. The
    refined surfaces must come several times closer to them than the forward pass (exact surface distance, the
    term the refinement minimises), also when the iterations integrate the flow by one rk4 or midpoint step."""
    model, points, labels, start, targets = grown_prior_surfaces()
    before = sum(exact_distance(targets[s], start[s]) for s in SURFACES)
    settings = RefineSettings(steps=60, lr=0.05, resolution=(12, 24), coverage=0.1, flow_steps=flow_steps,
                              flow_method=flow_method)
    refined = refine_prediction(model, points, labels, "flow", settings, targets=targets, resolution=(12, 24)).output
    after = sum(exact_distance(targets[s], refined[s]) for s in SURFACES)
    assert after < 0.25 * before, (before, after)


def test_roughness_keeps_the_functions_smooth_between_slices(one_thread):
    """Targets: the grown surfaces of the test above, kept only on four thin z-slabs (slices). Fitted freely,
    the parameter functions bend between the slices; with the roughness term their curvature L_r must be at
    most half as large, while the slices are still fitted several times better than by the forward pass."""
    model, points, labels, start, grown = grown_prior_surfaces()
    targets = {}
    for s in SURFACES:
        z = grown[s][0, :, 2]
        on_slice = torch.zeros_like(z, dtype=torch.bool)
        for level in torch.quantile(z, torch.tensor([0.2, 0.4, 0.6, 0.8])):
            on_slice |= (z - level).abs() < 0.02
        targets[s] = grown[s][:, on_slice]
    before = sum(exact_distance(targets[s], start[s]) for s in SURFACES)
    fits = {}
    for weight in (0.0, 1e-3):
        settings = RefineSettings(steps=60, lr=0.05, resolution=(12, 24), coverage=0.1, roughness=weight)
        out = refine_prediction(model, points, labels, "flow", settings, targets=targets, resolution=(12, 24)).output
        fits[weight] = (sum(float(roughness_loss(out[s].params)) for s in SURFACES),
                        sum(exact_distance(targets[s], out[s]) for s in SURFACES))
    (free_rough, _), (smooth_rough, smooth_distance) = fits[0.0], fits[1e-3]
    assert smooth_rough < 0.5 * free_rough, fits
    assert smooth_distance < 0.3 * before, (before, fits)


def test_settings_reject_unknown_keys():
    assert RefineSettings.from_dict({"steps": 5, "resolution": [10, 20]}).resolution == (10, 20)
    assert RefineSettings.from_dict({"steps": 5, "flow_steps": 1}).flow_steps == 1
    with pytest.raises(ValueError, match=r"unknown key\(s\) refinement\.step; known: .*steps"):
        RefineSettings.from_dict({"step": 5})
    assert RefineSettings.from_dict({"roughness": "3e-4"}).roughness == 3e-4  # YAML's string for 3e-4
    with pytest.raises(ValueError, match="refinement.roughness must be a number, not 'some'"):
        RefineSettings.from_dict({"roughness": "some"})


def test_recommended_settings_are_the_workflows_ndm_refined():
    """``ndm reconstruct --refine`` and the workflow's ``ndm_refined`` (config.yaml) refine alike."""
    from pathlib import Path

    import yaml

    config = yaml.safe_load((Path(__file__).resolve().parents[1] / "config.yaml").read_text())
    refined = {k: v for k, v in config["reconstruct"]["refined"]["ndm_refined"].items() if k != "model"}
    assert RefineSettings.from_dict(refined) == RefineSettings.recommended()


def test_slice_shifts_undo_known_in_plane_misalignment(one_thread):
    """The targets are the model's own surfaces cut into four z-slabs ("slices" with in-plane axes x, y), each
    slab moved in-plane by a known zero-mean shift. The estimated shifts must undo them (t_est ~ -t_true)."""
    from ndm.refine import SliceGeometry

    model = tiny_model().eval()
    points, labels = random_cloud()
    with torch.no_grad():
        start = model(points, labels, stage="flow", resolution=(12, 24))
    true = torch.tensor([[0.05, 0.0], [-0.05, 0.03], [0.0, -0.05], [0.0, 0.02]])
    axes = torch.tensor([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]]).expand(4, 2, 3)
    targets, plane_of = {}, {}
    for s in SURFACES:
        v = start[s].vertices[0]
        edges = torch.quantile(v[:, 2], torch.tensor([0.25, 0.5, 0.75]))
        index = torch.bucketize(v[:, 2].contiguous(), edges)
        targets[s] = (v + (true[index, :, None] * axes[index]).sum(1))[None]
        plane_of[s] = index
    slices = SliceGeometry(plane_of, axes.contiguous(), ["s0", "s1", "s2", "s3"])
    settings = RefineSettings(steps=150, lr=0.02, resolution=(12, 24), coverage=0.1, anchor=1.0,
                              slice_shifts=True, shift_weight=0.1)
    refined = refine_prediction(model, points, labels, "flow", settings, targets=targets, resolution=(12, 24),
                                slices=slices)
    estimate = refined.shifts - refined.shifts.mean(0)
    error = (estimate + true).norm(dim=1)
    assert float(error.max()) < 0.25 * float(true.norm(dim=1).min()), (refined.shifts, true)


def smoothly_deformed(vertices: torch.Tensor) -> torch.Tensor:
    """(1, V, 3) vertices moved by the smooth map x -> x + 0.04 (sin 3y, cos 3x, sin 3z) (normalised units)."""
    x, y, z = vertices.unbind(-1)
    return vertices + 0.04 * torch.stack([torch.sin(3 * y), torch.cos(3 * x), torch.sin(3 * z)], -1)


def test_the_kernel_flow_recovers_a_known_smooth_deformation(one_thread):
    """Targets: the forward pass's own vertices at 12 x 24 moved by a known smooth map (not a kernel flow). The
    registration (no z/heads steps) must bring the vertices, by their index, to within 35 % of their starting
    mean error from their moved positions, 45 % on the RV (a point-to-surface fit leaves some sliding along the
    surface; on this 24-column grid the RV's septum meets its free wall at a corner two columns wide, and the RV
    comes to 41 %, 27 % with the tangential septum of ``rv_septal_power: 1``): the fit recovers the deformation,
    keeps the correspondence and leaves no mesh self-intersecting."""
    from ndm.geometry.intersection import self_intersection

    model = tiny_model().eval()
    points, labels = random_cloud()
    with torch.no_grad():
        start = model(points, labels, stage="flow", resolution=(12, 24))
    truth = {s: smoothly_deformed(start[s].vertices) for s in SURFACES}
    settings = RefineSettings(steps=0, field_steps=100, field_width=0.15, resolution=(12, 24), coverage=0.1)
    refined = refine_prediction(model, points, labels, "flow", settings, targets=truth, resolution=(12, 24)).output
    for s in SURFACES:
        before = float((start[s].vertices - truth[s]).norm(dim=-1).mean())
        after = float((refined[s].vertices - truth[s]).norm(dim=-1).mean())
        assert after < (0.45 if s == "rv" else 0.35) * before, (s, before, after)
        assert self_intersection(refined[s].vertices[0].numpy(), refined[s].faces.numpy()) == 0


def test_an_unknown_flow_method_is_refused_by_name():
    with pytest.raises(ValueError, match="euler, midpoint, rk4"):
        RefineSettings.from_dict({"flow_steps": 1, "flow_method": "heun"})


def test_data_term_of_a_triangle_by_hand():
    """One triangle (0,0,0), (4,0,0), (0,4,0) and one target point (1,1,3): the point is 3 above the face, and the
    vertices are sqrt(11), sqrt(19), sqrt(19) from it, so the term with coverage 0.5 is 3 + 0.5 (sqrt 11 + 2 sqrt 19)/3;
    its gradient in the point is the face normal (0, 0, 1) plus 0.5/3 of the three unit vectors from the vertices."""
    vertices = torch.tensor([[0.0, 0, 0], [4.0, 0, 0], [0.0, 4, 0]])
    point = torch.tensor([[1.0, 1, 3]], requires_grad=True)
    faces = torch.tensor([[0, 1, 2]])
    term = data_terms([vertices], [faces], [point], [torch.zeros(1, 1, dtype=torch.long)], 0.5)
    assert term.shape == (1,)
    assert term.item() == pytest.approx(3 + 0.5 * (11**0.5 + 2 * 19**0.5) / 3)
    term.sum().backward()
    towards = (point.detach() - vertices) / (point.detach() - vertices).norm(dim=1, keepdim=True)
    torch.testing.assert_close(point.grad, torch.tensor([[0.0, 0, 1]]) + 0.5 / 3 * towards.sum(0, keepdim=True))


def test_data_terms_of_surfaces_together_equal_each_alone():
    """Three meshes of different sizes (spheres of 3 resolutions) and clouds of different sizes: the batched terms
    equal each surface's own (exact distance + coverage times cdist's nearest distance) in value and gradient."""
    torch.manual_seed(0)
    vertices, faces, targets = [], [], []
    for radius, theta, phi, count in ((1.0, 10, 6, 50), (1.5, 14, 8, 80), (0.7, 8, 5, 30)):
        sphere = pv.Sphere(radius=radius, theta_resolution=theta, phi_resolution=phi)
        vertices.append((torch.tensor(np.asarray(sphere.points)) + 0.05 * torch.randn(sphere.n_points, 3)))
        faces.append(torch.tensor(sphere.faces.reshape(-1, 4)[:, 1:]))
        targets.append(radius * 1.2 * torch.randn(count, 3, dtype=vertices[-1].dtype))
    vertices = [v.requires_grad_(True) for v in vertices]
    candidates = [nearest_faces(t, v, f) for t, v, f in zip(targets, vertices, faces)]
    alone = torch.stack([point_to_mesh(t, v, f, c).mean() + 0.1 * torch.cdist(v, t).amin(1).mean()
                         for v, f, t, c in zip(vertices, faces, targets, candidates)])
    together = data_terms(vertices, faces, targets, candidates, 0.1)
    torch.testing.assert_close(together, alone)
    weights = torch.tensor([1.0, 2.0, 3.0], dtype=alone.dtype)  # each surface's gradient reaches its own vertices
    for got, expected in zip(torch.autograd.grad((weights * together).sum(), vertices),
                             torch.autograd.grad((weights * alone).sum(), vertices)):
        torch.testing.assert_close(got, expected)


def test_the_section_term_needs_the_slices():
    model = tiny_model().eval()
    points, labels = random_cloud()
    with pytest.raises(ValueError, match="need the slices"):
        refine_prediction(model, points, labels, "flow", RefineSettings(steps=2, section=1.0))

