"""The viser viewer process (its own port; the dashboard embeds it in an iframe).

Each browser client gets its own :class:`ClientSession`. The dashboard's iframe connects with
``?websocket=ws://HOST:PORT/trial/<id>?ticket=<ticket>``: viser's client opens its websocket on that
path, and the server reads the trial id and the ticket from it (``backend.auth.tickets``). A client
without a valid ticket gets a message and no trial data; one with a ticket replays its trial and may load
others (its role reads every trial) while the token behind the ticket stays live.
"""
from __future__ import annotations

import argparse
import re
import signal
import threading
from urllib.parse import parse_qs, urlsplit

TRIAL_PATH = re.compile(r"/trial/(\d+)")


def request_path(server, client) -> str:
    # viser keeps the websocket connections in its (private) infra server; if a viser upgrade moves them,
    # no client has a ticket and the viewer refuses everyone: it fails closed.
    conns = getattr(getattr(server, "_websock_server", None), "_live_connections", {})
    conn = conns.get(client.client_id)
    return getattr(getattr(conn, "request", None), "path", "") or ""


def trial_and_ticket(path: str) -> tuple[int | None, str | None]:
    """The trial and the ticket named in a websocket path ``/trial/<id>?ticket=...``."""
    parts = urlsplit(path)
    m = TRIAL_PATH.search(parts.path)
    ticket = (parse_qs(parts.query).get("ticket") or [None])[0]
    return (int(m.group(1)) if m else None), ticket


class Viewer:
    """A running viser server with one replay session per connected client."""

    def __init__(self, host: str, port: int, source, tickets):
        import viser

        from backend.viewer.session import ClientSession

        self.source = source
        self.tickets = tickets
        self.sessions: dict[int, ClientSession] = {}
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("/workspace/grid", width=1.0, height=1.0, cell_size=0.05)
        self.server.scene.add_frame("/workspace/origin", axes_length=0.04, axes_radius=0.0015)

        @self.server.on_client_connect
        def _(client):
            client.camera.position = (-0.32, -0.34, 0.5)
            client.camera.look_at = (-0.06, 0.0, 0.03)
            trial_id, ticket = trial_and_ticket(request_path(self.server, client))
            grant, why = tickets.check(ticket)
            if grant is not None and trial_id is not None and grant.trial_id != trial_id:
                grant, why = None, "this ticket is for another trial"
            self.sessions[client.client_id] = ClientSession(client, source, grant.trial_id if grant else None,
                                                            grant=grant, tickets=tickets, denied=why)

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
    from backend.auth.tickets import TicketChecker

    settings = settings or get_settings()
    source = TrialSource.from_settings(settings)
    viewer = Viewer(host, port, source, TicketChecker(settings, source.session_factory))
    print(f"[viewer] viser on http://{host}:{viewer.port}", flush=True)
    stop.wait()
    viewer.stop()


def main(argv: list[str] | None = None) -> int:
    from backend.settings import get_settings

    s = get_settings()
    parser = argparse.ArgumentParser(description="fardp lab 3D viewer (viser)")
    parser.add_argument("--host", default=s.viewer_host)
    parser.add_argument("--port", type=int, default=s.viewer_port)
    args = parser.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    serve(args.host, args.port, stop, s)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
