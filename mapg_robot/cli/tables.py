"""rich tables shared by several commands."""

from __future__ import annotations

from rich.table import Table


def tally_table(tallies, expected: dict[str, int] | None = None) -> Table:
    """Per-topic receive counts from a BusMonitor snapshot (optionally against expected counts)."""
    table = Table(title="Received on the bus")
    cols = ["Topic", "Type", "Received"] + (["Expected"] if expected is not None else []) + \
        ["Rate (Hz)", "MB", "Decode errors", "Seq gaps"]
    for c in cols:
        table.add_column(c, justify="left" if c in ("Topic", "Type") else "right", overflow="fold")
    for t in tallies:
        row = [t.topic, t.msgtype, str(t.count)]
        if expected is not None:
            exp = expected.get(t.topic)
            row.append("-" if exp is None else (str(exp) if exp == t.count else f"[red]{exp}[/]"))
        row += [f"{t.rate_hz:.1f}", f"{t.bytes / 1e6:.2f}", str(t.decode_errors), str(t.out_of_order)]
        table.add_row(*row)
    return table
