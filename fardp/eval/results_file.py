"""A committed results file of the re-test (``benchmarks/results/retest_v4.json`` and its predecessors), read as
it is: its protocol header, ``results`` (row -> task -> the cell's summary: k, n, lanes, latency medians, commit,
``trials_file``) and, for the cells that keep one, the per-trial JSONL beside it (``fardp.eval.trial_rows``).

The files are made by the lab's campaigns now (``fardp-lab campaign submit campaigns/retest_v4.yaml``); the
committed ones are records, read here for docs/results.md's generated block (``benchmarks/results_report.py``)
and for the verdicts of the older protocol-v1 files. Reading only: nothing here trains, evaluates or merges.
The lab's import (``backend.experiments.campaign``) checks the same files more strictly, as untrusted input.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path


@dataclass
class ResultsFile:
    path: Path
    data: dict

    @classmethod
    def read(cls, path: str | Path) -> "ResultsFile":
        path = Path(path)
        return cls(path, json.loads(path.read_text(encoding="utf-8")))

    @property
    def results(self) -> dict:
        return self.data["results"]

    def trials_path(self, summary: dict) -> Path | None:
        """Where a cell's per-trial JSONL is (relative to the file's folder); None for a k/n-only cell (v1)."""
        f = summary.get("trials_file")
        return self.path.parent / f if f else None

    def cells(self, tasks) -> dict:
        """(row, task) -> ``fardp.eval.verdicts.Cell`` of every cell on ``tasks``, with its per-trial rows where
        the file keeps them (a v1 file keeps k/n only, and its paired tests are unavailable)."""
        from fardp.eval.trial_rows import read_cell
        from fardp.eval.verdicts import Cell

        out = {}
        for row, by_task in self.results.items():
            for task, s in by_task.items():
                if task not in tasks:
                    continue
                trials = self.trials_path(s)
                rows = read_cell(trials)[1] if trials is not None and trials.exists() else None
                out[(row, task)] = Cell(k=s["k"], n=s["n"], lanes=s.get("lanes") or {}, rows=rows)
        return out

    def verdicts(self, tasks) -> str:
        """The verdict report of the file's cells on ``tasks`` (``fardp.eval.tables.verdict_report``)."""
        from fardp.eval.tables import verdict_report

        return verdict_report(self.cells(tasks))
