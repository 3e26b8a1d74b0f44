"""Newmark's method on the coupled form of either scene: ``step.newmark_solve``."""
