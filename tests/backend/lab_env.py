"""Which optional backends the lab tests can use (``.ci/run`` sets both variables)."""
import os

POSTGRES_URL = os.environ.get("FARDP_TEST_POSTGRES_URL")
REDIS_URL = os.environ.get("FARDP_TEST_REDIS_URL")
NO_POSTGRES = "FARDP_TEST_POSTGRES_URL is not set (.ci/run sets it); PostgreSQL variant not run"
NO_REDIS = "FARDP_TEST_REDIS_URL is not set (.ci/run sets it); Redis variant not run"
