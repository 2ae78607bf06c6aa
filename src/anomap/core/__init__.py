"""Typed records and math shared by every stage: no I/O, no configuration."""
