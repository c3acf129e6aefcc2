"""museum_lab: the multi-robot museum problem (memory-table search, conditional weighted APF tracking)."""

__version__ = "0.1.0"
