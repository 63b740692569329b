"""Tests of the assembled NDM: config, stages, gradients, flow invertibility, losses, a tiny overfit."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ndm.anatomy import SURFACES
from ndm.model import (
    NDM, STAGES, NDMConfig, PrimitiveParams, chamfer_distance, displacement_loss, ndm_loss, roughness_loss,
    smoothness_loss,
)
from ndm.model.config import FlowConfig
from ndm.model.flow import NODEFlow, VelocityField, integrate_together
from ndm.model.losses import normal_loss, vertex_area_weights, vertex_normals
from ndm.model.topology import n_vertices
from ndm.train.data import make_batch
from tiny import TINY, random_cloud, random_inputs, tiny_model

def test_config_round_trip_partial_and_unknown_keys():
    cfg = NDMConfig.from_dict(TINY)
    assert cfg.encoder.channels == (16, 32) and cfg.grid.lv_n_u == 12 and cfg.flow.time == 0.2
    assert NDMConfig.from_dict(cfg.to_dict()) == cfg
    assert NDMConfig.from_dict({}) == NDMConfig()
    assert NDMConfig.from_dict({"priors": {"rv": {"a0": 0.6}}}).priors["rv"].a0 == 0.6
    with pytest.raises(ValueError, match="model.flow.hiddn"):
        NDMConfig.from_dict({"flow": {"hiddn": 3}})
    with pytest.raises(ValueError, match="model.bogus"):
        NDMConfig.from_dict({"bogus": 1})
    with pytest.raises(ValueError, match="model.priors.la"):
        NDMConfig.from_dict({"priors": {"la": {}}})
    with pytest.raises(ValueError, match="model.flow.steps"):
        NDMConfig.from_dict({"flow": {"steps": "four"}})
    with pytest.raises(ValueError, match="a1_septal"):
        NDMConfig.from_dict({"priors": {"lv_epi": {"a1_septal": 0.3}}})
    for septal in (0.25, -0.7):  # positive (bulging into the LV), or able to reach the free wall at 1.6 x
        with pytest.raises(ValueError, match="a1_septal must be negative"):
            NDMConfig.from_dict({"priors": {"rv": {"a1": 1.0, "a1_septal": septal}}})


def test_config_rejects_u_ranges_and_ratio_ranges_that_could_fold_a_row():
    for bad in ([-90, 100], [-120, 30], [30, 30]):
        with pytest.raises(ValueError, match="grid.rv_u_range"):
            NDMConfig.from_dict({"grid": {"rv_u_range": bad}})
    with pytest.raises(ValueError, match="grid.lv_u_range"):
        NDMConfig.from_dict({"grid": {"lv_u_range": [-90, 95]}})
    NDMConfig.from_dict({"grid": {"lv_u_range": [-90, 90]}})  # closed top pole: allowed
    with pytest.raises(ValueError, match="ratio_range"):
        NDMConfig.from_dict({"heads": {"ratio_range": 1.0}})


def test_rv_septal_half_stays_inside_the_free_wall_for_any_head_output():
    """a1_septal is bounded as a fraction of a1: negative and smaller in magnitude at every knot, whatever
    the (unbounded) head outputs, so the two RV halves never cross."""
    model = tiny_model()
    heads = model.heads["rv"]
    torch.manual_seed(1)
    raw = {name: 30.0 * torch.randn(64, width) for name, width in heads.raw_sizes().items()}
    params = heads.assemble(raw, torch.zeros(64, 1))
    assert (params.a1_septal < 0).all() and (params.a1_septal.abs() < params.a1).all()
    ratio = params.a1_septal / params.a1
    assert ratio.max() - ratio.min() > 0.1  # the fraction itself is free within its bounds, not fixed


def test_view_labels_are_optional_input_features():
    torch.manual_seed(0)
    model = NDM(NDMConfig.from_dict({**TINY, "encoder": {**TINY["encoder"], "use_views": True}}))
    points, labels = random_cloud()
    assert model(points, labels, "centre", views=labels % 2).z.shape == (1, 32)
    with pytest.raises(ValueError, match="use_views"):
        model(points, labels, "centre")


def test_same_seed_same_weights():
    a, b = tiny_model(3).state_dict(), tiny_model(3).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], tiny_model(4).state_dict()[k]) for k in a)


# ---------------------------------------------------------------------------------------------- outputs
def test_default_model_outputs_the_prior_shapes():
    torch.manual_seed(0)
    model = NDM()
    points, labels = random_cloud(1024)
    with torch.no_grad():
        out = model(points, labels, "flow")
    counts = {s: out[s].vertices.shape[1] for s in SURFACES}
    assert counts == {"lv_endo": 4901, "lv_epi": 4901, "rv": 4901}
    assert out.z.shape == (1, model.config.latent)
    for s in SURFACES:
        assert out[s].faces.shape[1] == 3 and out[s].vertices.abs().max() < 1.0
        assert (out[s].vertices - out[s].global_vertices).abs().max() < 0.02  # near-identity flow
    endo, epi, rv = (out[s].vertices[0] for s in SURFACES)
    assert endo[0, 2] < 0 and epi[0, 2] < endo[0, 2]  # vertex 0 = apex; epicardial apex below the cavity's
    assert (endo[:, :2] - epi[:, :2].mean(0)).norm(dim=1).max() < (epi[:, :2] - epi[:, :2].mean(0)).norm(dim=1).max()
    assert rv[:, 1].mean() > epi[:, 1].mean() + 0.3  # RV beside the LV at +y


def test_stage_gating_uses_priors_for_disabled_components():
    model = tiny_model()
    points, labels = random_cloud()
    prior = model.config.priors
    out = model(points, labels, "centre")
    for s in SURFACES:
        p = out[s].params
        assert torch.allclose(p.a0, torch.tensor([prior[s].a0]))
        assert torch.allclose(p.a3, torch.full_like(p.a3, prior[s].a3))
        assert torch.count_nonzero(p.exo) == 0 and torch.count_nonzero(p.eyo) == 0
        q = torch.tensor(prior[s].quaternion)
        assert torch.allclose(p.quaternion[0], q / q.norm())
        assert torch.equal(out[s].vertices, out[s].global_vertices)
    a3 = model(points, labels, "a3")["rv"].params
    assert torch.allclose(a3.a1_septal, torch.full_like(a3.a1_septal, prior["rv"].a1_septal))
    flow = model(points, labels, "flow")["rv"]
    assert not torch.equal(flow.vertices, flow.global_vertices)
    counts = [len(model.trainable_parameters(stage)) for stage in STAGES]
    assert counts == sorted(counts) and len(set(counts)) == len(STAGES)
    assert len(model.trainable_parameters("flow")) == len(list(model.parameters()))
    with pytest.raises(ValueError, match="unknown stage"):
        model(points, labels, "warp")
    with pytest.raises(ValueError, match="labels must be"):
        model(points, labels + 1, "centre")


def test_any_resolution_and_knot_densification():
    model = tiny_model()
    points, labels = random_cloud()
    with torch.no_grad():
        base = model(points, labels, "a1a2")
        dense = model(points, labels, "a1a2", resolution=(23, 24))  # 2 * 12 - 1 rows: knots on every other row
    for s in SURFACES:
        assert dense[s].vertices.shape[1] == n_vertices(s, 23, 24, model.config.u_range(s))
        n_v = 24
        bottom = 1
        rows_base = base[s].global_vertices[0, bottom : bottom + n_v * 10].reshape(10, n_v, 3)
        rows_dense = dense[s].global_vertices[0, bottom : bottom + n_v * 20].reshape(20, n_v, 3)[1::2]
        assert torch.allclose(rows_base, rows_dense, atol=1e-5)
    table = model.parameter_table(base, "rv")
    assert set(table) == {"u", "a0", "a1", "a2", "a3", "exo", "eyo", "a1_septal", "septal_power"}
    assert torch.equal(table["septal_power"], torch.full((1, 12), model.config.rv_septal_power))
    assert table["u"].shape == (12,) and table["a1"].shape == (1, 12)
    assert table["u"][0] == pytest.approx(-math.pi / 2) and table["u"][-1] == pytest.approx(math.pi / 6)
    assert "a1_septal" not in model.parameter_table(base, "lv_endo")


def test_gradients_reach_every_head_and_the_encoder(one_thread):
    model = tiny_model()
    points, labels = random_cloud(batch=2)
    out = model(points, labels, "flow")
    targets = {s: out[s].vertices.detach()[:, ::2] * 1.1 + 0.02 for s in SURFACES}
    loss, parts = ndm_loss(out, targets)
    loss.backward()
    assert parts["displacement"] > 0 and parts["smoothness"] > 0
    missing = [name for name, p in model.named_parameters() if p.grad is None or not torch.count_nonzero(p.grad)]
    assert missing == []

    model.zero_grad(set_to_none=True)
    out = model(points, labels, "a3")
    loss, parts = ndm_loss(out, targets)
    loss.backward()
    assert parts["displacement"] == 0 and parts["smoothness"] == 0
    trainable = {id(p) for p in model.trainable_parameters("a3")}
    for name, p in model.named_parameters():
        assert (p.grad is not None) == (id(p) in trainable), name


# ------------------------------------------------------------------------------------------------- flow
@pytest.mark.parametrize("adjoint,input_scale,steps,conditioning", [
    (False, 1.0, 2, "gate"), (True, 1.0, 2, "gate"), (False, 10.0, 16, "gate"), (False, 1.0, 2, "every_layer"),
    (True, 1.0, 2, "every_layer")])
def test_flow_is_invertible(adjoint, input_scale, steps, conditioning):
    """A shorter length scale (input_scale) bends the field more and needs more solver steps for this large
    deformation; the code reaches the velocity (gradient) with either conditioning."""
    torch.manual_seed(0)
    flow = NODEFlow(8, FlowConfig(adjoint=adjoint, input_scale=input_scale, steps=steps, conditioning=conditioning))
    for field in flow.fields:
        torch.nn.init.normal_(field.out.weight, std=1.0)  # a large deformation, not the near-identity init
    x = torch.rand(2, 300, 3) * 2 - 1
    z = torch.randn(2, 8, requires_grad=True)
    y = flow(x, z)
    assert (y - x).abs().max() > 0.1
    assert (flow.inverse(y, z) - x).abs().max() < 1e-4
    y.square().sum().backward()
    assert z.grad is not None and torch.count_nonzero(z.grad)


def test_code_at_every_layer_spans_more_velocity_fields_than_the_gate():
    """With the gate alone a subject's velocity is W_out diag(g(z)) phi(x) + b_out: over any set of codes the
    velocities span at most H + 1 fields (H = 4 here). Shifting the hidden layers by the code makes the fields
    themselves depend on it (20 codes: rank 20). With the shifts zero, "every_layer" is the gated field exactly."""
    torch.manual_seed(0)
    x, codes = torch.rand(1, 50, 3) * 2 - 1, torch.randn(20, 8)
    gated = VelocityField(8, 4, out_std=1.0)
    shifted = VelocityField(8, 4, out_std=1.0, conditioning="every_layer")
    with torch.no_grad():
        def field_rank(field):
            rows = [field.velocity(x, field.condition(z[None])).reshape(-1) for z in codes]
            return int(torch.linalg.matrix_rank(torch.stack(rows).double(), rtol=1e-6))
        assert field_rank(gated) <= 5
        assert field_rank(shifted) == 20
        shifted.load_state_dict({**gated.state_dict(), "shift.weight": torch.zeros(8, 8), "shift.bias": torch.zeros(8)})
        for z in codes[:3, None]:
            torch.testing.assert_close(shifted.velocity(x, shifted.condition(z)), gated.velocity(x, gated.condition(z)),
                                       rtol=0, atol=0)
    with pytest.raises(ValueError, match="every_layer"):
        NDMConfig.from_dict({"flow": {"conditioning": "film"}})


def test_flow_steps_override_integrates_the_same_field_by_rk4():
    """``steps`` replaces the configured solver by a fixed-step rk4: at the configured rk4 steps it is the same
    computation; for an adaptive dopri5 flow, 8 rk4 steps agree with it to solver accuracy; 1 step differs."""
    torch.manual_seed(0)
    x, z = torch.rand(2, 200, 3) * 2 - 1, torch.randn(2, 8)
    rk4 = NODEFlow(8, FlowConfig(solver="rk4", steps=2))
    for field in rk4.fields:
        torch.nn.init.normal_(field.out.weight, std=1.0)
    torch.testing.assert_close(rk4(x, z, steps=2), rk4(x, z), rtol=0, atol=0)
    assert (rk4(x, z, steps=1) - rk4(x, z)).abs().max() > 1e-6
    dopri = NODEFlow(8, FlowConfig(solver="dopri5", rtol=1e-7, atol=1e-8))
    dopri.load_state_dict(rk4.state_dict())
    assert (dopri(x, z, steps=8) - dopri(x, z)).abs().max() < 1e-4


@pytest.mark.parametrize("method,conditioning", [("rk4", "gate"), ("midpoint", "gate"), ("euler", "gate"),
                                                 ("midpoint", "every_layer")])
def test_flows_integrated_together_equal_each_flow_alone(method, conditioning):
    """Three flows of one config in one batched ODE (refinement's path) give each flow's own result by the same
    fixed-step method, and gradients reach every flow's parameters, the code and the points."""
    torch.manual_seed(0)
    flows = [NODEFlow(8, FlowConfig(solver="rk4", steps=2, input_scale=scale, conditioning=conditioning))
             for scale in (1.0, 2.0, 0.5)]
    for flow in flows:
        for field in flow.fields:
            torch.nn.init.normal_(field.out.weight, std=1.0)
    x = (torch.rand(3, 2, 200, 3) * 2 - 1).requires_grad_(True)
    z = torch.randn(2, 8, requires_grad=True)
    together = integrate_together(flows, x, z, steps=3, method=method)
    alone = torch.stack([flow(x[s], z, steps=3, method=method) for s, flow in enumerate(flows)])
    assert (alone - x).abs().max() > 0.1
    torch.testing.assert_close(together, alone, rtol=1e-5, atol=1e-6)
    together.square().sum().backward()
    assert all(p.grad is not None and torch.count_nonzero(p.grad) for flow in flows for p in flow.parameters())
    assert torch.count_nonzero(z.grad) and torch.count_nonzero(x.grad)


def test_the_three_flows_side_by_side_give_what_they_give_one_after_another():
    """Without gradients and with two torch threads the surfaces' flows run on three Python threads at once
    (``ndm.model.ndm._each_surface``): the same surfaces as on one thread, where they run one after another, and none
    records a gradient; with gradients on they run in turn and the graph reaches the flows."""
    torch.manual_seed(0)
    model = NDM(NDMConfig.from_dict({**TINY, "flow": {**TINY["flow"], "init_std": 0.3}}))
    points, labels = random_cloud()
    threads = torch.get_num_threads()
    try:
        with torch.no_grad():
            torch.set_num_threads(1)
            in_turn = model(points, labels)
            torch.set_num_threads(2)
            side_by_side = model(points, labels)
        trained = model(points, labels)
    finally:
        torch.set_num_threads(threads)
    for s in SURFACES:
        assert float((in_turn[s].vertices - in_turn[s].global_vertices).abs().max()) > 0.01  # the flows moved them
        torch.testing.assert_close(side_by_side[s].vertices, in_turn[s].vertices, rtol=0, atol=1e-6)
        assert not side_by_side[s].vertices.requires_grad
        assert trained[s].vertices.requires_grad
    trained["rv"].vertices.square().sum().backward()
    assert all(p.grad is not None for p in model.flows["rv"].parameters())


def test_one_midpoint_step_approximates_the_flow_closely_and_euler_less():
    """The fixed-step methods converge to the configured solver's flow at their orders: one midpoint step is closer to
    rk4 in 8 steps than one Euler step, and an unknown method is refused by name."""
    torch.manual_seed(0)
    flow = NODEFlow(8, FlowConfig(solver="rk4", steps=8))
    for field in flow.fields:
        torch.nn.init.normal_(field.out.weight, std=0.3)
    x, z = torch.rand(1, 100, 3) * 2 - 1, torch.randn(1, 8)
    with torch.no_grad():
        exact = flow(x, z)
        errors = {m: float((flow(x, z, steps=1, method=m) - exact).norm(dim=-1).max()) for m in ("euler", "midpoint")}
    assert float((exact - x).norm(dim=-1).max()) > 10 * errors["euler"] > 10 * errors["midpoint"]
    with pytest.raises(ValueError, match="midpoint"):
        flow(x, z, steps=1, method="heun")


def test_refinement_grid_decodes_the_same_surfaces_batched():
    """``surfaces_from`` with ``flow_steps`` (batched flows) equals each surface's own flow by those steps."""
    torch.manual_seed(0)
    model = tiny_model()
    for flow in model.flows.values():
        for field in flow.fields:
            torch.nn.init.normal_(field.out.weight, std=0.5)
    z = torch.randn(1, model.config.latent)
    params = {s: model.heads[s](z, "flow") for s in SURFACES}
    output = model.surfaces_from(params, "flow", (8, 16), z, flow_steps=2)
    for s in SURFACES:
        expected = model.flows[s](output[s].global_vertices, z, 2)
        assert (expected - output[s].global_vertices).abs().max() > 1e-3
        torch.testing.assert_close(output[s].vertices, expected, rtol=1e-5, atol=1e-6)


# ----------------------------------------------------------------------------------------------- losses
def test_losses_known_values():
    a = torch.zeros(1, 1, 3)
    b = torch.tensor([[[1.0, 0, 0], [2.0, 0, 0]]])
    assert chamfer_distance(a, b).item() == pytest.approx(0.5 * (1 + 2.5))
    assert chamfer_distance(a, b, squared=False).item() == pytest.approx(0.5 * (1 + 1.5))
    assert chamfer_distance(a, b, b_mask=torch.tensor([[True, False]])).item() == pytest.approx(1.0)
    big = torch.randn(2, 5000, 3)  # more than one chunk
    other = torch.randn(2, 700, 3)
    d2 = torch.cdist(big.double(), other.double()) ** 2
    brute = 0.5 * (d2.amin(2).mean(1) + d2.amin(1).mean(1))
    assert torch.allclose(chamfer_distance(big, other).double(), brute, rtol=1e-4, atol=1e-6)
    assert chamfer_distance(other, other).abs().max() < 1e-5

    disp = torch.full((2, n_vertices("rv", 12, 24), 3), 0.3)
    assert torch.count_nonzero(smoothness_loss(disp, "rv", 12, 24)) == 0
    disp[:, 5] += 1.0
    assert (smoothness_loss(disp, "rv", 12, 24) > 0).all()
    assert torch.allclose(displacement_loss(disp + 1.0, disp), torch.full((2,), 3.0))


def _functions_params(a1: torch.Tensor, a1_septal: torch.Tensor | None = None) -> PrimitiveParams:
    """Params (B, U) with a1 (and a1_septal) as given, every other function constant."""
    b, n = a1.shape
    const = torch.ones(b, n)
    return PrimitiveParams(a0=torch.ones(b), a1=a1, a2=const, a3=1.3 * const, exo=0 * const, eyo=0 * const,
                           centre=torch.zeros(b, 3), quaternion=torch.tensor([[1.0, 0, 0, 0]]).expand(b, 4),
                           u_knots=torch.linspace(-math.pi / 2, math.pi / 6, n), a1_septal=a1_septal)


def test_roughness_loss_known_values():
    """L_r is the mean of f''(t)^2 over the inner knots, t in [0, 1]: 0 for straight lines, exactly 4 A^2 for
    A t^2 (f'' = 2A), A^2 (k pi)^4 / 2 for A cos(k pi t) (to discretisation), the same at any knot count, and
    summed over the functions (a1_septal included)."""
    for n in (20, 50):
        t = torch.linspace(0, 1, n)[None]
        assert roughness_loss(_functions_params(1.0 + 0.3 * t)).item() == pytest.approx(0, abs=1e-6)
        assert roughness_loss(_functions_params(1.0 + 0.3 * t ** 2)).item() == pytest.approx(4 * 0.09, rel=1e-3)
    t = torch.linspace(0, 1, 400, dtype=torch.float64)[None]
    wave = (1.0 + 0.1 * torch.cos(7 * math.pi * t)).float()
    expected = 0.01 * (7 * math.pi) ** 4 / 2
    assert roughness_loss(_functions_params(wave)).item() == pytest.approx(expected, rel=0.01)
    both = roughness_loss(_functions_params(wave, a1_septal=-0.5 * wave)).item()
    assert both == pytest.approx(1.25 * expected, rel=0.01)


def test_roughness_weight_penalises_a_corrugated_primitive_and_flows_to_the_heads(one_thread):
    """With a roughness weight the loss grows by exactly weight x L_r summed over surfaces, and its gradient
    reaches the heads of the parameter functions; at weight 0 (the default) nothing changes."""
    model = tiny_model()
    points, labels = random_cloud(batch=2)
    out = model(points, labels, "a1a2")
    targets = {s: out[s].vertices.detach() * 1.1 for s in SURFACES}
    plain, parts = ndm_loss(out, targets)
    assert parts["roughness"] == 0
    rough, parts = ndm_loss(out, targets, {"roughness": 0.5})
    expected = sum(roughness_loss(out[s].params).mean() for s in SURFACES)
    assert expected > 0
    assert (rough - plain).item() == pytest.approx(0.5 * expected.item(), rel=1e-5)
    expected.backward()
    assert torch.count_nonzero(model.heads["rv"].mlps["a1"][-1].weight.grad)
    assert model.heads["rv"].mlps["centre"][-1].weight.grad is None  # the pose does not shape the functions


# ---------------------------------------------------------------------------------------------- overfit
def _ellipsoid(centre, axes, u_max, tilt_deg, n_u=40, n_v=60) -> np.ndarray:
    """Analytic ellipsoid points (tilted about x), independent of the model's primitive code."""
    uu, vv = np.meshgrid(np.linspace(-np.pi / 2, u_max, n_u), np.linspace(0, 2 * np.pi, n_v, endpoint=False),
                         indexing="ij")
    p = np.stack([axes[0] * np.cos(uu) * np.cos(vv), axes[1] * np.cos(uu) * np.sin(vv), axes[2] * np.sin(uu)], -1)
    t = math.radians(tilt_deg)
    rot = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    return p.reshape(-1, 3) @ rot.T + np.asarray(centre)


def synthetic_subject() -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
    """Dense target surfaces (normalised frame) and a sparse input cloud on 4 SAX planes + 1 LAX plane."""
    surfaces = {
        "lv_endo": _ellipsoid((0.05, -0.28, 0.2), (0.30, 0.38, 0.65), math.pi / 6, 12),
        "lv_epi": _ellipsoid((0.05, -0.28, 0.15), (0.42, 0.50, 0.82), math.pi / 6, 12),
        "rv": _ellipsoid((0.0, 0.42, 0.1), (0.45, 0.25, 0.5), math.pi / 2, 12),
    }
    points, labels = [], []
    for i, s in enumerate(SURFACES):
        p = surfaces[s]
        on_plane = np.abs(p[:, 0] - 0.05) < 0.02
        for z in (-0.3, -0.1, 0.1, 0.3):
            on_plane |= np.abs(p[:, 2] - z) < 0.03
        points.append(p[on_plane])
        labels.append(np.full(on_plane.sum(), i))
    keep = np.random.default_rng(0).choice(sum(len(p) for p in points), 256, replace=False)
    cloud = torch.tensor(np.concatenate(points)[keep], dtype=torch.float32)[None]
    targets = {s: torch.tensor(p, dtype=torch.float32)[None] for s, p in surfaces.items()}
    return cloud, torch.tensor(np.concatenate(labels)[keep])[None], targets


def test_tiny_overfit_through_the_stages(one_thread):
    model = tiny_model()
    cloud, labels, targets = synthetic_subject()

    def chamfer() -> float:
        with torch.no_grad():
            out = model(cloud, labels, "flow")
        return sum(chamfer_distance(out[s].vertices, targets[s]).item() for s in SURFACES)

    before = chamfer()
    for stage, steps in zip(STAGES, (10, 10, 10, 10, 10, 20, 10)):  # 80 Adam steps in all
        optimiser = torch.optim.Adam(model.trainable_parameters(stage), lr=1e-2)
        for _ in range(steps):
            loss, _ = ndm_loss(model(cloud, labels, stage), targets)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    after = chamfer()
    assert before / after >= 5.0, (before, after)


def test_vertex_area_weights_are_face_area_shares():
    """Two triangles of areas 0.5 and 1.0 sharing an edge: a vertex gets a third of its faces' areas over the total."""
    vertices = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0]]])
    faces = torch.tensor([[0, 1, 2], [1, 3, 2]])
    areas = torch.tensor([0.5, 1.0])
    expected = torch.tensor([areas[0], areas.sum(), areas.sum(), areas[1]]) / 3 / areas.sum()
    torch.testing.assert_close(vertex_area_weights(vertices, faces)[0], expected)
    weighted = chamfer_distance(vertices, vertices + 0.1, a_weights=vertex_area_weights(vertices, faces))
    torch.testing.assert_close(weighted, chamfer_distance(vertices, vertices + 0.1))  # equal shifts: same value


