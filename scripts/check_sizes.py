#!/usr/bin/env python3
"""The redesign's size bounds (issue 18), checked: no source file under kernels/, stages/ or
pipeline/ is longer than 700 lines, and run_scan (pipeline/scan_run.cpp) is at most 100 lines,
from its signature to its closing brace. Exit 1, naming each file or function over its bound.

  scripts/check_sizes.py          # CTest runs it (tests/CMakeLists.txt: source_sizes)
"""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
MAX_FILE_LINES = 700
MAX_RUN_SCAN_LINES = 100


def function_lines(text: str, signature: str) -> int:
    """Lines from the line that starts `signature` to the brace that closes its body."""
    start = text.index(signature)
    depth, i = 0, text.index("{", start)
    while True:
        if text[i] == "{":
            depth += 1
        elif text[i] == "}":
            depth -= 1
            if depth == 0:
                return text.count("\n", start, i) + 1
        i += 1


def main() -> int:
    problems = []
    for layer in ("kernels", "stages", "pipeline"):
        for f in sorted((ROOT / layer).rglob("*")):
            if f.suffix in (".h", ".cpp") and f.is_file():
                n = f.read_text().count("\n")
                if n > MAX_FILE_LINES:
                    problems.append(f"{f.relative_to(ROOT)}: {n} lines (at most {MAX_FILE_LINES})")
    scan_run = (ROOT / "pipeline" / "scan_run.cpp").read_text()
    if not re.search(r"^RunReport run_scan\(", scan_run, re.M):
        problems.append("pipeline/scan_run.cpp: no run_scan definition")
    else:
        n = function_lines(scan_run, "RunReport run_scan(")
        if n > MAX_RUN_SCAN_LINES:
            problems.append(f"pipeline/scan_run.cpp: run_scan is {n} lines (at most {MAX_RUN_SCAN_LINES})")
    for p in problems:
        print(f"check_sizes: {p}")
    print(f"check_sizes: {len(problems)} over their bound")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
