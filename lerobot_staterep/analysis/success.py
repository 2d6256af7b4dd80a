"""Success-rate tables (paper Table II): binomial intervals and the Markdown the success-table script writes."""

from __future__ import annotations

import math

PAPER_TABLE_II = {"beta_vae": {"uvs": 0.30, "reinforce": 0.40}, "sae": {"uvs": 1.00, "reinforce": 1.00}}
PAPER_RUNS = 10


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion (Wilson 1927): sensible at 0% and 100% too."""
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in 0..n={n}, got {successes}")
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def success_markdown(rows: list[dict], n: int) -> str:
    """Rows of {representation, label, message, uvs/reinforce: {rate, wilson_95}} beside the paper's numbers."""
    lines = [
        f"# Success rates on the toy task ({n} runs per cell, 95% Wilson interval)",
        "",
        f"| representation | UVS | REINFORCE | paper UVS ({PAPER_RUNS} runs) | paper REINFORCE ({PAPER_RUNS} runs) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        cells = []
        for column in ("uvs", "reinforce"):
            cell = row.get(column)
            low, high = cell["wilson_95"] if cell else (0, 0)
            cells.append(row["message"] if cell is None else f"{cell['rate']:.0%} [{low:.0%}, {high:.0%}]")
        paper = PAPER_TABLE_II.get(row["representation"])
        paper_cells = [f"{paper[c]:.0%}" if paper else "—" for c in ("uvs", "reinforce")]
        lines.append(f"| {row['label']} | {cells[0]} | {cells[1]} | {paper_cells[0]} | {paper_cells[1]} |")
    return "\n".join(lines) + "\n"
