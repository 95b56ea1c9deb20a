"""``python -m bench``: run every ``bench/bench_*.py`` and print one markdown table.

Each module exposes ``run() -> list[dict]`` with keys ``case``, ``median_ms``, ``baseline``,
``baseline_ms`` (the baseline measured in the same run) and optional ``note``.
"""

import importlib
import os
import pathlib
import platform
import sys


def main() -> int:
    here = pathlib.Path(__file__).parent
    only = sys.argv[1:]
    rows = []
    for path in sorted(here.glob("bench_*.py")):
        if only and path.stem not in only:
            continue
        print(f"running {path.stem} ...", file=sys.stderr, flush=True)
        module = importlib.import_module(f"bench.{path.stem}")
        rows.extend(module.run())
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print("| case | median (ms) | baseline | baseline median (ms) | ratio | note |")
    print("|---|---:|---|---:|---:|---|")
    for row in rows:
        base = row.get("baseline_ms")
        ratio = f"{base / row['median_ms']:.2f}x" if base else ""
        base_text = f"{base:.2f}" if base else ""
        print(
            f"| {row['case']} | {row['median_ms']:.2f} | {row.get('baseline') or ''} | {base_text} | {ratio} "
            f"| {row.get('note', '')} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
