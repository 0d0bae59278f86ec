"""Identification: stage 2 (superstructure), base motion and the isolation reaction (seed 000)."""
