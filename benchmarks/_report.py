"""Small helpers the benchmark scripts share."""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path


def print_markdown_table(records: Iterable[dict], cols: Sequence[str]) -> None:
    """Print ``records`` as a Markdown table of the columns ``cols``."""
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in records:
        print("| " + " | ".join(str(r[c]) for c in cols) + " |")


def write_records(json_path: str | Path | None, records: list[dict]) -> None:
    """Write ``records`` to ``json_path`` as a JSON list (atomically; nothing when it is None): ``--json OUT``."""
    if json_path:
        from trackkit._atomic import write_json

        write_json(json_path, records)


def report_records(records: list[dict], cols: Sequence[str], json_path: str | Path | None,
                   table: Iterable[dict] | None = None) -> None:
    """The end of a benchmark run: print the results table, then write the records for ``--json OUT``.

    ``table``: the rows to print when they are not ``records`` themselves (e.g. records with missing
    columns filled in); the JSON file always holds ``records``.
    """
    print_markdown_table(records if table is None else table, cols)
    write_records(json_path, records)
