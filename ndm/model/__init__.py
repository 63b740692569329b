"""The NDM: deformable superquadric primitives, point-transformer encoder, NODE flow and losses.

Works in the normalised frame (centred, scaled into [-extent, extent] with ``extent`` =
``ndm.prepare.normalise.DEFAULT_EXTENT`` = 0.85 unless configured, LV long axis +z with the apex at
negative z, LV->RV +y). Usage::

    torch.manual_seed(config_seed)
    model = NDM(NDMConfig.from_dict(cfg))                # same seed -> same weights
    out = model(points, labels, stage="a3")              # (B, N, 3) float, (B, N) long in SURFACES order
    out["rv"].vertices, out["rv"].global_vertices        # (B, V, 3) after / before the flow
    out["rv"].faces, out["rv"].params, out.z             # (F, 3) long; PrimitiveParams at U knots; (B, latent)
    loss, parts = ndm_loss(out, {s: (B, M, 3) targets})  # chamfer + 0.1 L_d + 0.05 L_s (the last two at "flow")
    ndm_loss(out, targets, {"roughness": 1e-6})          # + 1e-6 L_r, the parameter functions' curvature in u
    ndm_loss(out, targets, {"normal": 0.1}, target_normals=n)  # + 0.1 L_n, 1 - normal consistency; n (B, M, 3)
    optimiser = torch.optim.Adam(model.trainable_parameters("a3"), lr=5e-4)
    NDM.parameter_table(out, "rv")                       # u knots, a0..a3, exo, eyo (+ a1_septal), normalised

Default grid (50 x 100, u in [-90, 30] degrees for every surface): lv_endo, lv_epi and rv have 4,901
vertices and 9,700 faces each (apex row collapsed to one vertex, base open: a disc, Euler characteristic
1; the RV is a crescent open at its base), 14,703 vertices in all.
Vertex k is the same grid node for every subject at a given resolution. Stages: ``STAGES``.
"""

from ndm.model.config import NDMConfig
from ndm.model.losses import (
    chamfer_distance, displacement_loss, ndm_loss, normal_loss, roughness_loss, smoothness_loss,
)
from ndm.model.ndm import NDM, NDMOutput, SurfaceOutput
from ndm.model.primitive import PrimitiveParams, superquadric_points
from ndm.model.stages import STAGES
from ndm.model.topology import faces, grid_uv

__all__ = [
    "NDM", "NDMConfig", "NDMOutput", "PrimitiveParams", "STAGES", "SurfaceOutput", "chamfer_distance",
    "displacement_loss", "faces", "grid_uv", "ndm_loss", "normal_loss", "roughness_loss", "smoothness_loss",
    "superquadric_points",
]
