"""Pictures: maps with rooms, objects, trajectories, loop closures (matplotlib, Agg)."""
