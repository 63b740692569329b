"""The NDM: deformable superquadric primitives, point-transformer encoder, NODE flow and losses.

Works in the normalised frame (centred, scaled into [-0.85, 0.85], LV long axis +z, LV->RV +y).
"""

from ndm.model.config import NDMConfig
from ndm.model.losses import chamfer_distance, displacement_loss, ndm_loss, smoothness_loss
from ndm.model.ndm import NDM, NDMOutput, SurfaceOutput
from ndm.model.primitive import PrimitiveParams, superquadric_points
from ndm.model.stages import STAGES
from ndm.model.topology import faces, grid_uv

__all__ = [
    "NDM", "NDMConfig", "NDMOutput", "PrimitiveParams", "STAGES", "SurfaceOutput", "chamfer_distance",
    "displacement_loss", "faces", "grid_uv", "ndm_loss", "smoothness_loss", "superquadric_points",
]
