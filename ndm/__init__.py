"""Neural Deformable Models (NDM) for bi-ventricular heart reconstruction from sparse CMR.

Sub-packages, one responsibility each:

- ``ndm.io``: reading and writing label maps, meshes, sparse clouds and contour files.
- ``ndm.prepare``: synthetic cohorts, masks to meshes, plane slicing, normalisation frame.
- ``ndm.model``: the deformable primitive, the encoder, the NODE flow, the assembled NDM, losses.
- ``ndm.train``: the staged (MSL) training schedule and loop.
- ``ndm.evaluate``: metrics, registration, baselines, clinical indices, tables.
- ``ndm.atlas``: population aggregation of the parameter functions and Fig-8 plots.
"""

__version__ = "0.1.0"
