"""Multi-rate episode recorder: collect samples per stream as they arrive, each with its own timestamp,
then write the episode whole through :class:`fardp.data.episodes.EpisodeDatasetWriter`.

It sits on the ground floor, below the independent data, sim and robot layers, because the simulator and
the robot runtime both feed it while only the data layer knows the dataset format: it holds samples in
memory and hands :meth:`streams` to whatever writer it is given (anything with ``write_episode``).

The simulator feeds it from its control loop; a real-robot runtime feeds it from its sensor callbacks
(camera frames at 10 Hz, F/T at 30 Hz, TCP pose, commanded targets) on its own clock::

    rec = MultiRateRecorder()
    rec.add("wrench", t, wrench6)           # any stream of fardp.data.episodes.STREAM_SHAPES
    rec.add("rgb_wrist", t, frame)
    rec.write(writer, attrs={"seed": 0, "lane": "left", "success": True, "source": "real"})

Samples whose timestamp does not increase are dropped (a duplicated callback must not break an episode);
``dropped`` counts them per stream.
"""
from __future__ import annotations

from collections import defaultdict

import numpy as np

from fardp.interfaces import CAMERA_HZ, WRENCH_HZ

# nominal rates written with each stream (the timestamps are the truth; the rate is a label)
DEFAULT_RATES: dict[str, float] = {
    "wrench": WRENCH_HZ, "tcp_pose": WRENCH_HZ, "tcp_target": WRENCH_HZ,
    "rgb_wrist": CAMERA_HZ, "rgb_third": CAMERA_HZ, "lowdim": CAMERA_HZ,
}


class MultiRateRecorder:
    def __init__(self, rates: dict[str, float] | None = None):
        self.rates = dict(DEFAULT_RATES if rates is None else rates)
        self.reset()

    def reset(self) -> None:
        self._t: dict[str, list[float]] = defaultdict(list)
        self._data: dict[str, list[np.ndarray]] = defaultdict(list)
        self.dropped: dict[str, int] = defaultdict(int)

    def add(self, stream: str, t: float, sample) -> None:
        if stream not in self.rates:
            raise KeyError(f"unknown stream {stream!r}; streams: {', '.join(self.rates)}")
        t = float(t)
        ts = self._t[stream]
        if ts and t <= ts[-1]:
            self.dropped[stream] += 1
            return
        ts.append(t)
        self._data[stream].append(np.array(sample, copy=True))

    def __len__(self) -> int:
        return sum(len(v) for v in self._t.values())

    def streams(self) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
        """name -> (t, data, rate_hz) of every stream with samples, as EpisodeDatasetWriter takes them."""
        out = {}
        for name, ts in self._t.items():
            if not ts:
                continue
            data = np.stack(self._data[name])
            if data.dtype.kind == "f" and name not in ("rgb_wrist", "rgb_third"):
                data = data.astype(np.float32)
            out[name] = (np.asarray(ts, dtype=np.float64), data, self.rates[name])
        return out

    def write(self, writer, attrs: dict | None = None, name: str | None = None) -> str:
        """Write the recorded episode through ``writer`` (an EpisodeDatasetWriter); returns its group name.
        The recorder is left as it was."""
        return writer.write_episode(self.streams(), attrs=attrs, name=name)


__all__ = ["MultiRateRecorder", "DEFAULT_RATES"]
