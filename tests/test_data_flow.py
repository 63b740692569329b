"""The data-reading NODE flow (``model.flow.data_widths``): the cloud's feature volume, its interpolation, and a flow
that reads it (starts as the flow it extends, follows the cloud, stays invertible, refuses to run without it)."""

from __future__ import annotations

import math

import pytest
import torch

from ndm.anatomy import SURFACES
from ndm.model import NDM, NDMConfig
from ndm.model.config import FlowConfig
from ndm.model.flow import (DENSITY_FLOOR, FEATURE_HALF_WIDTH, NODEFlow, feature_volume, integrate_together,
                            sample_volume)
from ndm.refine import RefineSettings, refine_prediction
from tiny import TINY, random_cloud

GRID = 23  # node spacing 0.1: nodes at -1.1, -1.0, ..., 1.1


def node(i: int, j: int, k: int) -> torch.Tensor:
    """The position (x, y, z) of lattice node x-index i, y-index j, z-index k."""
    spacing = 2 * FEATURE_HALF_WIDTH / (GRID - 1)
    return torch.tensor([i, j, k], dtype=torch.float64) * spacing - FEATURE_HALF_WIDTH


def test_feature_volume_of_points_on_nodes_is_the_kernel_sum_exactly():
    """Points on nodes splat onto those nodes alone, so the blurred sums are the Gaussian kernel sums themselves: at
    a point's node the density is 1 and the offset 0; one spacing h along x, density exp(-h^2 / 2 w^2) and offset
    -h d / ((d + floor) w) along x; a weight-0 point adds nothing; two points add up."""
    width, h = 0.15, 2 * FEATURE_HALF_WIDTH / (GRID - 1)
    points = torch.stack([node(11, 11, 11), node(3, 5, 7), node(18, 2, 20)])[None]  # (1, 3, 3)
    weights = torch.tensor([[1.0, 1.0, 0.0]])
    volume = feature_volume(points, weights, [width], GRID)[0]  # (4, G, G, G), index [c, z, y, x]
    assert volume.shape == (4, GRID, GRID, GRID)
    density = volume[3] / (1 - volume[3])
    assert float(density[11, 11, 11]) == pytest.approx(1.0, abs=1e-9)
    assert volume[:3, 11, 11, 11].abs().max() < 1e-9
    d = math.exp(-h ** 2 / (2 * width ** 2))
    assert float(density[11, 11, 12]) == pytest.approx(d, rel=1e-9)
    assert volume[:, 11, 11, 12].tolist()[:3] == pytest.approx([-h * d / ((d + DENSITY_FLOOR) * width), 0, 0])
    assert float(density[7, 5, 3]) == pytest.approx(1.0, abs=1e-9)  # the second point, at z 7, y 5, x 3
    assert float(density[20, 2, 18]) == pytest.approx(0.0, abs=1e-12)  # the weight-0 point
    middle = node(7, 8, 9)  # between the two points: the kernel sum of both, exactly
    expected = sum(math.exp(-float((middle - p).square().sum()) / (2 * width ** 2)) for p in points[0, :2])
    assert float(density[9, 8, 7]) == pytest.approx(expected, rel=1e-9)


def test_feature_volume_approximates_the_kernel_sums_of_points_off_the_nodes():
    """Off the nodes the trilinear splat widens the kernel by the lattice's hat (variance h^2 / 6 per axis): at the
    nodes near 200 random points the density is within a few per cent of the exact kernel sum."""
    torch.manual_seed(0)
    width = 0.15
    points = (torch.rand(1, 200, 3) * 1.4 - 0.7).double()
    density = feature_volume(points, torch.ones(1, 200, dtype=torch.float64), [width], GRID)[0, 3]
    density = (density / (1 - density)).reshape(-1)
    axis = torch.linspace(-FEATURE_HALF_WIDTH, FEATURE_HALF_WIDTH, GRID, dtype=torch.float64)
    zz, yy, xx = torch.meshgrid(axis, axis, axis, indexing="ij")
    nodes = torch.stack([xx, yy, zz], -1).reshape(-1, 3)
    exact = torch.exp(-torch.cdist(nodes, points[0]) ** 2 / (2 * width ** 2)).sum(1)
    near = exact > 1.0
    assert float(((density[near] - exact[near]) / exact[near]).abs().median()) < 0.05


def test_sample_volume_reproduces_linear_fields_and_holds_the_border():
    """The cubic B-spline reproduces a linear field exactly, in the (x, y, z) <-> [w, h, d] order of the lattice, and
    is constant beyond its border."""
    axis = torch.linspace(-FEATURE_HALF_WIDTH, FEATURE_HALF_WIDTH, GRID, dtype=torch.float64)
    zz, yy, xx = torch.meshgrid(axis, axis, axis, indexing="ij")
    volume = torch.stack([xx, 2 * yy - zz, 3 * zz + 0.5])[None]  # (1, 3, G, G, G)
    x = torch.rand(1, 500, 3, dtype=torch.float64) * 1.8 - 0.9
    sampled = sample_volume(volume, x)
    torch.testing.assert_close(sampled, torch.stack([x[..., 0], 2 * x[..., 1] - x[..., 2], 3 * x[..., 2] + 0.5], -1))
    outside = sample_volume(volume, torch.tensor([[[5.0, 0.0, 0.0], [9.0, 0.0, 0.0]]], dtype=torch.float64))
    assert float(outside[0, 0, 0]) == float(outside[0, 1, 0]) > 1.0


