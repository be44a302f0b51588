"""mapg-robot: metric-semantic command grounding (MAPG) and navigation over Zenoh."""

__version__ = "0.1.0"
