"""Whole cardiac cycles: every frame of a contour series reconstructed by one model (vertex k the same (u, v) in
every frame), its volume-time curves, ED and ES found from the LV curve, and the parameter functions over time."""
