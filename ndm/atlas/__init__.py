"""Population atlas of the NDM parameter functions (Fig. 8 of the paper): aggregation, plots, mean shape,
summary. See :mod:`ndm.atlas.aggregate` for the table layouts."""

from ndm.atlas.aggregate import (ATLAS_COLUMNS, CONTRACTION_COLUMNS, LONG_COLUMNS, aggregate, atlas_table,
                                 contraction_table, derived_lengths, long_table, params_paths, stack_cohorts)

__all__ = ["ATLAS_COLUMNS", "CONTRACTION_COLUMNS", "LONG_COLUMNS", "aggregate", "atlas_table",
           "contraction_table", "derived_lengths", "long_table", "params_paths", "stack_cohorts"]
