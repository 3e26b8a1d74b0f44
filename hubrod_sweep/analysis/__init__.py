"""Analyses of a finished study's Dataset (above the output layer): Sobol sensitivity indices."""
