"""MR-Net baseline: its graph convolution against hand-computed products, coarse-to-fine upsampling, gradient
flow, a tiny training run, the checkpoint and the reconstruction in world mm on the template's topology."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import torch

from ndm.anatomy import SURFACES, VIEWS
from ndm.baselines.fit import FitSettings
from ndm.baselines.mrnet import MRNetSettings, load_mrnet, reconstruct_mrnet, train_mrnet
from ndm.baselines.mrnet.graph import GraphConv, MeshLevel, grid_upsampling, mean_adjacency, \
    normalised_adjacency
from ndm.baselines.mrnet.network import MRNet
from ndm.baselines.mrnet.training import mrnet_loss
from ndm.geometry.sections import mesh_edges
from ndm.model import NDMConfig, grid_uv
from ndm.model.topology import grid_index
from ndm.prepare.model_inputs import ModelInputs
from ndm.prepare.normalise import estimate_frame
from ndm.train.data import make_batch

TETRAHEDRON = torch.tensor([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
SQUARE = torch.tensor([[0, 1, 2], [1, 3, 2]])  # two triangles: degrees 2, 3, 3, 2
U_RANGES = {s: NDMConfig().u_range(s) for s in SURFACES}
TINY = MRNetSettings(resolution=(4, 6), blocks=2, hidden=16, layers=2, point_channels=16, global_channels=16, k=4,
                     n_points=128, n_targets=100, epochs=30, batch_size=2, lr=0.01, block_weights=(0.3, 0.7))
#: Heart-like ellipsoids (mm): centre, semi-axes; cut at the base z = BASE_Z.
SHAPES = {"lv_endo": ((0, 0, 0), (18, 18, 40)), "lv_epi": ((0, 0, 0), (25, 25, 46)),
          "rv": ((0, 28, 0), (16, 26, 38))}
BASE_Z = 12.0


def test_graph_convolution_on_a_tetrahedron_is_the_hand_computed_product():
    # every vertex has degree 3: D^-1/2 A D^-1/2 = (ones - I) / 3
    adjacency = normalised_adjacency(mesh_edges(TETRAHEDRON), 4)
    np.testing.assert_allclose(adjacency.to_dense(), (np.ones((4, 4)) - np.eye(4)) / 3, atol=1e-7)
    conv = GraphConv(2, 1)
    with torch.no_grad():
        conv.self_weight.weight.copy_(torch.tensor([[1.0, 2.0]]))
        conv.self_weight.bias.fill_(0.5)
        conv.neighbour_weight.weight.copy_(torch.tensor([[3.0, -1.0]]))
    x = torch.tensor([[1.0, 0.0], [0.0, 1.0], [2.0, 1.0], [-1.0, 3.0]])
    # x W_self + b = [1, 2, 4, 5] + 0.5; x W_nb = [3, -1, 5, -6]; its neighbour sums / 3 = [-2, 2/3, -4/3, 7/3] / 1
    expected = torch.tensor([1.5 + (-1 + 5 - 6) / 3, 2.5 + (3 + 5 - 6) / 3, 4.5 + (3 - 1 - 6) / 3,
                             5.5 + (3 - 1 + 5) / 3])
    np.testing.assert_allclose(conv(x[:, None], adjacency)[:, 0, 0].detach(), expected, atol=1e-6)


def test_normalised_and_mean_adjacency_of_two_triangles():
    edges = mesh_edges(SQUARE)
    assert edges.tolist() == [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]
    a, b = 1 / math.sqrt(6), 1 / 3  # 1 / sqrt(2 * 3) between degrees 2 and 3, 1 / 3 between the two of degree 3
    expected = [[0, a, a, 0], [a, 0, b, a], [a, b, 0, a], [0, a, a, 0]]
    np.testing.assert_allclose(normalised_adjacency(edges, 4).to_dense(), expected, atol=1e-7)
    mean = [[0, 1 / 2, 1 / 2, 0], [1 / 3, 0, 1 / 3, 1 / 3], [1 / 3, 1 / 3, 0, 1 / 3], [0, 1 / 2, 1 / 2, 0]]
    np.testing.assert_allclose(mean_adjacency(edges, 4).to_dense(), mean, atol=1e-7)


def test_upsampling_keeps_coarse_nodes_and_interpolates_u_exactly():
    coarse, fine = (4, 6), (7, 12)
    matrix = grid_upsampling("lv_endo", coarse, U_RANGES["lv_endo"]).to_dense()
    np.testing.assert_allclose(matrix.sum(1), 1.0, atol=1e-6)
    coarse_index, fine_index = (grid_index("lv_endo", *g, U_RANGES["lv_endo"]) for g in (coarse, fine))
    for i in range(coarse[0]):
        for j in range(coarse[1]):
            assert matrix[fine_index[2 * i, 2 * j], coarse_index[i, j]] == 1.0
    # u per vertex is linear along u and constant along v (also on the collapsed apex): reproduced exactly
    per_vertex_u = []
    for n_u, n_v in (coarse, fine):
        u, _ = grid_uv("lv_endo", n_u, n_v, U_RANGES["lv_endo"])
        index = grid_index("lv_endo", n_u, n_v, U_RANGES["lv_endo"])
        values = torch.zeros(int(index.max()) + 1)
        values[index.reshape(-1)] = u[:, None].expand(n_u, n_v).reshape(-1)
        per_vertex_u.append(values)
    np.testing.assert_allclose(matrix @ per_vertex_u[0], per_vertex_u[1], atol=1e-6)


def sphere_template(grid: tuple[int, int]) -> torch.Tensor:
    """(V, 3) the unit sphere's grid points of every surface, scaled per surface (lv_endo, lv_epi, rv)."""
    level = MeshLevel(grid, U_RANGES)
    parts = []
    for k, (s, size) in enumerate(zip(SURFACES, level.sizes)):
        u, v = grid_uv(s, *grid, U_RANGES[s])
        index = grid_index(s, *grid, U_RANGES[s])
        xyz = torch.stack([torch.cos(u)[:, None] * torch.cos(v), torch.cos(u)[:, None] * torch.sin(v),
                           torch.sin(u)[:, None].expand(-1, len(v))], -1)
        vertices = torch.zeros(size, 3)
        vertices[index.reshape(-1)] = xyz.reshape(-1, 3)
        parts.append(vertices * (0.3 + 0.1 * k))
    return torch.cat(parts)


