"""benchmarks/before_after.py measures each commit's own code: a figure that doubles between commits reads 2.0."""
import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "before_after.py"


def _commit(repo: Path, value: float) -> str:
    (repo / "bench.py").write_text(f'import json, mylib\nprint("noise")\nprint(json.dumps({{"x": mylib.X, "nested": {{"y": 3}}, "name": "n"}}))\n')
    (repo / "mylib.py").write_text(f"X = {value}\n")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(repo)]
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", f"x={value}"], check=True)
    return subprocess.run([*git, "rev-parse", "HEAD"], check=True, capture_output=True, text=True).stdout.strip()


def test_each_commit_runs_its_own_library_and_the_ratio_is_head_over_base(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    base, head = _commit(repo, 1.5), _commit(repo, 3.0)
    out = subprocess.run([sys.executable, str(BENCH), base, head, "--repo", str(repo), "--rounds", "2", "--core", "-1",
                          "--", "bench.py"], check=True, capture_output=True, text=True).stdout
    fields = json.loads(out.strip().splitlines()[-1])["fields"]
    assert fields["x"]["base"] == 1.5 and fields["x"]["head"] == 3.0 and fields["x"]["head_over_base"] == 2.0
    assert fields["nested.y"]["head_over_base"] == 1.0 and "name" not in fields
    assert subprocess.run(["git", "-C", str(repo), "worktree", "list"], capture_output=True,
                          text=True).stdout.count("\n") == 1  # the temporary worktrees are gone


def test_a_ref_that_is_not_a_commit_is_refused_by_name(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    base = _commit(repo, 1.0)
    done = subprocess.run([sys.executable, str(BENCH), base, "no-such-ref", "--repo", str(repo), "--", "bench.py"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "head 'no-such-ref' is not a commit" in done.stderr
