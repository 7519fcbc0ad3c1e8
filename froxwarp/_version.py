"""The froxwarp version (a leaf module, so that every module can import it without an import cycle)."""

__version__ = "0.1.0"