def test_gradients_reach_every_layer(one_thread):
    torch.manual_seed(0)
    model = MRNet(TINY, U_RANGES, sphere_template(TINY.grid(0)))
    rng = np.random.default_rng(0)
    samples = [ModelInputs(rng.normal(size=(90, 3)).astype(np.float32) * 0.4, np.repeat(np.arange(3), 30),
                           np.zeros(90, dtype=np.int64),
                           {s: rng.normal(size=(50, 3)).astype(np.float32) * 0.4 for s in SURFACES}, 0.01)
               for _ in range(2)]
    batch = make_batch(samples, TINY.n_points, "dense", TINY.n_targets, rng)
    outputs = model(batch.points, batch.labels)
    assert [after.shape[1] for _, after in outputs] == [sum(level.sizes) for level in model.levels]
    total, _ = mrnet_loss(model, outputs, batch.targets)
    total.backward()
    silent = [name for name, p in model.named_parameters() if p.grad is None or not bool(p.grad.abs().sum() > 0)]
    assert not silent, silent


def _rings(surface: str, size: float, z_levels: np.ndarray, per_ring: int) -> np.ndarray:
    (cx, cy, cz), (rx, ry, rz) = SHAPES[surface]
    t = np.linspace(0, 2 * np.pi, per_ring, endpoint=False)
    rings = [np.stack([cx + size * rx * np.sqrt(1 - (z / (size * rz)) ** 2) * np.cos(t),
                       cy + size * ry * np.sqrt(1 - (z / (size * rz)) ** 2) * np.sin(t), np.full_like(t, cz + z)], 1)
             for z in z_levels]
    return np.concatenate(rings)


