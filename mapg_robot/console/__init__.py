"""Operator consoles: `ConsoleClient` (bus side, no UI), the web console (`web.py` + `static/`)
and the terminal console (`terminal.py`, with speech in `speech/`)."""
