"""A results table as `scenemotion eval` prints it: rows of named figures, as Markdown or JSON."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: dict[str, list[float]]  # row name -> one figure per column
    notes: list[str] = field(default_factory=list)  # what was measured on what, in sentences
    setup: dict = field(default_factory=dict)  # scenes, seeds, sample counts: enough to rerun it

    def markdown(self, digits: int = 3) -> str:
        def cell(v: float) -> str:
            return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"

        lines = [f"**{self.title}**", "", "| | " + " | ".join(self.columns) + " |",
                 "|---|" + "---:|" * len(self.columns)]
        lines += [f"| {name} | " + " | ".join(cell(v) for v in values) + " |" for name, values in self.rows.items()]
        return "\n".join(lines + [""] + [f"- {n}" for n in self.notes])

    def as_dict(self) -> dict:
        return asdict(self)

    def value(self, row: str, column: str) -> float:
        return self.rows[row][self.columns.index(column)]