def cubic_bspline(t: torch.Tensor) -> torch.Tensor:
    """The uniform cubic B-spline kernel B(t), support [-2, 2]."""
    t = t.abs()
    return torch.where(t < 1, 2 / 3 - t ** 2 + t ** 3 / 2, torch.where(t < 2, (2 - t) ** 3 / 6, torch.zeros_like(t)))


@pytest.mark.parametrize("dtype, tolerance", [(torch.float64, 1e-12), (torch.float32, 5e-5)])
def test_sample_volume_is_the_spline_sum_over_the_clamped_lattice(dtype, tolerance):
    """The slice-mosaic evaluation equals the definition, sum over nodes (i, j, k) of c[k, j, i] B(x - i) B(y - j)
    B(z - k) in node units, with the nodes beyond the border clamped to it (a random 4-channel volume, points inside,
    near and beyond the border; two clouds of a stacked batch, as the batched flows call it). In float32 the mosaic's
    pixel coordinates, about 100 a side, round to about 1e-5 of a node, hence the tolerance."""
    torch.manual_seed(1)
    volume = torch.randn(2, 1, 4, GRID, GRID, GRID, dtype=torch.float64)
    x = (torch.rand(2, 1, 300, 3, dtype=torch.float64) * 2.6 - 1.3)
    x[:, :, :4] = torch.tensor([[1.1, 1.1, 1.1], [-1.1, 0.3, 1.05], [1.06, -1.09, -1.1], [5.0, -5.0, 0.0]])
    spacing = 2 * FEATURE_HALF_WIDTH / (GRID - 1)
    index = ((x + FEATURE_HALF_WIDTH) / spacing).clamp(0, GRID - 1)  # (2, 1, P, 3)
    taps = torch.arange(-1, 3, dtype=torch.float64)
    nodes = index.floor()[..., None] + taps  # (2, 1, P, 3, 4)
    weights = cubic_bspline(index[..., None] - nodes)
    nodes = nodes.clamp(0, GRID - 1).long()
    flat = volume.reshape(2, 1, 4, -1)
    expected = torch.zeros(2, 1, 300, 4, dtype=torch.float64)
    for a in range(4):
        for b in range(4):
            for c in range(4):
                at = (nodes[..., 2, c] * GRID + nodes[..., 1, b]) * GRID + nodes[..., 0, a]  # (2, 1, P)
                values = torch.gather(flat, -1, at[:, :, None, :].expand(-1, -1, 4, -1)).movedim(-2, -1)
                expected += values * (weights[..., 0, a] * weights[..., 1, b] * weights[..., 2, c])[..., None]
    sampled = sample_volume(volume.to(dtype), x.to(dtype))
    assert sampled.dtype == dtype
    torch.testing.assert_close(sampled.double(), expected, rtol=0, atol=tolerance)


def test_sample_volume_is_smooth_across_the_lattice_planes():
    """The interpolant's gradient is continuous where a point crosses a lattice plane (trilinear interpolation's
    jumps there, by the difference of the neighbouring cells' slopes, let the RV apex fold), and its second
    derivative stays bounded (no kink): a random volume, probed 1e-6 either side of a plane and across the cell."""
    torch.manual_seed(0)
    volume = torch.randn(1, 1, GRID, GRID, GRID, dtype=torch.float64)
    plane = float(node(11, 0, 0)[0])
    offsets = torch.tensor([-1e-6, 1e-6], dtype=torch.float64)
    x = torch.stack([plane + offsets, torch.full((2,), 0.033, dtype=torch.float64),
                     torch.full((2,), -0.021, dtype=torch.float64)], -1)[None].requires_grad_(True)
    gradient, = torch.autograd.grad(sample_volume(volume, x).sum(), x)
    assert float((gradient[0, 0] - gradient[0, 1]).abs().max()) < 1e-3 * float(gradient.abs().max())
    trilinear = torch.nn.functional.grid_sample(volume, (x / FEATURE_HALF_WIDTH).reshape(1, 2, 1, 1, 3),
                                                mode="bilinear", align_corners=True)
    jump, = torch.autograd.grad(trilinear.sum(), x)
    assert float((jump[0, 0] - jump[0, 1]).abs().max()) > 0.1 * float(jump.abs().max())  # what the spline removes


def data_model(widths: list[float]) -> NDM:
    torch.manual_seed(0)
    return NDM(NDMConfig.from_dict({**TINY, "flow": {**TINY["flow"], "data_widths": widths, "data_grid": 16}}))


