"""Small helpers the benchmark scripts share."""
from __future__ import annotations

from collections.abc import Iterable, Sequence


def print_markdown_table(records: Iterable[dict], cols: Sequence[str]) -> None:
    """Print ``records`` as a Markdown table of the columns ``cols``."""
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in records:
        print("| " + " | ".join(str(r[c]) for c in cols) + " |")
