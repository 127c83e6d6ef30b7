"""Loads a trial's replay straight from the lab database (the viewer runs beside the API and
shares its settings), so the viewer needs no token and the browser sends no data to it."""
from __future__ import annotations

from backend.trials import service as trials
from backend.viewer.replay import FORCE_CHANNELS, PATH_CHANNELS, Replay, build

REPLAY_CHANNELS = PATH_CHANNELS + FORCE_CHANNELS + ("mode", "sigma")


class TrialSource:
    def __init__(self, session_factory):
        self.session_factory = session_factory

    def load(self, trial_id: int) -> Replay:
        """The replay of a trial; LookupError if the trial does not exist, ValueError if it has no path."""
        from backend.errors import NotFound

        with self.session_factory() as session:
            try:
                trial = trials.get(session, trial_id)
            except NotFound:
                raise LookupError(f"trial {trial_id} not found") from None
            present = {c["channel"] for c in trials.channels(session, trial_id)}
            channels = {}
            for name in REPLAY_CHANNELS:
                if name in present:
                    t, v, _ = trials.read_channel(session, trial_id, name, None)
                    channels[name] = (t, v)
            title = f"trial {trial.id}: {trial.method} on {trial.task} ({trial.source}, {trial.eff_outcome})"
            layout = (trial.info or {}).get("layout") or {}
            tau = trial.tau  # settled at ingest (backend.config_key.tau_of): the τ the trial ran with
        return build(trial_id, title, channels, layout, tau)

    @classmethod
    def from_settings(cls, settings) -> "TrialSource":
        from backend.db import make_engine, make_session_factory

        engine = make_engine(settings.resolved_database_url, settings.sqlite_busy_timeout_ms)
        return cls(make_session_factory(engine))
