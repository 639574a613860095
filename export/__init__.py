"""deca export: the compiled tables and the executor's decision rule as C99 for a
real-time loop (docs/export.md)."""
