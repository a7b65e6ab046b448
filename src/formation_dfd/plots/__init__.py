"""Figures of the paper and of the project's own runs (Matplotlib, imported lazily)."""
