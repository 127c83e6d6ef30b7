"""The thread policy (fardp.threads): a process takes its torch threads from the cores it is given, and every
fardp command and worker stage runs with the threads it decides and the passive OpenMP wait policy."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fardp import threads
from fardp.data.synthetic import write_two_mode_dataset


def test_a_one_core_affinity_mask_gives_one_thread_whatever_the_config_asks():
    assert threads.usable_cores(affinity=1, quota=None, root=Path("/nonexistent")) == 1
    assert threads.decide_threads(2, cores=1) == 1
    assert threads.decide_threads(None, cores=1) == 1


def test_the_cgroup_quota_caps_the_cores(tmp_path):
    (tmp_path / "cpu.max").write_text("150000 100000\n")  # cgroup v2: 1.5 cores
    assert threads.cgroup_cpu_limit(tmp_path) == 1.5
    assert threads.usable_cores(affinity=8, root=tmp_path) == 1  # a thread on half a core stalls its barrier
    (tmp_path / "cpu.max").write_text("400000 100000\n")
    assert threads.usable_cores(affinity=8, root=tmp_path) == 4
    assert threads.usable_cores(affinity=2, root=tmp_path) == 2  # the mask is the tighter one
    (tmp_path / "cpu.max").write_text("max 100000\n")
    assert threads.cgroup_cpu_limit(tmp_path) is None and threads.usable_cores(affinity=8, root=tmp_path) == 8
    v1 = tmp_path / "v1"
    (v1 / "cpu").mkdir(parents=True)
    (v1 / "cpu" / "cpu.cfs_quota_us").write_text("300000\n")
    (v1 / "cpu" / "cpu.cfs_period_us").write_text("100000\n")
    assert threads.usable_cores(affinity=16, root=v1) == 3
    (v1 / "cpu" / "cpu.cfs_quota_us").write_text("-1\n")  # v1's "no limit"
    assert threads.cgroup_cpu_limit(v1) is None


def test_an_explicit_request_is_capped_at_the_share_of_usable_cores():
    assert threads.decide_threads(None, explicit=8, cores=2) == 2
    assert threads.decide_threads(1, explicit=2, cores=4) == 2  # the process's --threads replaces the config's
    assert threads.decide_threads(8, cores=4) == 4
    assert threads.decide_threads(2, cores=2, concurrency=2) == 1  # two pool processes share two cores
    assert threads.decide_threads(None, cores=8, concurrency=3) == 2
    env = {threads.THREADS_ENV: "3", threads.CONCURRENCY_ENV: "1"}
    assert threads.threads_for(1, env) == min(3, threads.usable_cores())


def test_configure_process_sets_the_passive_wait_policy_and_keeps_a_chosen_one():
    env: dict = {}
    n = threads.configure_process(threads=1, concurrency=2, environ=env)
    assert n == 1 and env["OMP_WAIT_POLICY"] == "PASSIVE" and env["OMP_NUM_THREADS"] == "1"
    assert env[threads.THREADS_ENV] == "1" and env[threads.CONCURRENCY_ENV] == "2"
    env = {"OMP_WAIT_POLICY": "ACTIVE"}
    threads.configure_process(environ=env)
    assert env["OMP_WAIT_POLICY"] == "ACTIVE"


# Runs the real `fardp train stage1` in a fresh interpreter, then reports what torch ran with.
PROBE = """
import json, os, sys
from fardp.cli import main
before = "torch" in sys.modules
rc = main(sys.argv[1:])
import torch
print(json.dumps({"rc": rc, "torch_before_cli": before, "num_threads": torch.get_num_threads(),
                  "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY")}))
"""


def _run_cli(args: list[str], cpus: set[int] | None = None) -> tuple[dict, dict]:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OMP_WAIT_POLICY", "FARDP_THREADS")}
    r = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True, timeout=300, env=env,
                       preexec_fn=(lambda: os.sched_setaffinity(0, cpus)) if cpus else None)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.strip().splitlines()
    return json.loads(lines[-2]), json.loads(lines[-1])  # the command's summary, then the probe's


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_two_mode_dataset(tmp_path_factory.mktemp("syn") / "d.zarr", episodes=4, seconds=3.0)


def _train(data, out, *extra):
    return ["train", "stage1", "--config", "tiny", "--data", str(data), "--out", str(out), "--quiet",
            "stage1.steps=2", "stage1.log_every=1", "stage1.optim.threads=2", *extra]


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs Linux CPU affinity")
def test_a_cli_training_on_one_core_runs_one_thread_with_the_passive_wait_policy(data, tmp_path):
    summary, probe = _run_cli(_train(data, tmp_path / "a"), cpus={min(os.sched_getaffinity(0))})
    assert probe["rc"] == 0 and not probe["torch_before_cli"]  # the policy was set before libgomp loaded
    assert probe["omp_wait_policy"] == "PASSIVE"
    assert probe["num_threads"] == 1 and summary["final"]["threads"] == 1  # the config asked for 2


def test_the_cli_threads_option_replaces_the_config_threads(data, tmp_path):
    summary, probe = _run_cli(["--threads", "1", *_train(data, tmp_path / "b")])
    assert summary["final"]["threads"] == 1 and probe["num_threads"] == 1
    if threads.usable_cores() >= 2:  # without it, the config's 2 on a machine that has them
        summary, probe = _run_cli(_train(data, tmp_path / "c"))
        assert summary["final"]["threads"] == 2 and probe["num_threads"] == 2
