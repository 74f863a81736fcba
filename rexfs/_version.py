"""The package version, in one place (read by the CLI, results and certificates)."""

__version__ = "0.1.0"
