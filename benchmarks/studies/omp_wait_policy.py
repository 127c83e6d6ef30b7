"""Which OpenMP wait settings this torch build honours, on a training-like step (issue 46).

Each setting runs in a fresh interpreter (libgomp reads its environment once, when torch loads it): six
Linear(256) layers on a batch of 1024, forward, backward and an AdamW step, for a few seconds; prints one JSON
line of steps/s per setting. Run it beside a busy core (``--neighbour`` starts a spinning process on the last
core) to see what a neighbour costs under each. torch 2.13's CPU wheel uses GNU OpenMP (libgomp):
``OMP_WAIT_POLICY`` and ``GOMP_SPINCOUNT`` apply, Intel's ``KMP_BLOCKTIME`` does not.

    python benchmarks/studies/omp_wait_policy.py [--seconds 4] [--neighbour]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

STEP = """
import sys, time, torch
torch.set_num_threads(int(sys.argv[1]))
m = torch.nn.Sequential(*[torch.nn.Linear(256, 256) for _ in range(6)])
x = torch.randn(1024, 256)
opt = torch.optim.AdamW(m.parameters())
def step():
    opt.zero_grad(); m(x).square().mean().backward(); opt.step()
for _ in range(5):
    step()
t, n = time.perf_counter(), 0
while time.perf_counter() - t < float(sys.argv[2]):
    step(); n += 1
print(n / (time.perf_counter() - t))
"""
SPIN = "import os, sys\nos.sched_setaffinity(0, {int(sys.argv[1])})\nwhile True:\n    pass\n"
SETTINGS = {  # name: (threads, environment)
    "2 threads, libgomp default": (2, {}),
    "2 threads, OMP_WAIT_POLICY=ACTIVE": (2, {"OMP_WAIT_POLICY": "ACTIVE"}),
    "2 threads, GOMP_SPINCOUNT=0": (2, {"GOMP_SPINCOUNT": "0"}),
    "2 threads, OMP_WAIT_POLICY=PASSIVE": (2, {"OMP_WAIT_POLICY": "PASSIVE"}),
    "1 thread": (1, {}),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--neighbour", action="store_true", help="a process spinning on the last core meanwhile")
    args = ap.parse_args()
    base = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "OMP_NUM_THREADS")}
    spin = subprocess.Popen([sys.executable, "-c", SPIN, str(max(os.sched_getaffinity(0)))]) if args.neighbour else None
    out = {"benchmark": "omp_wait_policy", "neighbour": args.neighbour, "load_1min": os.getloadavg()[0]}
    try:
        for name, (n, env) in SETTINGS.items():
            r = subprocess.run([sys.executable, "-c", STEP, str(n), str(args.seconds)], env={**base, **env},
                               capture_output=True, text=True, check=True)
            out[name] = round(float(r.stdout.strip()), 2)
    finally:
        if spin is not None:
            spin.kill()
            spin.wait()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
