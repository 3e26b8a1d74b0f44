"""Tolerance mode: N and dt chosen per case to meet a target error (``controller``)."""

from hubrod_sweep.tolerance.controller import choose, simulate

__all__ = ["choose", "simulate"]
