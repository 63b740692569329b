"""Preparation: synthetic cohorts, surfaces from masks, plane slicing, normalisation."""
