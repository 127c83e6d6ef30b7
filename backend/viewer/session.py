"""One browser client's replay: its own scene (``client.scene``) and controls (``client.gui``), so
two users can replay different trials at the same time.

Geometry is sent once per trial (the whole path as one batch of line segments, all force arrows as
one batch); the time slider then moves only a marker and the current force arrow, and the layer
checkboxes toggle visibility instead of re-sending data.
"""
from __future__ import annotations

import logging
import threading
import time

import numpy as np

from backend.viewer.replay import MODE_COLORS, Replay, force_arrows, path_segments, static_boxes

log = logging.getLogger(__name__)
PLAY_FPS = 20.0
PANEL_POINTS = 400  # σ/force panel: enough for the eye, small enough to resend as the cursor moves
# While playing, the panel's cursor moves at most this often: each move re-sends and re-plots the whole Plotly
# figure, and at PLAY_FPS that kept a browser's main thread busy (a second client on a slow machine stopped
# answering). The 3D marker still moves at PLAY_FPS; a pause or a seek updates the cursor at once.
PANEL_PERIOD_S = 0.25


class ClientSession:
    def __init__(self, client, source, trial_id: int | None = None, grant=None, tickets=None, denied: str = ""):
        self.client = client
        self.source = source
        self.grant = grant  # None: no valid ticket, so this client gets no trial data at all
        self.tickets = tickets
        self.replay: Replay | None = None
        self.handles: dict[str, object] = {}
        self._playing = threading.Event()
        self._clock = 0.0  # playback time, seconds
        self._panel_sent = 0.0  # monotonic time of the last cursor update on the panel
        self._closed = threading.Event()
        self._lock = threading.Lock()
        if grant is None:
            self.status = client.gui.add_markdown(f"**Not signed in.** {denied or 'no valid ticket'}")
            self.panel = None
            return
        self._build_gui()
        self._player = threading.Thread(target=self._play_loop, name=f"viewer-play-{client.client_id}", daemon=True)
        self._player.start()
        if trial_id is not None:
            self.load(trial_id)

    # -- controls -------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.client.gui
        self.status = gui.add_markdown("Choose a trial id and press **Load**.")
        self.trial_input = gui.add_number("Trial id", initial_value=0, min=0, step=1)
        load = gui.add_button("Load")
        load.on_click(lambda _: self.load(int(self.trial_input.value)))
        gui.add_markdown(_legend())
        self.time = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0)
        self.time.on_update(self._on_time)
        self.play = gui.add_button("Play / pause")
        self.play.on_click(lambda _: self._toggle_play())
        self.speed = gui.add_slider("Speed", min=0.1, max=4.0, step=0.1, initial_value=1.0)
        with gui.add_folder("Layers"):
            self.layers = {name: gui.add_checkbox(label, initial_value=True) for name, label in
                           (("path", "Path (coloured by mode)"), ("forces", "Force arrows"),
                            ("geometry", "Task geometry"))}
        for name, box in self.layers.items():
            box.on_update(lambda _, n=name: self._set_visible(n))
        self.panel = None

    def _on_time(self, event) -> None:
        # While playing, the clock is the server's: a slider value coming back from the browser is an
        # echo of an older frame and would drag playback backwards.
        if event.client is not None and self._playing.is_set():
            return
        self._clock = float(self.time.value)
        self._show_time(self._clock)

    def _toggle_play(self) -> None:
        if self._playing.is_set():
            self._playing.clear()
            self._show_time(self._clock)  # the cursor catches up with the paused clock
        elif self.replay is not None:
            if float(self.time.value) >= self.time.max:
                self.time.value = self.time.min
            self._clock = float(self.time.value)
            self._playing.set()

    def _play_loop(self) -> None:
        last = time.monotonic()
        while not self._closed.is_set():
            time.sleep(1.0 / PLAY_FPS)
            now = time.monotonic()
            dt, last = now - last, now
            if not self._playing.is_set() or self.replay is None:
                continue
            self._clock = min(self._clock + dt * float(self.speed.value), self.time.max)
            self.time.value = self._clock  # fires _on_time -> _show_time
            if self._clock >= self.time.max:
                self._playing.clear()
                self._show_time(self._clock)

    def close(self) -> None:
        self._closed.set()

    # -- scene ----------------------------------------------------------------------------------
    def load(self, trial_id: int) -> None:
        if self.grant is None or (self.tickets is not None and not self.tickets.still_valid(self.grant)):
            self.status.content = "**Not signed in:** the API token behind this viewer was revoked; reload the page"
            return
        try:
            replay = self.source.load(trial_id)
        except (LookupError, ValueError) as e:
            self.status.content = f"**Cannot replay:** {e}"
            return
        except Exception as e:  # e.g. the database is not migrated yet: say so in the viewer, keep serving
            log.exception("loading trial %s for the viewer failed", trial_id)
            self.status.content = f"**Cannot replay trial {trial_id}:** {type(e).__name__}: {e}"
            return
        with self._lock:
            self._playing.clear()
            self.replay = replay
            self.trial_input.value = trial_id
            self._send_scene(replay)
            t0, t1 = (float(replay.t[0]), float(replay.t[-1])) if len(replay.t) else (0.0, 1.0)
            self.time.min, self.time.max = t0, max(t1, t0 + 1e-3)
            self.time.value = t0
            self.status.content = f"**{replay.title}** · {replay.duration:.1f} s"
            self._send_panel(replay)
            self._show_time(t0)

    def _send_scene(self, r: Replay) -> None:
        scene = self.client.scene
        for h in self.handles.values():
            h.remove()
        self.handles = {}
        points, colors = path_segments(r.path, r.mode)
        self.segment_colors = colors  # kept so that tests can compare what was sent with the mode trace
        with self.client.atomic():
            self.handles["path"] = scene.add_line_segments("/replay/path", points, colors, thickness=0.004)
            arrows = force_arrows(r.path, r.force)
            if len(arrows):
                self.handles["forces"] = scene.add_arrows("/replay/forces", arrows, (200, 40, 40),
                                                          shaft_radius=0.0015, head_radius=0.004, head_length=0.008)
            self.handles["geometry"] = scene.add_frame("/replay/geometry", show_axes=False)
            scene.add_box("/replay/geometry/table", (225, 220, 210), (1.0, 0.8, 0.04), position=(0, 0, -0.02))
            for name, centre, dims in static_boxes(r.layout):
                scene.add_box(f"/replay/geometry/{name}", (120, 130, 145), dims, position=tuple(centre))
            for key, rgb, radius in (("object_pos", (60, 170, 90), 0.012), ("contact", (230, 60, 60), 0.006),
                                     ("start", (90, 90, 90), 0.006)):
                if key in r.layout:
                    scene.add_icosphere(f"/replay/geometry/{key}", radius, rgb, position=tuple(r.layout[key]))
            self.handles["tcp"] = scene.add_icosphere("/replay/tcp", 0.008, (20, 20, 20), position=tuple(r.path[0]))
            self.handles["force_now"] = scene.add_arrows(
                "/replay/force_now", np.array([[r.path[0], r.path[0] + (0, 0, 1e-4)]], np.float32), (220, 0, 0),
                shaft_radius=0.002, head_radius=0.005, head_length=0.01)
        for name in self.layers:
            self._set_visible(name)

    def _set_visible(self, name: str) -> None:
        handle = self.handles.get(name)
        if handle is not None:
            handle.visible = bool(self.layers[name].value)

    def _send_panel(self, r: Replay) -> None:
        import plotly.graph_objects as go

        fig = go.Figure()
        step = max(1, len(r.t) // PANEL_POINTS)
        fig.add_scatter(x=r.t[::step], y=np.linalg.norm(r.force, axis=1)[::step], name="|F| (N)", yaxis="y2",
                        line=dict(color="#b03030"))
        if len(r.sigma):
            s = max(1, len(r.sigma) // PANEL_POINTS)
            fig.add_scatter(x=r.sigma_t[::s], y=r.sigma[::s], name="σ", line=dict(color="#1f4e9c"))
            if r.tau is not None:  # the threshold the trial ran with, as the trial page draws it
                fig.add_scatter(x=[r.sigma_t[0], r.sigma_t[-1]], y=[r.tau, r.tau], name=f"τ = {r.tau:g}",
                                mode="lines", line=dict(color="#b03030", dash="dash"))
        fig.update_layout(margin=dict(l=30, r=30, t=10, b=30), height=220, showlegend=True,
                          legend=dict(orientation="h"), yaxis=dict(title="σ"),
                          yaxis2=dict(title="|F|", overlaying="y", side="right"))
        self.figure = fig
        if self.panel is None:
            self.panel = self.client.gui.add_plotly(fig, aspect=1.6)
        else:
            self.panel.figure = fig

    def _show_time(self, t: float) -> None:
        r = self.replay
        if r is None or not len(r.t):
            return
        i = r.index_at(t)
        self.handles["tcp"].position = tuple(float(x) for x in r.path[i])
        vec = r.force[i] * 0.01
        if np.linalg.norm(vec) < 1e-4:  # a zero-length arrow has no direction to draw
            vec = np.array([0.0, 0.0, 1e-4])
        self.handles["force_now"].points = np.stack([r.path[i], r.path[i] + vec])[None].astype(np.float32)
        now = time.monotonic()
        if self.panel is not None and (not self._playing.is_set() or now - self._panel_sent >= PANEL_PERIOD_S):
            # the cursor on the σ/force panel follows the slider
            self._panel_sent = now
            self.figure.layout.shapes = [dict(type="line", x0=t, x1=t, y0=0, y1=1, yref="paper",
                                              line=dict(color="#333", width=1))]
            self.panel.figure = self.figure


def _legend() -> str:
    def swatch(rgb):
        return f"<span style='color:rgb{rgb}'>■</span>"

    return (f"{swatch(MODE_COLORS[0])} mode l (low-frequency sampler) &nbsp; "
            f"{swatch(MODE_COLORS[1])} mode h (high-frequency distilled) &nbsp; "
            "<span style='color:rgb(200,40,40)'>➔</span> force")
