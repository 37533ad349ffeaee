"""How every bench script starts and ends: its ``main`` run with bad input (an InputError) as one line and exit
code 2, and its figures written as JSON beside the markdown table the README quotes."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

from specfuse.core.errors import InputError


def run(main: Callable[[], None]) -> None:
    """Run a bench script's ``main``; an InputError is printed as ``error: ...`` and exits 2, never a traceback."""
    try:
        main()
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None


def write(out_dir: str | Path, name: str, results: dict, table: str) -> None:
    """``results`` as ``out_dir/name.json`` and ``table`` as ``out_dir/NAME.md`` (the directory made if missing); the
    table printed too."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(results, indent=1) + "\n")
    (out / f"{name.upper()}.md").write_text(table)
    print(table)
