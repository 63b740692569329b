"""The apex-fan guard (``ndm.model.pole_guard``): a folded fan is found and replaced by the affine map the rest of
the cap follows; a clear one is left untouched."""

from __future__ import annotations

from dataclasses import replace

import torch

from ndm.anatomy import SURFACES
from ndm.geometry.intersection import self_intersection
from ndm.model.pole_guard import FAN_RINGS, MARGIN_RINGS, WIDENINGS, unfold_pole_fans
from tiny import tiny_model

GRID = (50, 100)


def affine_output():
    """The tiny model's prior surfaces at 50 x 100 (the primitive) moved by a fixed affine map as if by the flow."""
    model = tiny_model()
    with torch.no_grad():
        output = model.decode(torch.zeros(1, model.config.latent), "a1a2", resolution=GRID)
    matrix = torch.tensor([[1.1, 0.1, 0.0], [0.0, 0.9, 0.2], [0.05, 0.0, 1.2]])
    shift = torch.tensor([0.02, -0.03, 0.01])
    moved = {s: replace(out, vertices=out.global_vertices @ matrix.T + shift) for s, out in output.surfaces.items()}
    return replace(output, surfaces=moved), matrix, shift


def si(surface) -> float:
    return self_intersection(surface.vertices[0].numpy().astype(float), surface.faces.numpy())


def test_a_clear_fan_is_left_as_it_is():
    output, _, _ = affine_output()
    guarded = unfold_pole_fans(output)
    for s in SURFACES:
        assert si(output[s]) == 0.0
        assert guarded[s].vertices is output[s].vertices


def test_a_folded_apex_fan_is_replaced_by_the_affine_map_of_the_cap():
    """The RV's pole pushed across its first ring (about 1 mm away) folds the fan; the guard finds it and puts the cap
    back on the affine map the rest of the cap follows (to the pole's pull on the least-squares fit), SI 0 again."""
    output, matrix, shift = affine_output()
    rv = output["rv"]
    ring = rv.vertices[0, 1:1 + GRID[1]]
    folded = rv.vertices.clone()
    folded[0, 0] = ring[0] + 3.0 * (ring[0] - ring.mean(0))  # the pole well outside its ring, in the cap's plane
    output = replace(output, surfaces={**output.surfaces, "rv": replace(rv, vertices=folded)})
    assert si(output["rv"]) > 0
    guarded = unfold_pole_fans(output)
    assert si(guarded["rv"]) == 0.0
    expected = rv.global_vertices[0] @ matrix.T + shift
    assert float((guarded["rv"].vertices[0] - expected).norm(dim=1).max()) < 0.05 * float(
        (ring - ring.mean(0)).norm(dim=1).mean())
    n_cap = 1 + (FAN_RINGS + MARGIN_RINGS + max(WIDENINGS)) * GRID[1]  # at most this far the cap is repaired
    torch.testing.assert_close(guarded["rv"].vertices[0, n_cap:], folded[0, n_cap:], rtol=0, atol=0)
    assert guarded["lv_endo"].vertices is output["lv_endo"].vertices
