"""deca compiler: task files -> contact model -> Petri net -> velocity tables."""

__version__ = "0.1.0"