def _flat_grid(n: int = 9) -> tuple[torch.Tensor, torch.Tensor]:
    """(1, n*n, 3) vertices of the unit square's grid in z = 0 and its (2 (n-1)^2, 3) faces, wound towards +z."""
    x, y = torch.meshgrid(torch.linspace(0, 1, n), torch.linspace(0, 1, n), indexing="ij")
    vertices = torch.stack([x.flatten(), y.flatten(), torch.zeros(n * n)], -1)[None]
    k = torch.arange(n * n).reshape(n, n)[:-1, :-1].flatten()
    faces = torch.cat([torch.stack([k, k + n, k + 1], -1), torch.stack([k + 1, k + n, k + n + 1], -1)])
    return vertices, faces


def test_vertex_normals_of_a_sphere_are_outward_radii():
    """A UV sphere's vertex normals (outward winding) agree with the radius: cos > 0.999 at every vertex."""
    import pyvista as pv

    sphere = pv.Sphere(radius=2.0, theta_resolution=40, phi_resolution=40).triangulate()
    vertices = torch.tensor(np.asarray(sphere.points), dtype=torch.float64)[None]
    faces = torch.tensor(sphere.faces.reshape(-1, 4)[:, 1:])
    cosines = (vertex_normals(vertices, faces) * vertices / 2.0).sum(-1)
    assert cosines.min() > 0.999


