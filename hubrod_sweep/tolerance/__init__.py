"""Tolerance mode: N and dt chosen per case to meet a target error."""
