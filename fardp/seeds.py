"""The evaluation seed blocks of protocol v2, named once here (docs/protocol.md).

- ``development`` 10000+: anything goes; settings are chosen here.
- ``calibration`` 20000+: tau and other run-time settings are calibrated here (``fardp calibrate``).
- ``final`` 30000-30099: the tables. Nothing is ever chosen on this block, and a final table takes its seeds
  from it and from nowhere else.
- ``confirmation`` 40000-40099: a second final block, evaluated once per frozen campaign spec.

Demonstrations use seeds below 10000 (``fardp.rigs.demos.episode_seed``), so no block overlaps the demos.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SeedBlock:
    name: str
    start: int
    size: int

    @property
    def stop(self) -> int:
        return self.start + self.size

    def __contains__(self, seed: int) -> bool:
        return self.start <= int(seed) < self.stop

    def seeds(self, n: int, start: int | None = None) -> list[int]:
        """n consecutive seeds of this block from ``start`` (default: its first); refused if they leave it."""
        first = self.start if start is None else int(start)
        seeds = list(range(first, first + int(n)))
        if n < 0 or (seeds and (seeds[0] not in self or seeds[-1] not in self)):
            raise ValueError(f"seeds {first}..{first + n - 1} are not all in the {self.name} block "
                             f"({self.start}..{self.stop - 1})")
        return seeds


DEVELOPMENT = SeedBlock("development", 10_000, 10_000)
CALIBRATION = SeedBlock("calibration", 20_000, 10_000)
FINAL = SeedBlock("final", 30_000, 100)
CONFIRMATION = SeedBlock("confirmation", 40_000, 100)  # a second final block, evaluated once per frozen spec
BLOCKS = {b.name: b for b in (DEVELOPMENT, CALIBRATION, FINAL, CONFIRMATION)}


def block_of(seed: int) -> str | None:
    """The name of the block a seed belongs to, or None (a demo seed, or beyond the blocks)."""
    return next((b.name for b in BLOCKS.values() if seed in b), None)


def refuse_final(seeds, purpose: str) -> None:
    """Choosing a setting (a tau sweep, a tuning run) must never look at the final or the confirmation block."""
    bad = [s for s in seeds if s in FINAL or s in CONFIRMATION]
    if bad:
        block = FINAL if bad[0] in FINAL else CONFIRMATION
        raise ValueError(f"{purpose} may not use the {block.name} block {block.start}..{block.stop - 1} "
                         f"(seed {bad[0]}): choose settings on the development or calibration block")