def heart_cloud(size: float, rotation: np.ndarray, offset: np.ndarray) -> tuple[pd.DataFrame, dict[str, np.ndarray]]:
    """A sparse SAX cloud (world mm) of the ellipsoid heart scaled by ``size``, and dense samples of each
    surface below the base (world mm)."""
    rows, dense = [], {}
    for s in SURFACES:
        sax = _rings(s, size, np.linspace(-30, 8, 6) * size, 20)
        plane = np.repeat([f"sax{i}" for i in range(6)], 20)
        rows.append(pd.DataFrame({**dict(zip("xyz", (sax @ rotation.T + offset).T)), "surface": s, "view": "sax",
                                  "plane": plane}))
        dense[s] = _rings(s, size, np.linspace(-0.97 * SHAPES[s][1][2], BASE_Z, 25) * size, 24) @ rotation.T + offset
    return pd.concat(rows, ignore_index=True), dense


def model_inputs(cloud: pd.DataFrame, dense: dict[str, np.ndarray]) -> ModelInputs:
    """The cloud and its dense samples in the cloud's own normalisation frame."""
    frame = estimate_frame(cloud)
    return ModelInputs(frame.to_model(cloud[["x", "y", "z"]].to_numpy(float)).astype(np.float32),
                       cloud["surface"].map(SURFACES.index).to_numpy(np.int64),
                       cloud["view"].map(VIEWS.index).to_numpy(np.int64),
                       {s: frame.to_model(p).astype(np.float32) for s, p in dense.items()}, frame.scale)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny MR-Net trained on two ellipsoid hearts (sizes 1.0 and 1.15), rotated and shifted in the world."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    angle = np.radians(30)
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    samples = [model_inputs(*heart_cloud(size, rotation, np.array([80.0, -40.0, 20.0]))) for size in (1.0, 1.15)]
    out = tmp_path_factory.mktemp("mrnet") / "mrnet.pt"
    train_mrnet(samples, samples, samples[0], TINY, 0, out, out_log=out.with_suffix(".csv"),
                fit=FitSettings(steps_per_stage=5, resolution=(6, 8)))
    torch.set_num_threads(threads)
    return out, rotation


def test_tiny_training_lowers_the_chamfer_loss(trained):
    history = pd.read_csv(trained[0].with_suffix(".csv"))
    assert len(history) == TINY.epochs and history["kept"].sum() == 1
    assert history["chamfer_last"].iloc[-1] < 0.85 * history["chamfer_last"].iloc[0]
    assert history["val_cd_mm"].min() < history["val_cd_mm"].iloc[0]


def test_checkpoint_loads_with_weights_only(trained):
    data = torch.load(trained[0], weights_only=True)
    assert data["kind"] == "mrnet" and MRNetSettings.from_dict(data["settings"]) == TINY
    checkpoint = load_mrnet(trained[0])
    assert checkpoint.extent == pytest.approx(0.85) and len(checkpoint.history) == TINY.epochs


def test_reconstruction_is_in_world_mm_on_the_template_topology(trained):
    path, rotation = trained
    checkpoint = load_mrnet(path)
    offset = np.array([-120.0, 60.0, 35.0])
    cloud, dense = heart_cloud(1.07, rotation, offset)
    result = reconstruct_mrnet(checkpoint, cloud)
    last = checkpoint.model.levels[-1]
    assert result.parameters is None and set(result.meshes) == set(SURFACES)
    for s, size in zip(SURFACES, last.sizes):
        mesh = result.meshes[s]
        assert mesh.n_points == size
        np.testing.assert_array_equal(np.asarray(mesh.faces).reshape(-1, 4)[:, 1:], last.faces(s).numpy())
        centre_gap = np.linalg.norm(mesh.points.mean(0) - dense[s].mean(0))
        span = np.ptp(mesh.points, axis=0).max() / np.ptp(dense[s], axis=0).max()
        assert centre_gap < 15.0 and 0.6 < span < 1.5, (s, centre_gap, span)  # mm, at the heart's place


def test_settings_reject_unknown_keys_and_mismatched_block_weights():
    assert MRNetSettings.from_dict(TINY.to_dict()) == TINY
    with pytest.raises(ValueError, match="mrnet.hiden"):
        MRNetSettings.from_dict({"hiden": 8})
    with pytest.raises(ValueError, match="one weight per block"):
        MRNetSettings(blocks=2)
    assert MRNetSettings().grid(2) == (25, 52)
