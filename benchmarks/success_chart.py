"""A results file's success rates as one SVG chart: a row per method, a dot per task with its Wilson 95% interval.
Plain SVG text (no plotting library, no fonts to embed), so GitHub renders it and a test can compare it byte for
byte. Written by benchmarks/results_report.py next to the report."""
from __future__ import annotations

from fardp.eval.stats import wilson
from fardp.vocabulary.tasks import TASK_NAMES

COLOURS = dict(zip(TASK_NAMES, ("#1f77b4", "#d62728", "#2ca02c")))  # box, switch, button
LEFT, RIGHT, TOP, ROW = 250, 30, 56, 30  # px: label column, right margin, header, height of one method's row
WIDTH = 760


def _x(rate: float) -> float:
    return LEFT + rate * (WIDTH - LEFT - RIGHT)


def chart(results: dict, rows: list[str], labels: dict[str, str], tasks: list[str], columns: dict[str, str]) -> str:
    height = TOP + ROW * len(rows) + 34
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" '
           f'viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="12">',
           f'<rect width="{WIDTH}" height="{height}" fill="white"/>']
    for i, t in enumerate(tasks):  # legend
        x = LEFT + 110 * i
        out += [f'<circle cx="{x + 6}" cy="18" r="5" fill="{COLOURS[t]}"/>',
                f'<text x="{x + 16}" y="22">{columns[t]}</text>']
    out.append(f'<text x="{WIDTH - RIGHT}" y="22" text-anchor="end" fill="#555">success, Wilson 95%</text>')
    bottom = TOP + ROW * len(rows)
    for pct in range(0, 101, 20):  # grid
        x = _x(pct / 100)
        out += [f'<line x1="{x:.1f}" y1="{TOP - 8}" x2="{x:.1f}" y2="{bottom}" stroke="#ddd"/>',
                f'<text x="{x:.1f}" y="{bottom + 18}" text-anchor="middle" fill="#555">{pct}%</text>']
    for r, m in enumerate(rows):
        y0 = TOP + ROW * r
        out.append(f'<text x="{LEFT - 10}" y="{y0 + ROW / 2 + 4:.1f}" text-anchor="end">{labels[m]}</text>')
        if r:
            out.append(f'<line x1="10" y1="{y0}" x2="{WIDTH - RIGHT}" y2="{y0}" stroke="#f0f0f0"/>')
        if not any(t in results.get(m, {}) for t in tasks):
            out.append(f'<text x="{LEFT + 8}" y="{y0 + ROW / 2 + 4:.1f}" fill="#999">no cells yet</text>')
        for i, t in enumerate(tasks):
            s = results.get(m, {}).get(t)
            if not s or not s["n"]:  # no cell, or one without trials: nothing to draw
                continue
            y = y0 + 7 + i * (ROW - 14) / max(len(tasks) - 1, 1)
            lo, hi = wilson(s["k"], s["n"])
            c = COLOURS[t]
            out += [f'<line x1="{_x(lo):.1f}" y1="{y:.1f}" x2="{_x(hi):.1f}" y2="{y:.1f}" stroke="{c}" '
                    f'stroke-width="2"/>',
                    f'<circle cx="{_x(s["k"] / s["n"]):.1f}" cy="{y:.1f}" r="4" fill="{c}">'
                    f'<title>{labels[m]}, {columns[t]}: {s["k"]}/{s["n"]}</title></circle>']
    out.append("</svg>")
    return "\n".join(out) + "\n"
