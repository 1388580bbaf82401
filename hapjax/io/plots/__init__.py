"""Figures (matplotlib, Agg backend): importable without a display; no plotting in the jitted core."""
