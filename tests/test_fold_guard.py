"""The fold guard (``ndm.model.fold_guard``): a folded apex fan is put back on the affine map the rest of the cap
follows, a pleat far from the apex is refilled from its border; a clear surface is left untouched."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from ndm.anatomy import SURFACES
from ndm.geometry.intersection import crossing_faces, self_intersection
from ndm.geometry.sampling import face_normals
from ndm.model.fold_guard import FAN_RINGS, MARGIN_RINGS, PATCH_RINGS, WIDENINGS, _topology, cap_is_embedded, unfold
from tiny import tiny_model

GRID = (50, 100)
MATRIX = torch.tensor([[1.1, 0.1, 0.0], [0.0, 0.9, 0.2], [0.05, 0.0, 1.2]])
SHIFT = torch.tensor([0.02, -0.03, 0.01])


def affine_output():
    """The tiny model's prior surfaces at 50 x 100 (the primitive) moved by a fixed affine map as if by the flow."""
    model = tiny_model()
    with torch.no_grad():
        output = model.decode(torch.zeros(1, model.config.latent), "a1a2", resolution=GRID)
    moved = {s: replace(out, vertices=out.global_vertices @ MATRIX.T + SHIFT) for s, out in output.surfaces.items()}
    return replace(output, surfaces=moved)


def with_rv(output, vertices):
    return replace(output, surfaces={**output.surfaces, "rv": replace(output["rv"], vertices=vertices)})


def si(surface) -> float:
    return self_intersection(surface.vertices[0].numpy().astype(float), surface.faces.numpy())


def test_a_clear_surface_is_left_as_it_is():
    output = affine_output()
    guarded = unfold(output)
    for s in SURFACES:
        assert si(output[s]) == 0.0
        assert guarded[s].vertices is output[s].vertices


def test_a_folded_apex_fan_is_replaced_by_the_affine_map_of_the_cap():
    """The RV's pole pushed across its first ring (about 1 mm away) folds the fan; the guard finds it and puts the cap
    back on the affine map the rest of the cap follows (to the pole's pull on the least-squares fit), SI 0 again."""
    output = affine_output()
    rv = output["rv"]
    ring = rv.vertices[0, 1:1 + GRID[1]]
    folded = rv.vertices.clone()
    folded[0, 0] = ring[0] + 3.0 * (ring[0] - ring.mean(0))  # the pole well outside its ring, in the cap's plane
    output = with_rv(output, folded)
    assert si(output["rv"]) > 0
    guarded = unfold(output)
    assert si(guarded["rv"]) == 0.0
    expected = rv.global_vertices[0] @ MATRIX.T + SHIFT
    assert float((guarded["rv"].vertices[0] - expected).norm(dim=1).max()) < 0.05 * float(
        (ring - ring.mean(0)).norm(dim=1).mean())
    n_cap = 1 + (FAN_RINGS + MARGIN_RINGS + max(WIDENINGS)) * GRID[1]  # at most this far the cap is repaired
    torch.testing.assert_close(guarded["rv"].vertices[0, n_cap:], folded[0, n_cap:], rtol=0, atol=0)
    assert guarded["lv_endo"].vertices is output["lv_endo"].vertices


def cap_mesh(surface):
    return _topology("lv_endo", *GRID, tuple(surface.u_range), GRID[1])


def test_a_one_to_one_cap_is_certified_and_a_folded_one_is_not():
    """The LV's apex cap, moved by an affine map, projects one-to-one (``cap_is_embedded``), and the exact test agrees
    that none of its faces cross; with the pole pushed past its first ring (a fold that turns no face of the rest of
    the surface) the certificate refuses, the exact test finds the crossings, and the guard repairs them."""
    output = affine_output()
    endo = output["lv_endo"]
    mesh = cap_mesh(endo)
    vertices = endo.vertices[0].numpy().astype(float)
    assert cap_is_embedded(vertices, mesh)
    assert not crossing_faces(vertices, mesh.cap_faces).any()
    ring = endo.vertices[0, 1:1 + GRID[1]]
    folded = endo.vertices.clone()
    folded[0, 0] = ring[0] + 3.0 * (ring[0] - ring.mean(0))
    assert not cap_is_embedded(folded[0].numpy().astype(float), mesh)
    assert crossing_faces(folded[0].numpy().astype(float), mesh.cap_faces).any()
    output = replace(output, surfaces={**output.surfaces, "lv_endo": replace(endo, vertices=folded)})
    assert si(output["lv_endo"]) > 0
    assert si(unfold(output)["lv_endo"]) == 0.0


