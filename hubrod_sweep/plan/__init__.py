"""The case table of a study: grid axes, chunks and shortcut families."""
