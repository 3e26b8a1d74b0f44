"""The time integration methods, one module each, and their registry."""
