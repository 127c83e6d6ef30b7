"""The installed versions of the packages that decide the numbers (simulator, tensors, statistics) are exactly
the ones in configs/constraints.txt, which ./lab installs with; a drifted install fails here before a committed
cell can silently stop replaying."""
from __future__ import annotations

import re
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "configs" / "constraints.txt"
PIN = re.compile(r"^([A-Za-z0-9_.-]+)==([^\s#;]+)")


def pins() -> dict[str, str]:
    out = {}
    for line in CONSTRAINTS.read_text().splitlines():
        m = PIN.match(line.strip())
        if m:
            out[m.group(1)] = m.group(2)
    return out


def local_version_dropped(v: str) -> str:
    return v.split("+", 1)[0]  # torch's CPU wheel says 2.13.0+cpu; pip's `==2.13.0` accepts it


def test_the_constraints_pin_the_numerics_packages():
    assert {"torch", "mujoco", "numpy"} <= set(pins())


def test_installed_versions_are_the_pinned_ones():
    drift = {}
    for name, pinned in pins().items():
        try:
            got = local_version_dropped(version(name))
        except PackageNotFoundError:
            got = None
        if got != pinned:
            drift[name] = (got, pinned)
    assert not drift, ("installed (got, pinned) differ from configs/constraints.txt: "
                       f"{drift}; run ./lab setup, or change the pin and replay the committed cells")


def test_lab_installs_under_the_constraints():
    lab = (ROOT / "lab").read_text()
    assert "CONSTRAINTS=configs/constraints.txt" in lab
    assert lab.count('-c "$CONSTRAINTS"') >= 2  # torch and the project both
