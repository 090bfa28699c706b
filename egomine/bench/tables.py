"""Markdown tables of the benchmark's results."""

from __future__ import annotations


def format_rows(title: str, rows: list[dict]) -> str:
    """A markdown table of a list of flat dicts (the columns of the first row)."""
    if not rows:
        return f"{title}\n\n(no rows)\n"
    cols = list(rows[0])
    lines = [title, "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(f"{r.get(c):.4g}" if isinstance(r.get(c), float) else str(r.get(c))
                                       for c in cols) + " |")
    return "\n".join(lines) + "\n"
