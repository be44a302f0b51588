"""Configuration: pydantic models with defaults in code, YAML and MAPG_* environment overrides."""
