"""The package version (one place; read by pyproject.toml through setuptools)."""

__version__ = "0.4.3"
