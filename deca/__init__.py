"""The deca command line: one entry point dispatching to the compiler and the runtime."""