def test_a_data_reading_flow_starts_as_the_flow_it_extends_then_follows_the_cloud():
    """Loaded from a model without the data term, a data-reading model gives the same surfaces (its data weights start
    at zero); with them non-zero its surfaces move with the cloud's points, and the gradient reaches the weights."""
    plain, reading = NDM(NDMConfig.from_dict(TINY)), data_model([0.1, 0.2])
    for flow in plain.flows.values():
        for field in flow.fields:
            torch.nn.init.normal_(field.out.weight, std=0.5)
    missing, unexpected = reading.load_state_dict(plain.state_dict(), strict=False)
    assert not unexpected and missing and all(".data.weight" in key for key in missing)
    points, labels = random_cloud()
    with torch.no_grad():
        before, after = plain(points, labels), reading(points, labels)
    for s in SURFACES:
        torch.testing.assert_close(after[s].vertices, before[s].vertices, rtol=0, atol=0)
    for flow in reading.flows.values():
        for field in flow.fields:
            torch.nn.init.normal_(field.data.weight, std=1.0)
    output = reading(points, labels)
    output["rv"].vertices.square().sum().backward()
    assert all(torch.count_nonzero(field.data.weight.grad) for field in reading.flows["rv"].fields)
    rv = labels == SURFACES.index("rv")
    moved = points.clone()
    moved[rv] += torch.tensor([0.05, 0.0, 0.0])
    with torch.no_grad():
        z = reading.encode(points, labels)  # the same code: only the flow's view of the cloud differs
        same = reading.decode(z, "flow", cloud=(points, labels))
        other = reading.decode(z, "flow", cloud=(moved, labels))
    assert (other["rv"].vertices - same["rv"].vertices).abs().max() > 1e-3
    torch.testing.assert_close(other["lv_endo"].vertices, same["lv_endo"].vertices, rtol=0, atol=0)


def test_a_data_reading_flow_is_invertible_and_integrates_together():
    """With the same cloud's volume the map is undone by integrating back (to the solver's error); the three flows in
    one batched ODE give each flow's own result."""
    torch.manual_seed(0)
    config = FlowConfig(steps=16, data_widths=(0.1,), data_grid=16)
    flows = [NODEFlow(8, config) for _ in SURFACES]
    for flow in flows:
        for field in flow.fields:
            torch.nn.init.normal_(field.out.weight, std=1.0)
            torch.nn.init.normal_(field.data.weight, std=0.3)
    points, labels = random_cloud(batch=2)
    weights = torch.stack([(labels == i).float() for i in range(len(SURFACES))])
    volumes = feature_volume(points, weights, config.data_widths, config.data_grid)  # (S, B, 4, G, G, G)
    x, z = torch.rand(3, 2, 200, 3) * 1.6 - 0.8, torch.randn(2, 8)
    with torch.no_grad():
        alone = torch.stack([flow(x[s], z, volume=volumes[s]) for s, flow in enumerate(flows)])
        assert (alone - x).abs().max() > 0.1
        assert (flows[0].inverse(alone[0], z, volume=volumes[0]) - x[0]).abs().max() < 1e-3
        together = integrate_together(flows, x, z, steps=16, method="rk4", volumes=list(volumes))
    torch.testing.assert_close(together, alone, rtol=1e-5, atol=1e-5)


def test_a_data_reading_flow_refuses_to_run_without_the_cloud_and_bad_widths():
    model = data_model([0.1])
    z = torch.zeros(1, model.config.latent)
    with pytest.raises(ValueError, match="data_widths"):
        model.decode(z, "flow")
    model.decode(z, "a1a2")  # no flow before the flow stage: no cloud needed
    with pytest.raises(ValueError, match="data_widths"):
        NDMConfig.from_dict({"flow": {"data_widths": [0.1, -0.2]}})
    with pytest.raises(ValueError, match="data_grid"):
        NDMConfig.from_dict({"flow": {"data_widths": [0.1], "data_grid": 1}})


def test_refinement_of_a_data_reading_model_starts_from_its_forward_pass_and_fits(one_thread):
    """Refinement reads the cloud's volumes once and decodes with them: without steps it is the forward pass exactly;
    with them it comes closer to the input points than the forward pass (mean distance to the nearest vertex)."""
    model = data_model([0.1])
    for flow in model.flows.values():
        for field in flow.fields:
            torch.nn.init.normal_(field.data.weight, std=0.3)
    points, labels = random_cloud()
    points = points * 0.5
    with torch.no_grad():
        forward = model(points, labels)
    same = refine_prediction(model, points, labels, "flow", RefineSettings(steps=0)).output
    for s in SURFACES:
        torch.testing.assert_close(same[s].vertices, forward[s].vertices, rtol=0, atol=0)
    refined = refine_prediction(model, points, labels, "flow", RefineSettings(steps=40, lr=0.05, coverage=0.0)).output

    def gap(output):
        return sum(float(torch.cdist(points[labels == i], output[s].vertices[0]).amin(1).mean())
                   for i, s in enumerate(SURFACES))
    assert gap(refined) < 0.8 * gap(forward)
