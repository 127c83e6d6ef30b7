"""The import layers of pyproject.toml's [tool.importlinter] contracts hold (issue 24), and the contract
really catches a violation: a policy that imports the trainers fails it, and so does the robot runtime
importing the simulator (data, sim and robot are independent siblings; fardp.rigs joins them)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = shutil.which("lint-imports") or str(Path(__import__("sys").executable).with_name("lint-imports"))
pytestmark = pytest.mark.skipif(not Path(LINT).exists(),
                                reason="import-linter is not installed (pip install -e .[dev] installs it)")


def lint(root: Path) -> subprocess.CompletedProcess:
    # PYTHONPATH: the copy under test, not an installed fardp; --no-cache: a copy must not reuse this tree's graph
    return subprocess.run([LINT, "--no-cache", "--config", str(root / "pyproject.toml")], cwd=root, text=True,
                          capture_output=True, env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"}, timeout=300)


def test_the_layers_contract_is_kept():
    r = lint(ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "fardp layers KEPT" in r.stdout and "fardp never imports backend KEPT" in r.stdout
    assert "backend layers KEPT" in r.stdout


def copy_tree(tmp_path: Path) -> Path:
    dst = tmp_path / "repo"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "assets")
    for name in ("fardp", "backend"):
        shutil.copytree(ROOT / name, dst / name, ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")
    return dst


def test_a_policy_importing_training_breaks_the_contract(tmp_path):
    dst = copy_tree(tmp_path)
    # inside a function, where the loops of the old code hid: import-linter sees it all the same
    (dst / "fardp" / "policies" / "sneaky.py").write_text(
        "def load():\n    from fardp.training import loop\n    return loop\n")
    r = lint(dst)
    assert r.returncode != 0, r.stdout
    assert "fardp layers BROKEN" in r.stdout and "fardp.policies.sneaky -> fardp.training.loop" in r.stdout


@pytest.mark.parametrize("package, other, module", [("robot", "sim", "config"), ("sim", "data", "episodes"),
                                                     ("data", "robot", "base")])
def test_one_of_data_sim_robot_importing_another_breaks_the_contract(tmp_path, package, other, module):
    dst = copy_tree(tmp_path)
    (dst / "fardp" / package / "sneaky.py").write_text(
        f"def f():\n    from fardp.{other} import {module}\n    return {module}\n")
    r = lint(dst)
    assert r.returncode != 0, r.stdout
    assert "fardp layers BROKEN" in r.stdout and f"fardp.{package}.sneaky -> fardp.{other}.{module}" in r.stdout


def test_fardp_importing_backend_breaks_the_contract(tmp_path):
    dst = copy_tree(tmp_path)
    (dst / "fardp" / "geometry_extra.py").write_text("import backend\n")
    r = lint(dst)
    assert r.returncode != 0 and "fardp never imports backend BROKEN" in r.stdout, r.stdout


def test_a_trial_reaching_up_to_its_job_breaks_the_backend_contract(tmp_path):
    """Jobs make trials, so trials sit below jobs; a trial needing its job reads the row through the foreign
    key (``backend.db.referenced_row``), and importing the jobs domain instead is caught."""
    dst = copy_tree(tmp_path)
    (dst / "backend" / "trials" / "sneaky.py").write_text(
        "def f():\n    from backend.jobs.models import Job\n    return Job\n")
    r = lint(dst)
    assert r.returncode != 0 and "backend layers BROKEN" in r.stdout, r.stdout
    assert "backend.trials.sneaky -> backend.jobs.models" in r.stdout


@pytest.mark.parametrize("package", ["fardp.policies", "backend"])
def test_no_package_cycle(package):
    """No two sub-packages import each other, directly or round a longer loop, function-level imports included
    (grimp, the graph import-linter builds, reads every import statement); the breakers grimp would nominate
    are the imports to remove, so none may be left."""
    grimp = pytest.importorskip("grimp")
    graph = grimp.build_graph("fardp", "backend", include_external_packages=False, cache_dir=None)
    # the graph holds the imports inside functions (this one is, in a method of the job dispatcher)
    assert graph.direct_import_exists(importer="backend.jobs.dispatch", imported="backend.broker")
    assert graph.nominate_cycle_breakers(package) == set()
