"""Run one benchmark at two commits, side by side, and print the ratio of every number it reports.

A refactor must not move the throughput and latency figures (issue 24). Figures measured on different days
on a shared 2-core machine differ by more than any refactor should, so both commits are measured in the
same run, interleaved (A B A B ...), each round pinned to the same core, and the medians over rounds
compared. Each commit gets a detached worktree of its own in a temporary folder, imported through
PYTHONPATH, so the benchmark script and the library always come from the same commit.

    python benchmarks/before_after.py BASE HEAD -- benchmarks/inference_latency.py --repeats 3
    python benchmarks/before_after.py e1abf68 main --rounds 5 -- benchmarks/train_throughput.py --steps 30

Prints one JSON line: per numeric field of the benchmark's last JSON line, the median at each commit and
HEAD / BASE. Ratios near 1 (within the spread printed beside them) mean "unchanged within noise".
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from tqdm import tqdm

REPO = Path(__file__).resolve().parents[1]


def numeric_fields(obj, prefix: str = "") -> dict[str, float]:
    """Flatten a JSON object to {dotted.key: number}; booleans and strings are not figures."""
    out: dict[str, float] = {}
    if isinstance(obj, dict):
        for key, value in obj.items():
            out.update(numeric_fields(value, f"{prefix}{key}."))
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        out[prefix[:-1]] = float(obj)
    return out


def last_json_line(text: str) -> dict:
    for line in reversed(text.strip().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            return json.loads(line)
    raise ValueError("the benchmark printed no JSON line:\n" + text[-2000:])


def run_once(tree: Path, script: list[str], core: int | None) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, *script]
    if core is not None and shutil.which("taskset"):
        cmd = ["taskset", "-c", str(core), *cmd]
    done = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed in {tree}:\n{done.stderr[-3000:]}")
    return numeric_fields(last_json_line(done.stdout))


def compare(base: dict[str, list[float]], head: dict[str, list[float]]) -> dict:
    rows = {}
    for key in sorted(set(base) & set(head)):
        b, h = statistics.median(base[key]), statistics.median(head[key])
        spread = (max(base[key]) - min(base[key])) / abs(b) if b else None
        rows[key] = {"base": b, "head": h, "head_over_base": h / b if b else None,
                     "base_spread": spread}
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(usage="%(prog)s BASE HEAD [options] -- SCRIPT [ARGS...]",
                                 description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("base", help="the commit before (any git ref)")
    ap.add_argument("head", help="the commit after (any git ref)")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved runs per commit; medians over them [3]")
    ap.add_argument("--core", type=int, default=1, help="CPU core both commits run on (taskset); -1: no pinning [1]")
    ap.add_argument("--repo", type=Path, default=REPO, help="the git repository the commits are in [this one]")
    argv = sys.argv[1:] if argv is None else list(argv)
    # Everything after "--" is the benchmark's own command line (argparse's REMAINDER would also swallow
    # this script's options when they follow the two commits).
    split = argv.index("--") if "--" in argv else len(argv)
    args, script = ap.parse_args(argv[:split]), argv[split + 1:]
    if not script:
        ap.error("name the benchmark after --, e.g. -- benchmarks/inference_latency.py")
    shas = {}
    for name in ("base", "head"):
        ref = getattr(args, name)
        got = subprocess.run(["git", "rev-parse", "--verify", f"{ref}^{{commit}}"], cwd=args.repo,
                             capture_output=True, text=True)
        if got.returncode:
            ap.error(f"{name} {ref!r} is not a commit of {args.repo}")
        shas[name] = got.stdout.strip()
    core = None if args.core < 0 else args.core
    with tempfile.TemporaryDirectory(prefix="before_after_") as tmp:
        trees = {}
        for name, sha in shas.items():
            trees[name] = Path(tmp) / name
            subprocess.run(["git", "worktree", "add", "--detach", "-q", str(trees[name]), sha], cwd=args.repo,
                           check=True)
        try:
            results = {"base": {}, "head": {}}
            for _ in tqdm(range(args.rounds), desc="rounds (base, head)", file=sys.stderr):
                for name in ("base", "head"):
                    for key, value in run_once(trees[name], script, core).items():
                        results[name].setdefault(key, []).append(value)
        finally:
            for tree in trees.values():
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=args.repo)
    print(json.dumps({"benchmark": " ".join(script), "base": shas["base"][:10], "head": shas["head"][:10],
                      "rounds": args.rounds, "core": core, "fields": compare(results["base"], results["head"])}))


if __name__ == "__main__":
    main()
