"""The kernel flow of the refinement: known velocities, a true Lipschitz bound, and no fold under adversarial weights."""

from __future__ import annotations

import math

import pytest
import torch

from ndm.geometry.kernel_flow import KernelFlow, farthest_point_centres


def test_zero_weights_are_the_identity():
    centres = torch.rand(10, 3, dtype=torch.float64)
    points = torch.rand(50, 3, dtype=torch.float64)
    flow = KernelFlow.zero(centres, 0.2)
    assert torch.equal(flow(points), points)
    assert flow.n_steps() == 1


def test_a_wide_kernel_is_a_translation():
    """With sigma far larger than the cloud, every kernel value is 1 to rounding: the velocity is the weight
    everywhere, and its flow over unit time translates by exactly that weight."""
    w = torch.tensor([[0.1, -0.2, 0.05]], dtype=torch.float64)
    flow = KernelFlow(torch.zeros(1, 3, dtype=torch.float64), w, 1.0e6)
    points = torch.rand(20, 3, dtype=torch.float64)
    torch.testing.assert_close(flow(points), points + w, atol=1e-9, rtol=0)


def test_energy_is_the_rkhs_norm_of_two_bumps():
    """Two centres at distance d: ||v||^2 = |w1|^2 + |w2|^2 + 2 exp(-d^2 / (2 sigma^2)) w1 . w2."""
    sigma, d = 0.3, 0.4
    centres = torch.tensor([[0.0, 0.0, 0.0], [d, 0.0, 0.0]], dtype=torch.float64)
    w = torch.tensor([[1.0, 2.0, 0.0], [0.5, -1.0, 3.0]], dtype=torch.float64)
    expected = w[0].dot(w[0]) + w[1].dot(w[1]) + 2 * math.exp(-d**2 / (2 * sigma**2)) * w[0].dot(w[1])
    assert float(KernelFlow(centres, w, sigma).energy()) == pytest.approx(float(expected), rel=1e-12)


def test_one_bump_reaches_its_lipschitz_bound_at_one_width():
    """For a single centre the bound exp(-1/2) |w| / sigma is attained: along w, at distance sigma from the centre."""
    sigma = 0.25
    w = torch.tensor([[0.0, 0.0, 2.0]], dtype=torch.float64)
    flow = KernelFlow(torch.zeros(1, 3, dtype=torch.float64), w, sigma)
    x = torch.tensor([[0.0, 0.0, sigma]], dtype=torch.float64, requires_grad=True)
    slope = torch.autograd.grad(flow.velocity(x)[0, 2], x)[0][0, 2]
    assert abs(float(slope)) == pytest.approx(flow.lipschitz_bound(), rel=1e-9)


def test_the_lipschitz_bound_holds():
    """|v(x) - v(y)| <= L |x - y| for random close pairs and random weights."""
    g = torch.Generator().manual_seed(0)
    centres = torch.rand(30, 3, generator=g, dtype=torch.float64)
    flow = KernelFlow(centres, torch.randn(30, 3, generator=g, dtype=torch.float64), 0.1)
    x = torch.rand(4000, 3, generator=g, dtype=torch.float64)
    y = x + 1e-3 * torch.randn(4000, 3, generator=g, dtype=torch.float64)
    ratio = (flow.velocity(x) - flow.velocity(y)).norm(dim=1) / (x - y).norm(dim=1)
    assert float(ratio.max()) <= flow.lipschitz_bound()


def test_adversarial_weights_cannot_fold_space():
    """Two close centres pushing hard in opposite directions: one Euler step folds space (a negative Jacobian
    determinant between them), the certified step count never does."""
    sigma = 0.1
    centres = torch.tensor([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]], dtype=torch.float64)
    w = torch.tensor([[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0]], dtype=torch.float64)
    flow = KernelFlow(centres, w, sigma)
    line = torch.stack([torch.linspace(-0.1, 0.2, 61, dtype=torch.float64), torch.zeros(61, dtype=torch.float64),
                        torch.zeros(61, dtype=torch.float64)], 1)
    single = torch.stack([torch.linalg.det(torch.autograd.functional.jacobian(lambda p: flow(p[None], 1)[0], q))
                          for q in line])
    certified = torch.stack([torch.linalg.det(torch.autograd.functional.jacobian(lambda p: flow(p[None])[0], q))
                             for q in line])
    assert float(single.min()) < 0
    assert float(certified.min()) > 0
    assert flow.n_steps() >= math.ceil(flow.lipschitz_bound() / 0.9)


