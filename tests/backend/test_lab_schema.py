"""Models and Alembic revisions agree on SQLite and PostgreSQL; statistics and downsampling."""
from __future__ import annotations

import numpy as np
import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext

from backend.db import make_engine
from backend.models import Base
from fardp.eval.stats import fisher_exact, wilson
from backend.trials.downsample import minmax_indices


def test_migrations_match_models(db_url):
    """``alembic upgrade head`` (run by the fixture) yields exactly the models' schema."""
    engine = make_engine(db_url)
    with engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True})
        diff = compare_metadata(ctx, Base.metadata)
    engine.dispose()
    assert diff == [], f"models and migrations differ; add a revision: {diff}"


@pytest.mark.parametrize("k,n,lo,hi", [
    (18, 20, 0.698963, 0.972132), (10, 20, 0.299298, 0.700702), (0, 20, 0.0, 0.161125), (20, 20, 0.838875, 1.0),
])
def test_wilson_known_values(k, n, lo, hi):
    got = wilson(k, n)
    assert got == pytest.approx((lo, hi), abs=1e-5)


def test_fisher_known_values():
    # reference values from the hypergeometric sum written out with math.comb
    assert fisher_exact(18, 20, 10, 20) == pytest.approx(0.0138141, abs=1e-6)
    assert fisher_exact(3, 10, 3, 10) == pytest.approx(1.0)
    assert fisher_exact(10, 10, 0, 10) == pytest.approx(1.0825e-05, rel=1e-3)


@pytest.mark.parametrize("n,points", [(900, 100), (10_001, 257), (5, 100), (1000, 2)])
def test_downsampling_keeps_min_and_max(n, points):
    rng = np.random.default_rng(n)
    v = rng.normal(size=n)
    v[n // 3] = 50.0  # a contact spike must survive
    v[n // 2] = -50.0
    keep = minmax_indices(v, points)
    assert len(keep) <= max(points, 1) and np.all(np.diff(keep) > 0)
    assert v[keep].max() == v.max() and v[keep].min() == v.min()
    if n > points:  # every bucket's extremes are kept, so local peaks survive too
        buckets = np.array_split(np.arange(n), max(points // 2, 1))
        assert all(np.argmax(v[b]) + b[0] in keep for b in buckets[:5])
