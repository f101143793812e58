"""No top-level function of the browser UI (frontend/src/**/*.ts) grows past a length one can read:
the long page builders of issue 21 (adminJobsPage 316 lines, motionView 301, kneeForm 259, apiKeysPage
191, planPage 178) were split into named parts, and this keeps them, and the rest, from growing back.

A function is counted from its `function` line (``export``/``async`` or not) to the first line after
it that starts with ``}`` (the closing brace of a top-level function, as prettier formats it), both
included. Arrow functions held in constants and methods are not counted."""

from __future__ import annotations

import re
from pathlib import Path

SOURCES = Path(__file__).resolve().parents[1] / "frontend" / "src"
#: The longest top-level function measured after the split (wizard, frontend/src/pages/plan-new.ts,
#: 155 lines); lower it as the remaining long ones are split too.
MAX_FUNCTION_LINES = 155
TOP_LEVEL_FUNCTION = re.compile(r"^(?:export )?(?:default )?(?:async )?function\*? ?(\w+)")


def function_lengths(text: str) -> list[tuple[str, int, int]]:
    """(name, first line number, number of lines) of each top-level function in a TypeScript text."""
    lines = text.splitlines()
    found: list[tuple[str, int, int]] = []
    index = 0
    while index < len(lines):
        match = TOP_LEVEL_FUNCTION.match(lines[index])
        if match:
            end = index
            # a one-line function closes on its own line; any other at the next line starting with `}`
            if not lines[index].rstrip().endswith("}"):
                end += 1
                while end < len(lines) and not lines[end].startswith("}"):
                    end += 1
            found.append((match.group(1), index + 1, min(end, len(lines) - 1) - index + 1))
            index = end
        index += 1
    return found


def test_the_counter_measures_a_function_from_its_line_to_its_closing_brace():
    text = ("import x;\n"
            "export async function page(a: number): Promise<void> {\n"
            "  if (a) {\n"
            "  }\n"
            "}\n"
            "function one(): number { return 1; }\n"
            "const arrow = () => {\n"
            "};\n"
            "function two() {\n"
            "  return 2;\n"
            "}\n")
    assert function_lengths(text) == [("page", 2, 4), ("one", 6, 1), ("two", 9, 3)]


def test_no_top_level_ui_function_is_longer_than_the_limit():
    sources = sorted(SOURCES.rglob("*.ts"))
    assert len(sources) > 20, f"expected the UI's sources under {SOURCES}"
    too_long = [
        f"{path.relative_to(SOURCES)}:{line} {name}: {length} lines"
        for path in sources
        for name, line, length in function_lengths(path.read_text(encoding="utf-8"))
        if length > MAX_FUNCTION_LINES
    ]
    assert not too_long, (
        f"top-level functions longer than {MAX_FUNCTION_LINES} lines (split them into named parts): "
        + "; ".join(too_long)
    )
