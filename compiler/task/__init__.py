"""Task files: the YAML reader (yamlio), its schema, units, validation (load) and the
immutable records the later stages receive (records)."""
