"""The package's version: the one place it is written (pyproject.toml reads it from here).

A literal rather than a look-up in the installed metadata, which costs every start a
scan of the installed distributions.
"""

__version__ = "0.1.0"
