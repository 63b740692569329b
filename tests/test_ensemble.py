"""The mean of several forward passes (``ndm.model.ensemble``, ``passes`` of the reconstruction): vertex by vertex the
mean of the single passes on the seeded draws, one rotation for q and -q, and no refinement on top."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import torch

from ndm.anatomy import SURFACES
from ndm.model.ensemble import mean_output
from ndm.reconstruct import reconstruct_cloud
from ndm.refine import RefineSettings
from ndm.train.checkpoint import Checkpoint
from tiny import random_cloud, tiny_model


def two_pass_output():
    model = tiny_model().eval()
    points, labels = random_cloud(batch=2)
    with torch.no_grad():
        return model(points, labels, stage="flow")


def test_the_mean_of_two_passes_is_their_vertex_and_parameter_mean(one_thread):
    output = two_pass_output()
    mean = mean_output(output)
    for s in SURFACES:
        for name in ("vertices", "global_vertices"):
            torch.testing.assert_close(getattr(mean[s], name), getattr(output[s], name).mean(0, keepdim=True))
        torch.testing.assert_close(mean[s].params.a1, output[s].params.a1.mean(0, keepdim=True))
        torch.testing.assert_close(mean[s].params.centre, output[s].params.centre.mean(0, keepdim=True))
        assert mean[s].vertices.shape[0] == 1 and mean[s].faces is output[s].faces
    torch.testing.assert_close(mean.z, output.z.mean(0, keepdim=True))


def test_q_and_minus_q_average_to_the_one_rotation(one_thread):
    """A unit quaternion q and -q (the same rotation) average to q, not to 0; q and a quarter turn about z from it
    average to the eighth turn (the normalised mean of two unit quaternions is their half-way rotation)."""
    output = two_pass_output()
    params = output["rv"].params
    q = torch.tensor([0.9, 0.1, -0.3, 0.2]) / torch.tensor([0.9, 0.1, -0.3, 0.2]).norm()
    def with_quaternions(quaternions):
        rv = replace(output["rv"], params=replace(params, quaternion=torch.stack(quaternions)))
        return replace(output, surfaces={"rv": rv})

    opposite = with_quaternions([q, -q])
    torch.testing.assert_close(mean_output(opposite)["rv"].params.quaternion[0], q)
    half = torch.tensor([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)], dtype=torch.float32)  # 90 degrees about z
    identity = torch.tensor([1.0, 0.0, 0.0, 0.0])
    turned = with_quaternions([identity, half])
    eighth = torch.tensor([np.cos(np.pi / 8), 0.0, 0.0, np.sin(np.pi / 8)], dtype=torch.float32)
    torch.testing.assert_close(mean_output(turned)["rv"].params.quaternion[0], eighth)


def cloud_frame(n: int = 600, seed: int = 3) -> pd.DataFrame:
    """A labelled cloud in world mm (an 80 mm box) with more points than the tiny encoder reads (256)."""
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"x": rng.uniform(-40, 40, n), "y": rng.uniform(-40, 40, n), "z": rng.uniform(-40, 40, n),
                         "surface": np.array(SURFACES)[np.arange(n) % 3], "view": "sax", "plane": "sax_00"})


def test_passes_average_the_single_passes_over_consecutive_seeds(one_thread):
    """``passes=3`` with seed 5 is the vertex mean of the single passes with seeds 5, 6 and 7 (the encoder reads 256
    of 600 points, so the passes differ), before the fold guard and without the final alignment (which follows the
    mean); pass count 1 is the single pass."""
    checkpoint = Checkpoint(tiny_model().eval(), ["centre", "scale", "a1a2", "a3", "flow"], {})
    cloud = cloud_frame()
    single = [reconstruct_cloud(cloud, checkpoint, None, RefineSettings(align="none"), seed).output for seed in (5, 6, 7)]
    mean = reconstruct_cloud(cloud, checkpoint, None, RefineSettings(passes=3, align="none"), 5).output
    for s in SURFACES:
        stacked = torch.cat([out[s].vertices for out in single])
        assert float((stacked[0] - stacked[1]).abs().max()) > 1e-4  # the draws differ
        torch.testing.assert_close(mean[s].vertices, stacked.mean(0, keepdim=True), rtol=0, atol=1e-6)


@pytest.mark.parametrize("settings", [{"passes": 0}, {"passes": 2, "steps": 5}, {"passes": 2, "field_steps": 5}])
def test_passes_refuse_zero_and_refinement(settings):
    with pytest.raises(ValueError, match="passes"):
        RefineSettings.from_dict(settings)
