"""Velocity tables: the grid stage (grid), the numpy-only interpolating table the runtime
reads (interp), and the HDF5 table file (tablefile)."""
