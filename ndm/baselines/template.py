"""Classical template adaptation (MR-Net-style template registration) with coherent point drift (pycpd).

The template is the training set's mean shape built through the model's correspondence: vertex k of every
NDM reconstruction is the same (u, v) point, so the mean of the training reconstructions in the normalised
frame is a mean mesh. For a new cloud, the template is aligned rigidly with scale (CPD rigid on all
surfaces at once), then each surface non-rigidly (CPD deformable on farthest-point control vertices, the
motion field interpolated to every vertex with the same Gaussian kernel CPD uses).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from pycpd import DeformableRegistration, RigidRegistration

from ndm.anatomy import SURFACES
from ndm.geometry.sampling import farthest_point_indices
from ndm.io.atomic import atomic_path
from ndm.io.mesh import load_mesh, to_polydata, triangles
from ndm.prepare.normalise import DEFAULT_EXTENT, Frame, estimate_frame
from ndm.reconstruct import Reconstruction


@dataclass
class Template:
    """Mean mesh per surface in the normalised frame: ``vertices[s]`` (V, 3), ``faces[s]`` (F, 3)."""

    vertices: dict[str, np.ndarray]
    faces: dict[str, np.ndarray]

    def save(self, path: str | Path) -> None:
        arrays = {f"vertices_{s}": v for s, v in self.vertices.items()}
        arrays.update({f"faces_{s}": f for s, f in self.faces.items()})
        with atomic_path(path) as tmp:
            np.savez(tmp, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "Template":
        with np.load(path) as data:
            return cls({s: data[f"vertices_{s}"] for s in SURFACES}, {s: data[f"faces_{s}"] for s in SURFACES})


def build_template(recon_dirs: list[str | Path]) -> Template:
    """Mean of the reconstructions in ``recon_dirs`` (each with ``{surface}.vtp`` and ``frame.json``)."""
    sums: dict[str, np.ndarray] = {}
    faces: dict[str, np.ndarray] = {}
    for folder in recon_dirs:
        frame = Frame.load(Path(folder) / "frame.json")
        for surface in SURFACES:
            vertices, faces[surface] = triangles(load_mesh(Path(folder) / f"{surface}.vtp"))
            model = frame.to_model(vertices)
            if surface in sums and sums[surface].shape != model.shape:
                raise ValueError(f"{folder}: {surface} has {len(model)} vertices, others {len(sums[surface])}; "
                                 "the template needs reconstructions at one resolution")
            sums[surface] = sums.get(surface, 0) + model
    return Template({s: v / len(recon_dirs) for s, v in sums.items()}, faces)


def _kernel(a: np.ndarray, b: np.ndarray, beta: float) -> np.ndarray:
    squared = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    return np.exp(-squared / (2 * beta**2))


def adapt_template(template: Template, targets: dict[str, np.ndarray], n_control: int = 300,
                   alpha: float = 20.0, beta: float = 0.3, iterations: int = 40) -> dict[str, np.ndarray]:
    """Register the template to per-surface target points (normalised frame); returns moved vertices (V, 3)."""
    targets = {s: np.asarray(targets[s], dtype=float) for s in SURFACES}
    all_vertices = np.concatenate([template.vertices[s] for s in SURFACES])
    all_targets = np.concatenate([targets[s] for s in SURFACES])
    control = farthest_point_indices(all_vertices, 3 * n_control)
    rigid = RigidRegistration(X=all_targets, Y=all_vertices[control], max_iterations=iterations)
    rigid.register()
    moved = {s: rigid.transform_point_cloud(Y=template.vertices[s]) for s in SURFACES}
    out = {}
    for surface in SURFACES:
        ctrl = farthest_point_indices(moved[surface], n_control)
        deform = DeformableRegistration(X=targets[surface], Y=moved[surface][ctrl], alpha=alpha, beta=beta,
                                        max_iterations=iterations)
        deform.register()
        out[surface] = moved[surface] + _kernel(moved[surface], moved[surface][ctrl], beta) @ deform.W
    return out


def template_cloud(cloud: pd.DataFrame, template: Template, extent: float = DEFAULT_EXTENT,
                   long_axis: np.ndarray | None = None, source: str = "") -> Reconstruction:
    """Adapt the template to one cloud (world mm); meshes in world mm, no parameter functions."""
    frame = estimate_frame(cloud, extent=extent, long_axis=long_axis, source=source)
    xyz = frame.to_model(cloud[["x", "y", "z"]].to_numpy(float))
    targets = {s: xyz[(cloud["surface"] == s).to_numpy()] for s in SURFACES}
    moved = adapt_template(template, targets)
    meshes = {s: to_polydata(frame.to_world(moved[s]), template.faces[s]) for s in SURFACES}
    return Reconstruction(meshes, None, frame, None)
