"""Evaluation figures: side-by-side reconstructions (paper Fig. 6) and ED -> ES registration (Fig. 7).

Each panel is a pyvista off-screen render; panels are tiled with matplotlib. Every panel of one subject
(and phase) shares one camera: it looks across the LV long axis (the principal axis of the ground-truth
LV endocardium's vertices), from the side of the RV, so methods are directly comparable.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402

from ndm.anatomy import SURFACES  # noqa: E402
from ndm.evaluate.registration import warp_samples  # noqa: E402
from ndm.io.atomic import atomic_path  # noqa: E402
from ndm.io.mesh import load_mesh  # noqa: E402

COLOURS = {"lv_endo": "#d62728", "lv_epi": "#1f77b4", "rv": "#2ca02c"}
OPACITY = {"lv_endo": 1.0, "lv_epi": 0.35, "rv": 0.8}
WINDOW = (420, 420)


def _camera(meshes: dict[str, pv.PolyData]) -> dict:
    """A camera looking across the LV long axis (principal axis of the LV endocardium), RV on the side."""
    lv = np.asarray(meshes["lv_endo"].points, dtype=float)
    rv = np.asarray(meshes["rv"].points, dtype=float)
    centre = np.vstack([lv, rv]).mean(axis=0)
    axis = np.linalg.svd(lv - lv.mean(axis=0), full_matrices=False)[2][0]
    to_rv = rv.mean(axis=0) - lv.mean(axis=0)
    to_rv -= axis * (to_rv @ axis)
    to_rv /= np.linalg.norm(to_rv) + 1e-12
    side = np.cross(axis, to_rv) + 0.35 * to_rv
    side /= np.linalg.norm(side)
    extent = float(np.linalg.norm(np.ptp(np.vstack([lv, rv]), axis=0)))
    return {"focal": centre, "position": centre + 2.5 * extent * side, "up": axis, "extent": extent}


def _apply(plotter: pv.Plotter, camera: dict) -> None:
    plotter.camera.focal_point = camera["focal"]
    plotter.camera.position = camera["position"]
    plotter.camera.up = camera["up"]
    plotter.reset_camera()
    plotter.camera.zoom(1.2)


def _render(meshes: dict[str, pv.PolyData], camera: dict, points: np.ndarray | None = None,
            scalars: np.ndarray | None = None, clim: tuple[float, float] | None = None,
            surface_opacity: float = 1.0) -> np.ndarray:
    plotter = pv.Plotter(off_screen=True, window_size=list(WINDOW))
    plotter.set_background("white")
    for surface, mesh in meshes.items():
        plotter.add_mesh(mesh, color=COLOURS[surface], opacity=OPACITY[surface] * surface_opacity,
                         smooth_shading=True)
    if points is not None:
        plotter.add_points(points, scalars=scalars, cmap="viridis", clim=clim, point_size=4,
                           render_points_as_spheres=True, show_scalar_bar=False)
    _apply(plotter, camera)
    image = plotter.screenshot(return_img=True)
    plotter.close()
    return image


def _load(folder: str | Path) -> dict[str, pv.PolyData]:
    return {s: load_mesh(Path(folder) / f"{s}.vtp") for s in SURFACES}


def _save(fig, out_png) -> None:
    with atomic_path(out_png) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _empty(out_png, text: str) -> None:
    fig, ax = plt.subplots(figsize=(4, 2))
    ax.axis("off")
    ax.text(0.5, 0.5, text, ha="center", va="center", fontsize=9, wrap=True)
    _save(fig, out_png)


def reconstruction_figure(cases: list[dict], methods: list[str], out_png: str | Path, title: str = "") -> None:
    """Fig. 6: one row per subject and phase, columns ground truth then each method.

    Args:
        cases: dicts with ``subject, phase, gt_dir`` and ``recon_dirs`` (``{method: folder}``).
        methods: column order.
    """
    if not cases:
        _empty(out_png, "no evaluation subject")
        return
    cols = 1 + len(methods)
    fig, axes = plt.subplots(len(cases), cols, figsize=(2.6 * cols, 2.6 * len(cases) + 0.4), squeeze=False)
    for row, case in enumerate(cases):
        gt = _load(case["gt_dir"])
        camera = _camera(gt)
        panels = [("ground truth", gt)] + [(m, _load(case["recon_dirs"][m])) for m in methods]
        for col, (name, meshes) in enumerate(panels):
            ax = axes[row, col]
            ax.imshow(_render(meshes, camera))
            ax.set_xticks([])
            ax.set_yticks([])
            for spine in ax.spines.values():
                spine.set_visible(False)
            if row == 0:
                ax.set_title(name, fontsize=9)
            if col == 0:
                ax.set_ylabel(f"{case['subject']} {case['phase']}", fontsize=9)
    handles = [plt.Line2D([], [], color=COLOURS[s], lw=6) for s in SURFACES]
    fig.legend(handles, ["LV endocardium", "LV epicardium", "RV endocardium"], loc="lower center", ncol=3,
               fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97 if title else 1))
    _save(fig, out_png)


def registration_figure(case: dict | None, methods: list[str], out_png: str | Path, n_points: int = 3000,
                        seed: int = 0, residual: bool = True, title: str = "") -> None:
    """Fig. 7: one row per method: ED truth, ES truth, and the warped ED samples coloured by |displacement|.

    Args:
        case: ``subject, gt_ed, gt_es`` (folders) and ``recon_dirs`` (``{method: (ed_folder, es_folder)}``).
        methods: row order.
    """
    if case is None or not methods:
        _empty(out_png, "no evaluation subject with both ED and ES")
        return
    gt_ed, gt_es = _load(case["gt_ed"]), _load(case["gt_es"])
    camera = _camera(gt_ed)
    warped_rows = []
    for method in methods:
        rec_ed, rec_es = (_load(d) for d in case["recon_dirs"][method])
        pts, mags = [], []
        for surface in SURFACES:
            try:
                _, warped, displacement = warp_samples(gt_ed[surface], rec_ed[surface], rec_es[surface],
                                                       n_points=n_points, seed=seed, residual=residual)
            except ValueError:  # no vertex correspondence
                continue
            pts.append(warped)
            mags.append(np.linalg.norm(displacement, axis=1))
        warped_rows.append((np.vstack(pts), np.concatenate(mags)) if pts else (None, None))
    finite = [m for _, m in warped_rows if m is not None]
    top = float(np.percentile(np.concatenate(finite), 99)) if finite else 1.0
    clim = (0.0, max(top, 1e-6))
    ed_img, es_img = _render(gt_ed, camera), _render(gt_es, camera)
    fig, axes = plt.subplots(len(methods), 3, figsize=(8.4, 2.7 * len(methods) + 0.5), squeeze=False)
    for row, (method, (pts, mags)) in enumerate(zip(methods, warped_rows)):
        images = [ed_img, es_img, _render(gt_es, camera, pts, mags, clim, surface_opacity=0.15)
                  if pts is not None else np.full_like(es_img, 255)]
        names = ["ED ground truth", "ES ground truth", f"warped ED ({method})"]
        for col, (image, name) in enumerate(zip(images, names)):
            ax = axes[row, col]
            ax.imshow(image)
            ax.set_xticks([])
            ax.set_yticks([])
            for spine in ax.spines.values():
                spine.set_visible(False)
            ax.set_title(name, fontsize=9)
        axes[row, 0].set_ylabel(method, fontsize=9)
    mappable = plt.cm.ScalarMappable(norm=plt.Normalize(*clim), cmap="viridis")
    fig.colorbar(mappable, ax=axes[:, 2].tolist(), fraction=0.05, label="displacement (mm)")
    fig.suptitle(title or f"ED -> ES registration, {case['subject']}", fontsize=10)
    _save(fig, out_png)