def test_normal_loss_known_values_and_gradient():
    """A flat grid against its own vertices: loss 0 with the target normals +z or -z (the sign does not count),
    1 - cos(theta) with every target normal tilted by theta, also with every other target masked out (each
    vertex then finds a valid neighbour tilted alike). A gradient step on a crumpled grid lowers its loss
    against the flat targets."""
    vertices, faces = _flat_grid()
    up = torch.tensor([0.0, 0.0, 1.0]).expand_as(vertices)
    assert normal_loss(vertices, faces, vertices, up).abs().max() < 1e-6
    assert normal_loss(vertices, faces, vertices, -up).abs().max() < 1e-6
    theta = 0.4
    tilted = torch.tensor([math.sin(theta), 0.0, math.cos(theta)]).expand_as(vertices)
    torch.testing.assert_close(normal_loss(vertices, faces, vertices, tilted), torch.tensor([1 - math.cos(theta)]))
    mask = torch.arange(vertices.shape[1])[None] % 2 == 0
    torch.testing.assert_close(normal_loss(vertices, faces, vertices, tilted, mask),
                               torch.tensor([1 - math.cos(theta)]))

    crumpled = vertices.clone()
    crumpled[..., 2] = 0.05 * torch.sin(7 * vertices[..., 0]) * torch.cos(5 * vertices[..., 1])
    crumpled.requires_grad_(True)
    before = normal_loss(crumpled, faces, vertices, up).sum()
    before.backward()
    assert crumpled.grad[..., 2].abs().max() > 0
    with torch.no_grad():
        after = normal_loss(crumpled - 0.01 * crumpled.grad, faces, vertices, up).sum()
    assert after < before


