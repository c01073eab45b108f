"""riimpii: AUV mission and path planning (R^II MP^II)."""

__version__ = "0.1.0"
