"""Visual QC: ground-truth surfaces, slicing planes and sparse points of one subject, rendered off-screen."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402

from ndm.anatomy import SURFACES  # noqa: E402
from ndm.io.atomic import atomic_path  # noqa: E402
from ndm.io.mesh import load_mesh  # noqa: E402
from ndm.io.points import load_points  # noqa: E402

COLOURS = {"lv_endo": "#d62728", "lv_epi": "#1f77b4", "rv": "#2ca02c"}


class QCRenderer:
    """One off-screen plotter for a series of QC pictures.

    A new render window compiles its shaders on its first render: 0.3 s of a 0.33 s picture in a software
    (EGL/OSMesa) context, against 0.02 s for each later render of the same window. So the cohort's pictures
    share one plotter, cleared of every actor between pictures, and only the screenshot renders (a window that
    has been shown renders again on every ``add_mesh`` unless told not to). Use as a context manager (closes
    the window).
    """

    def __init__(self, window_size: tuple[int, int] = (640, 480)):
        self._plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
        self._plotter.set_background("white")

    def __enter__(self) -> "QCRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the render window."""
        self._plotter.close()

    def render(self, gt_dir: str | Path, points_csv: str | Path, planes_json: str | Path, out_png: str | Path,
               title: str = "") -> None:
        """Render the three surfaces (semi-transparent), the planes (outlined squares) and the points (coloured)."""
        cloud = load_points(points_csv)
        layout = json.loads(Path(planes_json).read_text())
        plotter = self._plotter
        plotter.clear_actors()
        extent = 0.0
        for surface in SURFACES:
            mesh = load_mesh(Path(gt_dir) / f"{surface}.vtp")
            extent = max(extent, float(np.linalg.norm(np.ptp(mesh.points, axis=0))))
            plotter.add_mesh(mesh, color=COLOURS[surface], opacity=0.25, smooth_shading=True, render=False)
            pts = cloud.loc[cloud["surface"] == surface, ["x", "y", "z"]].to_numpy(float)
            if len(pts):
                plotter.add_points(pts, color=COLOURS[surface], point_size=4, render_points_as_spheres=True,
                                   render=False)
        for plane in layout["planes"]:
            square = pv.Plane(center=plane["origin"], direction=plane["normal"], i_size=0.6 * extent,
                              j_size=0.6 * extent, i_resolution=1, j_resolution=1)
            plotter.add_mesh(square.extract_feature_edges(boundary_edges=True, feature_edges=False,
                                                          manifold_edges=False),
                             color="#ff7f0e" if plane["view"] == "lax" else "#7f7f7f", line_width=1, render=False)
        if title:
            plotter.add_text(title, font_size=10, color="black", render=False)
        _view_across_long_axis(plotter, layout.get("heart_axes"))
        with atomic_path(out_png) as tmp:
            plotter.screenshot(str(tmp))


def _view_across_long_axis(plotter: pv.Plotter, axes: dict | None) -> None:
    """Look at the heart from its anterior side: long axis up, RV to the side (isometric without axes)."""
    if not axes:
        plotter.camera_position = "iso"
        plotter.reset_camera(render=False)
        return
    long_axis, rv = np.asarray(axes["long_axis"]), np.asarray(axes["rv_direction"])
    centre = 0.5 * (np.asarray(axes["apex"]) + np.asarray(axes["base_centre"]))
    side = np.cross(long_axis, rv) + 0.35 * rv
    plotter.camera.focal_point = centre
    plotter.camera.position = centre + 300.0 * side / np.linalg.norm(side)
    plotter.camera.up = long_axis
    plotter.reset_camera(render=False)
    plotter.camera.zoom(1.3)


def montage(pngs: list[str], out_png: str | Path, columns: int = 8, tile_inches: float = 2.0) -> None:
    """Tile the per-subject pictures into one image (file names as captions)."""
    rows = max(1, int(np.ceil(len(pngs) / columns)))
    cols = min(columns, max(1, len(pngs)))
    fig, axes = plt.subplots(rows, cols, figsize=(tile_inches * cols, tile_inches * 0.8 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, path in zip(axes.ravel(), pngs):
        ax.imshow(plt.imread(path))
        ax.set_title(Path(path).stem, fontsize=7)
    fig.tight_layout()
    with atomic_path(out_png) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
