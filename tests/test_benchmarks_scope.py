"""benchmarks/ measures things; it does not run the re-test. The re-test is a lab campaign
(``fardp-lab campaign submit campaigns/retest_v4.yaml``): the lab expands it into jobs, resumes any half-trained
network from its job's stored checkpoint on any worker, and reports its tables and verdicts. These tests fail if
campaign logic grows back in benchmarks/ (the retired scripts, or a module that trains or evaluates the tables'
rows), if benchmarks/ modules import each other in a cycle again (paper_tables <-> training_handover was one), or
if the library or the lab comes to depend on a benchmark script."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"

# retired with issue 41: the campaign (and the lab's stored checkpoints) do what they did
RETIRED = ("paper_tables.py", "training_handover.py", "committed_policies.py")
# a module that imports one of these trains or evaluates policies...
RUNS_POLICIES = ("fardp.pipeline", "fardp.eval.evaluate", "fardp.commands.calibrate", "fardp.commands.eval")
# ...and one that imports one of these knows the tables' cells: rows and labels, campaign specs, results files
KNOWS_THE_TABLES = ("fardp.eval.tables", "fardp.eval.results_file", "fardp.eval.verdicts", "fardp.campaign",
                    "backend.campaigns", "backend.experiments.campaign")
# the blocks cells are reported on: only a campaign evaluates there
REPORTING_BLOCKS = {("fardp.seeds", "FINAL"), ("fardp.seeds", "CONFIRMATION")}


def bench_modules() -> dict[str, Path]:
    """Module name (``benchmarks.studies.dev_evals``) -> file, for every Python file under benchmarks/."""
    return {".".join(p.relative_to(ROOT).with_suffix("").parts): p for p in sorted(BENCH.rglob("*.py"))
            if "__pycache__" not in p.parts}


def imports(path: Path) -> set[tuple[str, str | None]]:
    """(module, name) of every import in a file, function-local ones included (``import a.b``: (a.b, None))."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {(a.name, None) for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out |= {(node.module, a.name) for a in node.names} | {(node.module, None)}
    return out


def _under(module: str, packages) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def bench_graph() -> dict[str, set[str]]:
    """benchmarks module -> the benchmarks modules it imports (``from benchmarks import x`` counts as x)."""
    mods = bench_modules()
    graph = {}
    for name, path in mods.items():
        deps = set()
        for module, imported in imports(path):
            for target in (module, f"{module}.{imported}" if imported else None):
                if target in mods and target != name:
                    deps.add(target)
        graph[name] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every import cycle, each once (as the path that closes it)."""
    found, state = [], {}

    def visit(node, path):
        state[node] = "open"
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                found.append(path[path.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, path + [dep])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return found


def test_the_retired_campaign_scripts_stay_retired():
    assert not [name for name in RETIRED if (BENCH / name).exists()]


def test_benchmarks_import_each_other_without_a_cycle():
    graph = bench_graph()
    assert "benchmarks.success_chart" in graph["benchmarks.results_report"]  # the graph sees real imports
    assert cycles(graph) == []


def test_a_cycle_is_caught():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]


def test_no_benchmark_trains_or_evaluates_the_tables_cells():
    """Running the rows of the tables (on their blocks) is the lab's campaign: a benchmark may train and evaluate,
    or read the tables' committed cells (results_report.py), never both."""
    offenders = []
    for name, path in bench_modules().items():
        found = imports(path)
        runs = any(_under(m, RUNS_POLICIES) for m, _ in found)
        knows = [m for m, _ in found if _under(m, KNOWS_THE_TABLES)] + [f"{m}.{n}" for m, n in found
                                                                          if (m, n) in REPORTING_BLOCKS]
        if runs and knows:
            offenders.append(f"{name}: runs policies and imports {', '.join(sorted(set(knows)))}")
    assert not offenders, "campaign logic in benchmarks/ (make it a campaign of the lab):\n" + "\n".join(offenders)


@pytest.mark.parametrize("source, expected", [
    ("from fardp.pipeline import run_pipeline\nfrom fardp.eval.tables import all_rows\n", True),
    ("def main():\n    from fardp.eval.evaluate import evaluate\n    from fardp.seeds import FINAL\n", True),
    ("from fardp.eval.evaluate import evaluate\nfrom fardp.seeds import DEVELOPMENT\n", False),
    ("from fardp.eval.tables import LABELS\nfrom fardp.eval.trial_rows import read_cell\n", False),
])
def test_the_campaign_logic_rule_sees_what_it_should(tmp_path, source, expected):
    path = tmp_path / "m.py"
    path.write_text(source)
    found = imports(path)
    runs = any(_under(m, RUNS_POLICIES) for m, _ in found)
    knows = any(_under(m, KNOWS_THE_TABLES) for m, _ in found) or bool(found & REPORTING_BLOCKS)
    assert (runs and knows) == expected


def test_the_library_and_the_lab_never_import_a_benchmark():
    users = [f"{p.relative_to(ROOT)}: {m}" for top in ("fardp", "backend") for p in sorted((ROOT / top).rglob("*.py"))
             for m, _ in imports(p) if _under(m, ("benchmarks",))]
    assert not users, "\n".join(users)
