"""The campaign's tables: Markdown (``faults.md``), CSV (``faults.csv``) and the console."""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from pathlib import Path

from fpj_studies.faults.model import CaseResult

#: the columns of the tables: header and how a result shows in it
COLUMNS: tuple[tuple[str, Callable[[CaseResult], str]], ...] = (
    ("#", lambda r: str(r.case.item)),
    ("case", lambda r: r.case.name),
    ("fault", lambda r: r.case.fault),
    ("expected", lambda r: f"{r.case.expected.phase}: {r.case.expected.behaviour}"),
    ("observed", lambda r: r.observed),
    ("commands outside limits", lambda r: str(r.outside_limits)),
    ("messages lost", lambda r: str(r.lost)),
    ("unhandled exceptions", lambda r: str(len(r.exceptions))),
    ("result", lambda r: "ok" if r.ok else "FAIL: " + "; ".join(r.failures or ["see details"])),
)
#: the column headers
HEADER = tuple(name for name, _ in COLUMNS)


def _row(result: CaseResult) -> list[str]:
    return [fmt(result) for _, fmt in COLUMNS]


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def format_table(results: Sequence[CaseResult]) -> str:
    """The Markdown table of the results."""
    lines = [
        "| " + " | ".join(HEADER) + " |",
        "|" + "---|" * len(HEADER),
        *("| " + " | ".join(_cell(c) for c in _row(r)) + " |" for r in results),
    ]
    return "\n".join(lines)


def write_outputs(results: Sequence[CaseResult], output_dir: Path) -> tuple[Path, Path]:
    """Write ``faults.md`` (table + details per case) and ``faults.csv``."""
    output_dir.mkdir(parents=True, exist_ok=True)
    ok = sum(r.ok for r in results)
    text = [
        "# fpj fault campaign",
        "",
        f"{ok} of {len(results)} cases ok (0 commands outside the machine limits, 0 recorded "
        "messages lost before the fault, 0 unhandled exceptions, expected behaviour observed). "
        "Designed behaviour: docs/safety.md.",
        "",
        format_table(results),
        "",
        "## Details",
        "",
    ]
    for r in results:
        text.append(f"### {r.case.name} ({r.wall_time_s:.1f} s wall)")
        text += [f"- {_cell(d)}" for d in [*r.exceptions, *r.details]] or ["- (nothing)"]
        text += [f"- bag: {b}" for b in r.bags]
        text.append("")
    md = output_dir / "faults.md"
    md.write_text("\n".join(text), encoding="utf-8")
    path = output_dir / "faults.csv"
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow([*HEADER, "wall_time_s", "bags", "details"])
        for r in results:
            writer.writerow(
                [
                    *_row(r),
                    f"{r.wall_time_s:.2f}",
                    " ".join(r.bags),
                    " | ".join([*r.exceptions, *r.details]),
                ]
            )
    return md, path


def format_console(results: Sequence[CaseResult]) -> str:
    """Compact console table: case | expected | observed | outside | lost | exceptions."""
    rows = [("case", "expected", "observed", "outside", "lost", "exc", "result")]
    for r in results:
        rows.append(
            (
                r.case.name,
                r.case.expected.phase,
                r.observed[:110],
                str(r.outside_limits),
                str(r.lost),
                str(len(r.exceptions)),
                "ok" if r.ok else "FAIL",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows
    )
