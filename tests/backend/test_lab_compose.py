"""docker-compose.yml: the services and settings the deployment relies on. ``docker compose config``
validates it when the compose plugin exists; the structural checks run everywhere."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


def _compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_compose_structure():
    c = _compose()
    assert set(c["services"]) == {"postgres", "redis", "minio", "minio-bucket", "api", "worker-gpu", "worker-cpu",
                                  "viewer"}
    api, worker = c["services"]["api"], c["services"]["worker-gpu"]
    assert "migrate" in " ".join(api["command"]) and " api" in " ".join(api["command"])
    assert api["environment"]["FARDP_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert worker["environment"]["FARDP_BROKER_URL"].startswith("redis://")
    devices = worker["deploy"]["resources"]["reservations"]["devices"]
    assert devices[0]["driver"] == "nvidia" and "gpu" in devices[0]["capabilities"]
    assert {"pgdata", "artifacts"} <= set(c["volumes"])
    assert "artifacts:/data/artifacts" in api["volumes"]
    # workers on their queues, each with its own scratch and no volume in common; the artifacts go to MinIO
    cpu = c["services"]["worker-cpu"]
    assert worker["command"][-4:] == ["--queues", "gpu", "--concurrency", "1"] and "--queues" in cpu["command"]
    assert cpu["command"][cpu["command"].index("--queues") + 1] == "cpu" and "deploy" not in cpu
    assert not set(worker["volumes"]) & set(cpu["volumes"])
    assert all(not v.startswith("artifacts:") for v in worker["volumes"] + cpu["volumes"])
    env = worker["environment"]
    assert env["FARDP_ARTIFACT_URL"].startswith("s3://") and env["FARDP_ARTIFACT_ENDPOINT_URL"] == "http://minio:9000"
    assert "minio" in c["services"] and "FARDP_ARTIFACT_URL" in (ROOT / "docker-compose.yml").read_text()
    assert (ROOT / "Dockerfile").exists()
    # the viewer is published on the host's loopback by default and shares the ticket secret with the API
    viewer = c["services"]["viewer"]
    assert viewer["ports"] == ["${FARDP_VIEWER_PUBLISH:-127.0.0.1}:8766:8766"]
    assert "artifacts:/data/artifacts" in viewer["volumes"]


def _compose_command() -> list[str] | None:
    """``docker compose`` (the v2 plugin) if present, else Debian's ``docker-compose`` (v1, which ./lab installs)."""
    docker = shutil.which("docker")
    if docker and subprocess.run([docker, "compose", "version"], capture_output=True).returncode == 0:
        return [docker, "compose"]
    if shutil.which("docker-compose"):
        return [shutil.which("docker-compose")]
    return None


def test_docker_compose_config():
    cmd = _compose_command()
    if cmd is None:
        pytest.skip("neither the docker compose plugin nor docker-compose is installed; compose config not run")
    out = subprocess.run([*cmd, "-f", str(ROOT / "docker-compose.yml"), "config", "--quiet"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
