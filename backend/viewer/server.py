"""The viser viewer process (its own port; the dashboard embeds it in an iframe).

Each browser client gets its own :class:`ClientSession`. The dashboard's iframe connects with
``?websocket=ws://HOST:PORT/trial/<id>``: viser's client opens its websocket on that path, and the
server reads the trial id from it, so the trial page shows its own trial without any extra round
trip. A client that opens the viewer plainly picks a trial in the viewer's own controls.
"""
from __future__ import annotations

import argparse
import re
import signal
import threading

TRIAL_PATH = re.compile(r"/trial/(\d+)")


def trial_id_of(server, client) -> int | None:
    """The trial named in the client's websocket path, if any."""
    # viser keeps the websocket connections in its (private) infra server; without them we fall back
    # to the per-client trial chooser, so a viser upgrade that moves them degrades, not breaks.
    conns = getattr(getattr(server, "_websock_server", None), "_live_connections", {})
    conn = conns.get(client.client_id)
    path = getattr(getattr(conn, "request", None), "path", "") or ""
    m = TRIAL_PATH.search(path)
    return int(m.group(1)) if m else None


class Viewer:
    """A running viser server with one replay session per connected client."""

    def __init__(self, host: str, port: int, source):
        import viser

        from backend.viewer.session import ClientSession

        self.source = source
        self.sessions: dict[int, ClientSession] = {}
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("/workspace/grid", width=1.0, height=1.0, cell_size=0.05)
        self.server.scene.add_frame("/workspace/origin", axes_length=0.04, axes_radius=0.0015)

        @self.server.on_client_connect
        def _(client):
            client.camera.position = (-0.32, -0.34, 0.5)
            client.camera.look_at = (-0.06, 0.0, 0.03)
            self.sessions[client.client_id] = ClientSession(client, source, trial_id_of(self.server, client))

        @self.server.on_client_disconnect
        def _(client):
            session = self.sessions.pop(client.client_id, None)
            if session is not None:
                session.close()

    @property
    def port(self) -> int:
        return self.server.get_port()

    def stop(self) -> None:
        for session in list(self.sessions.values()):
            session.close()
        self.server.stop()


def serve(host: str, port: int, stop: threading.Event, settings=None) -> None:
    from backend.settings import get_settings
    from backend.viewer.source import TrialSource

    viewer = Viewer(host, port, TrialSource.from_settings(settings or get_settings()))
    print(f"[viewer] viser on http://{host}:{viewer.port}", flush=True)
    stop.wait()
    viewer.stop()


def main(argv: list[str] | None = None) -> int:
    from backend.settings import get_settings

    s = get_settings()
    parser = argparse.ArgumentParser(description="fardp lab 3D viewer (viser)")
    parser.add_argument("--host", default=s.api_host)
    parser.add_argument("--port", type=int, default=s.viewer_port)
    args = parser.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    serve(args.host, args.port, stop, s)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
