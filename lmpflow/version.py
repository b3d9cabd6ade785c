"""The package version (its one definition; hatch reads it from here)."""

__version__ = "0.2.0"