def test_a_cap_whose_border_winds_twice_is_not_certified():
    """A flat cap whose every face keeps its orientation but whose rings wind twice about the pole (each vertex at twice
    its angle: a double cover of a disc, whose faces overlap) is refused by the border's winding, which the area test
    alone would pass."""
    output = affine_output()
    endo = output["lv_endo"]
    mesh = cap_mesh(endo)
    n = 1 + (FAN_RINGS + 1) * GRID[1]
    angle = torch.arange(GRID[1], dtype=torch.float64) * (4 * torch.pi / GRID[1])
    radius = torch.arange(1, FAN_RINGS + 2, dtype=torch.float64)[:, None].expand(-1, GRID[1])
    flat = torch.zeros(len(endo.vertices[0]), 3, dtype=torch.float64)
    flat[1:n, 0] = (radius * torch.cos(angle)).reshape(-1)
    flat[1:n, 1] = (radius * torch.sin(angle)).reshape(-1)
    flat[1:n, 2] = 0.01 * radius.reshape(-1) ** 2  # a shallow dome, so no face lies in the plane of another
    vertices = flat.numpy()
    normals = face_normals(vertices[mesh.cap_faces])
    assert np.all(np.sign(normals[:, 2]) == np.sign(normals[0, 2]))  # every face keeps one orientation
    assert not cap_is_embedded(vertices, mesh)
    assert crossing_faces(vertices, mesh.cap_faces).any()


def test_a_pleat_far_from_the_apex_is_refilled_from_its_border():
    """A mid-wall RV vertex (row 25) dragged three columns along its row pleats the wall (SI > 0, no face near the
    apex involved); the guard refills the displacement around it harmonically from the border: SI 0, the vertex
    back near the affine image (the displacement of an affine map is affine, and the grid there is nearly
    uniform), and every vertex farther than the widest patch untouched."""
    output = affine_output()
    rv = output["rv"]
    n_v = GRID[1]
    row, col = 25, 40
    index = 1 + (row - 1) * n_v + col
    folded = rv.vertices.clone()
    folded[0, index] = rv.vertices[0, index + 3] + 0.3 * (rv.vertices[0, index + 3] - rv.vertices[0, index + 2])
    output = with_rv(output, folded)
    assert si(output["rv"]) > 0
    guarded = unfold(output)
    assert si(guarded["rv"]) == 0.0
    spacing = float((rv.vertices[0, index + 1] - rv.vertices[0, index]).norm())
    assert float((guarded["rv"].vertices[0, index] - rv.vertices[0, index]).norm()) < 0.5 * spacing
    reach = max(PATCH_RINGS) + 1  # rings of vertices a patch repair may move, around the faces it found crossing
    rows = torch.arange(len(folded[0]))
    far = ((rows - 1) // n_v - (row - 1)).abs() > reach + 1
    torch.testing.assert_close(guarded["rv"].vertices[0, far], folded[0, far], rtol=0, atol=0)


def test_the_registration_keeps_a_flow_whose_fold_the_guard_repairs():
    """``ndm.refine.deformed`` passes the moved mesh through the guard before judging its flow: a surface whose apex
    fan is folded, moved by a near-translation (one wide Gaussian bump), comes back clear and moved, the flow kept
    (every vertex beyond the repaired cap exactly where the flow put it), not silenced or dropped for a fold the
    guard repairs."""
    from ndm.geometry.kernel_flow import KernelFlow
    from ndm.refine import deformed

    output = affine_output()
    rv = output["rv"]
    ring = rv.vertices[0, 1:1 + GRID[1]]
    folded = rv.vertices.clone()
    folded[0, 0] = ring[0] + 3.0 * (ring[0] - ring.mean(0))
    output = with_rv(output, folded)
    centre = folded[0].mean(0, keepdim=True)
    flow = KernelFlow(centre, torch.tensor([[0.05, 0.0, 0.0]]), 5.0)
    moved = deformed(output, {"rv": flow})["rv"]
    assert si(moved) == 0.0
    n_cap = 1 + (FAN_RINGS + MARGIN_RINGS + max(WIDENINGS)) * GRID[1]
    torch.testing.assert_close(moved.vertices[0, n_cap:], flow(folded[0])[n_cap:], rtol=0, atol=0)
    assert float((moved.vertices[0, n_cap:] - folded[0, n_cap:])[:, 0].min()) > 0.04
