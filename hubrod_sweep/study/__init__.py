"""The study file: its vocabulary, loading and validation, SI conversion, frozen types."""