def test_quietened_zeroes_the_centres_near_the_points_only():
    """Centres on a line 0.1 apart; quietening within 0.25 of x = 0.5 zeroes the weights of the centres at 0.3 - 0.7,
    keeps the others, and the bound drops by exactly their share; at x = 0.5 the velocity is what the six centres
    0.3 to 0.5 away give, 2 (exp(-4.5) + exp(-8) + exp(-12.5)) per component."""
    centres = torch.stack([torch.linspace(0.0, 1.0, 11, dtype=torch.float64), torch.zeros(11, dtype=torch.float64),
                           torch.zeros(11, dtype=torch.float64)], 1)
    flow = KernelFlow(centres, torch.ones(11, 3, dtype=torch.float64), 0.1)
    quiet = flow.quietened(torch.tensor([[0.5, 0.0, 0.0]], dtype=torch.float64), 0.25)
    silenced = (centres[:, 0] - 0.5).abs() < 0.25
    assert silenced.sum() == 5
    assert torch.equal(quiet.weights[silenced], torch.zeros(5, 3, dtype=torch.float64))
    assert torch.equal(quiet.weights[~silenced], flow.weights[~silenced])
    assert quiet.lipschitz_bound() == pytest.approx(flow.lipschitz_bound() * 6 / 11)
    left = 2 * (math.exp(-4.5) + math.exp(-8) + math.exp(-12.5))
    velocity = quiet.velocity(torch.tensor([[0.5, 0.0, 0.0]], dtype=torch.float64))
    torch.testing.assert_close(velocity, torch.full((1, 3), left, dtype=torch.float64), atol=1e-12, rtol=1e-9)


def test_farthest_point_centres_spread_over_the_points():
    """On the 8 corners of a cube plus its centre, 8 farthest points are the corners (the centre is nearest to all)."""
    corners = torch.tensor([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    points = torch.cat([corners, torch.full((1, 3), 0.5)])
    chosen = farthest_point_centres(points, 8)
    assert sorted(map(tuple, chosen.tolist())) == sorted(map(tuple, corners.tolist()))
    assert len(farthest_point_centres(points, 20)) == 9


def test_a_stack_of_flows_moves_each_cloud_as_its_own_flow():
    """Three fields of one width stacked move their three clouds as each field alone, with the largest of their
    Lipschitz bounds, the sum of their energies, and gradients to every field's weights."""
    torch.manual_seed(0)
    flows = [KernelFlow(torch.rand(12, 3, dtype=torch.float64), 0.05 * torch.randn(12, 3, dtype=torch.float64), 0.3)
             for _ in range(3)]
    stack = KernelFlow(torch.stack([f.centres for f in flows]), torch.stack([f.weights for f in flows]), 0.3)
    stack.weights.requires_grad_(True)
    points = torch.rand(3, 40, 3, dtype=torch.float64)
    moved = stack(points, 4)
    torch.testing.assert_close(moved, torch.stack([f(p, 4) for f, p in zip(flows, points)]))
    assert stack.lipschitz_bound() == pytest.approx(max(f.lipschitz_bound() for f in flows))
    torch.testing.assert_close(stack.energy(), sum(f.energy() for f in flows))
    (grad,) = torch.autograd.grad(moved.square().sum(), stack.weights)
    assert all(torch.count_nonzero(g) for g in grad)
    for single, flow in zip(stack.unstacked(), flows):
        assert torch.equal(single.weights, flow.weights) and not single.weights.requires_grad
