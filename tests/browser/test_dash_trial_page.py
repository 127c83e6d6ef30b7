"""The trial page draws σ (with τ), the wrench and the mode from the stored traces."""
from __future__ import annotations

import numpy as np
import pytest

from lab_dash import rollout_channels, trial_payload

pytestmark = pytest.mark.browser


def _plot_data(page, div: str) -> dict:
    return page.evaluate(f"""() => Object.fromEntries(document.getElementById('{div}').data.map(
        d => [d.name, {{x: Array.from(d.x), y: Array.from(d.y)}}]))""")


def test_trial_page_plots_the_stored_sigma_wrench_and_mode(dash, page):
    trial_id = dash.upload(trial_payload(seed=3))
    stored = rollout_channels(seed=3)
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/trials/{trial_id}")
    page.wait_for_selector("#trial-root[data-ready=true]", timeout=20_000)
    data = _plot_data(page, "trace-plot")
    for channel, name in (("sigma", "sigma"), ("fx", "fx"), ("fy", "fy"), ("fz", "fz"), ("mode", "mode"),
                          ("load", "load"), ("load_limit", "load limit")):
        t, v = stored[channel]
        np.testing.assert_allclose(data[name]["x"], t, err_msg=channel)
        np.testing.assert_allclose(data[name]["y"], v, err_msg=channel)
    assert data["tau"]["y"] == [3.5, 3.5]  # the threshold from the trial's config
    # the h spans are shaded along the time axis: one rectangle from the first h call to the end
    shapes = page.evaluate("() => document.getElementById('trace-plot').layout.shapes")
    rects = [s for s in shapes if s["type"] == "rect"]
    t, mode = stored["mode"]
    first_h = t[np.argmax(mode >= 0.5)]
    assert len(rects) == 1 and rects[0]["x0"] == pytest.approx(first_h) and rects[0]["x1"] == pytest.approx(t[-1])
    # the moment the object gave way is marked across the plot
    t, event = stored["event"]
    lines = [s for s in shapes if s["type"] == "line"]
    assert len(lines) == 1 and lines[0]["x0"] == pytest.approx(t[np.argmax(event >= 0.5)])
    # a viewer may read, not annotate
    assert page.is_hidden("#annotation-form")
    assert page.js_errors == []
