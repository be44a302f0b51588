"""MCAP field logs: writing, reading with salvage, inspection, replay."""
