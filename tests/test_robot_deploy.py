"""``fardp deploy --robot sim`` against a live lab service: the trial arrives through the real-robot upload
path with its traces, as a rehearsal (a source of its own: the simulator judged it, so it never pools with
real trials and never waits in the annotation queue); an upload cut off half-way (the lab stored the trial, the
response never arrived) is retried without a duplicate; offline trials queue on disk and go up once."""
from __future__ import annotations

import shutil
import socket
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "backend"))  # the lab test helpers

from backend.migrate import upgrade  # noqa: E402
from fardp.cli import main as cli_main  # noqa: E402
from fardp.tracking import Client  # noqa: E402
from lab_helpers import Lab  # noqa: E402
from lab_server import LiveServer  # noqa: E402
from robot_fakes import write_untrained_run  # noqa: E402

TASK = "dual_button_press"


class CuttingProxy:
    """A TCP proxy in front of the lab that forwards the first upload whole to the server, then drops the
    connection before the response reaches the client: the worst moment for an upload to fail."""

    def __init__(self, target_port: int):
        self.target = target_port
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}"
        self.cut = 0  # uploads cut so far
        self.cuts_wanted = 1
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            threading.Thread(target=self._serve, args=(c,), daemon=True).start()

    def _serve(self, c):
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = c.recv(65536)
            if not chunk:
                c.close()
                return
            data += chunk
        head, _, body = data.partition(b"\r\n\r\n")
        length = next((int(l.split(b":")[1]) for l in head.split(b"\r\n") if l.lower().startswith(b"content-length")), 0)
        while len(body) < length:
            body += c.recv(65536)
        cut = head.startswith(b"POST /api/v1/trials ") and self.cut < self.cuts_wanted
        s = socket.create_connection(("127.0.0.1", self.target))
        s.sendall(head + b"\r\n\r\n" + body)
        resp = b""
        while True:  # the server closes or answers; read the whole response (Connection: close below)
            chunk = s.recv(65536)
            if not chunk:
                break
            resp += chunk
            if b"\r\n\r\n" in resp:
                h, _, b = resp.partition(b"\r\n\r\n")
                n = next((int(l.split(b":")[1]) for l in h.split(b"\r\n") if l.lower().startswith(b"content-length")), 0)
                if len(b) >= n:
                    break
        s.close()
        if cut:
            self.cut += 1
            c.close()  # the lab has stored the trial; the client never hears so
            return
        c.sendall(resp)
        c.close()


@pytest.fixture
def lab(tmp_path):
    url = f"sqlite:///{tmp_path / 'lab.sqlite'}"
    upgrade(url)
    lab = Lab(url, tmp_path / "labdata")
    with LiveServer(lab.app) as srv:
        yield lab, srv


def _deploy(run, out, lab_url, token, *extra):
    return cli_main(["deploy", "--policy", str(run), "--robot", "sim", "--task", TASK, "--trials", "1",
                     "--seconds", "1.5", "--yes", "--out", str(out), "--lab", lab_url, "--token", token, *extra])


def test_deploy_sim_uploads_a_rehearsal_trial(lab, tmp_path):
    lab, srv = lab
    run = write_untrained_run(tmp_path / "run")
    token = lab.tokens["annotator"]
    proxy = CuttingProxy(srv.port)
    out = tmp_path / "session"
    assert _deploy(run, out, proxy.url, token) == 0
    assert proxy.cut == 1  # the first upload was cut after the lab stored it ...
    c = Client(srv.url, token)
    trials = c.trials(source="rehearsal")
    assert trials["total"] == 1  # ... and the retry did not store it twice
    tr = trials["items"][0]
    assert tr["source"] == "rehearsal" and tr["task"] == TASK and tr["method"] == "fardp"
    assert c.trials(source="real")["total"] == 0 and lab.get("/annotations/queue").json()["total"] == 0
    for ch in ("sigma", "mode", "fz", "tcp_x", "cmd_x", "latency_s", "command_period_s"):
        t, v = c.trace(tr["id"], ch, raw=True)
        assert len(t) > 0, ch
    t, _ = c.trace(tr["id"], "fz", raw=True)
    assert 30 <= len(t) <= 60  # 30 Hz over ~1.5 s
    # the session folder holds the uploaded trial and its episode in the dataset format
    assert not list((out / "trials" / "pending").glob("*.json"))
    assert len(list((out / "trials" / "uploaded").glob("*.json"))) == 1
    from fardp.data.episodes import EpisodeDataset

    ep = EpisodeDataset(out / "episodes.zarr").load("ep_000000")
    assert ep.attrs["source"] == "real" and ep.attrs["trial_uid"] == tr["uid"]
    assert abs(len(ep["lowdim"].t) - 15) <= 3 and np.all(np.diff(ep["wrench"].t) > 0)


def test_offline_trials_queue_and_upload_once(lab, tmp_path):
    lab, srv = lab
    run = write_untrained_run(tmp_path / "run")
    token = lab.tokens["annotator"]
    with socket.socket() as s:  # a port nobody listens on: the lab is "offline"
        s.bind(("127.0.0.1", 0))
        dead = f"http://127.0.0.1:{s.getsockname()[1]}"
    out = tmp_path / "session"
    assert _deploy(run, out, dead, token) == 0
    pending = list((out / "trials" / "pending").glob("*.json"))
    assert len(pending) == 1
    up = ["deploy", "--upload-pending", "--out", str(out), "--lab", srv.url, "--token", token]
    assert cli_main(up) == 0
    c = Client(srv.url, token)
    assert c.trials(source="rehearsal")["total"] == 1
    # a crash between the upload and the move leaves the trial pending: sending it again is harmless
    done = next((out / "trials" / "uploaded").glob("*.json"))
    shutil.copy(done, out / "trials" / "pending" / done.name)
    shutil.copy(done.with_suffix(".npz"), out / "trials" / "pending" / done.with_suffix(".npz").name)
    assert cli_main(up) == 0
    assert c.trials(source="rehearsal")["total"] == 1