def test_normal_loss_matches_a_brute_force_nearest_neighbour_over_several_chunks():
    """A crumpled 71 x 71 grid (5,041 vertices, two of the loss's chunks) against 300 random targets with random
    normals: the loss equals the formula evaluated with torch.cdist's nearest neighbours."""
    vertices, faces = _flat_grid(71)
    vertices[..., 2] = 0.05 * torch.sin(7 * vertices[..., 0]) * torch.cos(5 * vertices[..., 1])  # normals vary
    generator = torch.Generator().manual_seed(0)
    targets = torch.rand(1, 300, 3, generator=generator) * torch.tensor([1.0, 1.0, 0.1])
    normals = torch.nn.functional.normalize(torch.randn(1, 300, 3, generator=generator), dim=-1)
    d = torch.cdist(vertices, targets)[0]
    mesh_normals = vertex_normals(vertices, faces)[0]
    cos_v = (normals[0, d.argmin(1)] * mesh_normals).sum(-1).abs()
    cos_t = (normals[0] * mesh_normals[d.argmin(0)]).sum(-1).abs()
    expected = 1 - 0.5 * ((cos_v * vertex_area_weights(vertices, faces)[0]).sum() + cos_t.mean())
    torch.testing.assert_close(normal_loss(vertices, faces, targets, normals), expected[None])


