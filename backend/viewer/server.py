"""The viser viewer process (its own port; the dashboard embeds it in an iframe).

For now it serves the static scene of an empty workspace; trial replay (issue 6) adds per-client
scenes on top of this server.
"""
from __future__ import annotations

import argparse
import signal
import threading


def serve(host: str, port: int, stop: threading.Event) -> None:
    import viser

    server = viser.ViserServer(host=host, port=port, verbose=False)
    server.scene.add_grid("/workspace/grid", width=1.0, height=1.0, cell_size=0.05)
    server.scene.add_frame("/workspace/origin", axes_length=0.1, axes_radius=0.004)
    print(f"[viewer] viser on http://{host}:{port}", flush=True)
    stop.wait()
    server.stop()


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
    serve(args.host, args.port, stop)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
