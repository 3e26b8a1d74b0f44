"""The labelled output: Dataset assembly, NetCDF writing, plots."""
