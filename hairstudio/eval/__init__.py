"""Metrics of a reconstruction against its input masks or ground-truth strands."""
