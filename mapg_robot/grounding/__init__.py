"""MAPG grounding: Orchestrator -> Grounding Agent -> Spatial Agent -> Verifier, with a Ledger."""
