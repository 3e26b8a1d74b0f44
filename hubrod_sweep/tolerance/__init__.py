"""Tolerance mode: N and dt chosen per case to meet a target error (``controller``)."""

from hubrod_sweep.tolerance.controller import OUTPUTS, choose, simulate

__all__ = ["OUTPUTS", "choose", "simulate"]
