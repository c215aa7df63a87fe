"""Flames as primitives (Beaudoin et al. 2001): wind fields, skeletons, planting."""