def test_normal_weight_needs_target_normals_which_need_dense_supervision(one_thread):
    """The normal term joins ndm_loss's total with its weight; without target normals it is an error, and
    make_batch estimates them (unit vectors, one per target) from dense targets only."""
    rng = np.random.default_rng(0)
    samples = [random_inputs(rng, 0.4) for _ in range(2)]
    batch = make_batch(samples, TINY["encoder"]["n_points"], "dense", 40, rng, normals=True)
    assert set(batch.target_normals) == set(SURFACES)
    torch.testing.assert_close(batch.target_normals["rv"].norm(dim=-1), torch.ones(2, 40))
    with pytest.raises(ValueError, match="dense"):
        make_batch(samples, TINY["encoder"]["n_points"], "sparse", 40, rng, normals=True)
    model = tiny_model()
    output = model(batch.points, batch.labels, stage="flow")
    plain, parts = ndm_loss(output, batch.targets, {"normal": 0.0}, target_normals=batch.target_normals)
    weighted, parts_n = ndm_loss(output, batch.targets, {"normal": 0.5}, target_normals=batch.target_normals)
    assert parts["normal"] == 0 and parts_n["normal"] > 0
    torch.testing.assert_close(weighted, plain + 0.5 * parts_n["normal"])
    with pytest.raises(ValueError, match="normal"):
        ndm_loss(output, batch.targets, {"normal": 0.5})
