"""Screenshots for the README: ``python tests/browser/make_screenshots.py [OUT_DIR] [RUN_DIR] [--only NAME,...]``
(default docs/img). Seeds a throwaway lab with synthetic sim trials of several methods (the results
page), adds the eval trials of a real run if RUN_DIR is given (e.g. from ``fardp pipeline --config
tiny --out RUN_DIR``), then photographs the results page, a trial page, the viewer and the compare view of
two jobs with Debian chromium. ``--only compare`` makes just that picture (names: results, trial, viewer,
compare)."""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from lab_dash import (CHROMIUM_ARGS, _b64, chromium_path, register_paper_methods, rollout_channels,  # noqa: E402
                      trial_payload)

# (method, successes out of 20 per task) loosely after the paper's Tables I-III
METHODS = {"dp": (0, 2, 4), "rdp": (5, 7, 9), "implicit_rdp": (8, 11, 12), "regression": (2, 4, 6),
           "fardp": (14, 18, 17), "hf_distilled": (12, 14, 11), "hf_alone": (4, 3, 5),
           "meanflow": (0, 0, 1), "consistency": (3, 4, 4)}
TASKS = ("dual_box_flip", "dual_button_press", "dual_switch_toggle")
LANES = ("right", "middle_right", "middle_left", "left")


def seed_lab(lab, n=20):
    import numpy as np

    rng = np.random.default_rng(0)
    trials = []
    for method, ks in METHODS.items():
        for task, k in zip(TASKS, ks):
            for i in range(n):
                # FA-RDP and ImplicitRDP keep all four lanes; the distilled-alone policy collapses to one
                lane = "left" if method == "hf_distilled" else LANES[rng.integers(4 if method in ("fardp", "implicit_rdp") else 2)]
                trials.append(trial_payload(method=method, task=task, outcome="success" if i < k else "failure",
                                            lane=lane, seed=i))
    for i in range(0, len(trials), 100):
        r = lab.post("/trials/bulk", {"trials": trials[i:i + 100]})
        assert r.status_code == 201, r.text


def seed_compare(lab, n=20) -> tuple[int, int]:
    """Two FA-RDP jobs that differ in tau (3.5 vs 1.0), with loss curves for three stages and n seed-paired
    trials each (stored as a worker would; nothing trains)."""
    import math

    import numpy as np
    from sqlalchemy import update

    from backend.jobs.models import Job

    rng = np.random.default_rng(1)
    ids = []
    for tau, k, scale in ((3.5, 17, 1.0), (1.0, 11, 1.15)):
        job = lab.post("/jobs", {"task": "dual_button_press", "overrides": [f"stage2.tau={tau}"]}).json()["id"]
        history = ([{"stage": "stage1", "step": s, "loss": scale * (0.05 + 1.2 * math.exp(-s / 60)) * (1 + 0.05 * rng.normal())}
                    for s in range(0, 400, 10)]
                   + [{"stage": "stage2", "step": s, "loss": -0.3 * (1 - math.exp(-s / 40)) + 0.02 * rng.normal()}
                      for s in range(0, 200, 10)]
                   + [{"stage": "stage3", "step": s, "loss": scale * 0.4 * math.exp(-s / 50) + 0.01}
                      for s in range(0, 150, 10)])
        with lab.app.state.session_factory() as s:
            s.execute(update(Job).where(Job.id == job).values(metrics_history=history))
            s.commit()
        trials = []
        for i in range(n):
            d = trial_payload(seed=10000 + i, job_id=job, outcome="success" if i < k else "failure",
                              lane=LANES[rng.integers(4 if tau == 3.5 else 2)])
            # the lower tau's trials run longer (a later contact), so the overlaid traces part
            ch = rollout_channels(seed=i + (0 if tau == 3.5 else 50), n=240 if tau == 3.5 else 285)
            d["traces"] = [{"channel": c, "dtype": "f8", "values": _b64(v), "t": _b64(t)} for c, (t, v) in ch.items()]
            trials.append(d)
        assert lab.post("/trials/bulk", {"trials": trials}).status_code == 201
        ids.append(job)
    return ids[0], ids[1]


CLOSE_TOASTS = """() => {
    for (const node of document.querySelectorAll('*')) {
        if (node.childElementCount === 0 && node.textContent.includes('Software WebGL')) {
            let box = node;
            while (box && !box.querySelector('button')) box = box.parentElement;
            if (box) box.querySelector('button').click();
        }
    }
}"""


def close_viser_toasts(locator) -> None:
    """viser warns that WebGL runs in software (headless chromium has no GPU); close it for the picture."""
    locator.evaluate(CLOSE_TOASTS.replace("() =>", "(_) =>", 1))


def add_run_trials(lab, run_dir: Path) -> int | None:
    """Store a run's eval trials (as a worker would) and return the id of one that reached contact."""
    from backend.trials.service import ingest_record
    from fardp.records import load_trials

    chosen = None
    with lab.app.state.session_factory() as session:
        for record in load_trials(run_dir / "eval" / "trials"):
            trial, _ = ingest_record(session, record, None, None)
            session.flush()
            if chosen is None and "mode" in record.traces and record.traces["mode"].values.max() >= 0.5:
                chosen = trial.id
        session.commit()
    return chosen


def main(out: Path, run_dir: Path | None = None, only: set[str] | None = None) -> None:
    want = (lambda name: only is None or name in only)
    from lab_dash_fixtures import free_port
    from lab_helpers import Lab
    from lab_server import LiveServer
    from playwright.sync_api import sync_playwright

    from backend.migrate import upgrade
    from backend.viewer.server import Viewer
    from backend.viewer.source import TrialSource
    from backend.auth.tickets import TicketChecker

    out.mkdir(parents=True, exist_ok=True)
    register_paper_methods()
    tmp = Path(tempfile.mkdtemp())
    url = f"sqlite:///{tmp / 'lab.sqlite'}"
    upgrade(url)
    port = free_port()
    lab = Lab(url, tmp, viewer_port=port)
    seed_lab(lab)
    trial_id = lab.get("/trials", params={"method": "fardp", "outcome": "success", "limit": 1}).json()["items"][0]["id"]
    viewer = Viewer("127.0.0.1", port, TrialSource(lab.app.state.session_factory),
                    TicketChecker(lab.settings, lab.app.state.session_factory))
    with LiveServer(lab.app) as server, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(f"{server.url}/login")
        page.fill("#token", lab.tokens["annotator"])
        page.click("#login-form button[type=submit]")
        page.wait_for_url(f"{server.url}/results")
        page.wait_for_selector("#table-III")
        page.wait_for_selector("#lanes-dual_switch_toggle .main-svg")
        if want("results"):
            page.screenshot(path=str(out / "dashboard-results.png"), full_page=True)
        if want("compare"):
            a, b = seed_compare(lab)
            page.goto(f"{server.url}/compare?jobs={a},{b}")
            page.wait_for_selector("#compare-root[data-ready=true]")
            page.wait_for_selector("#pair-plot .main-svg")
            time.sleep(0.5)
            page.screenshot(path=str(out / "dashboard-compare.png"), full_page=True)
        if run_dir is not None:  # after the results picture, whose tables are the synthetic ones
            trial_id = add_run_trials(lab, run_dir) or trial_id
        if want("trial"):
            page.goto(f"{server.url}/trials/{trial_id}")
            page.wait_for_selector("#trial-root[data-ready=true]")
            time.sleep(4)  # the embedded viewer connects and draws
            close_viser_toasts(page.frame_locator("#viewer-frame").locator("body"))
            time.sleep(0.5)
            page.screenshot(path=str(out / "dashboard-trial.png"), full_page=True)
        if want("viewer"):
            from urllib.parse import quote

            ws_path = lab.post(f"/trials/{trial_id}/viewer-ticket", role="viewer").json()["websocket_path"]
            page.goto(f"http://127.0.0.1:{port}/?websocket={quote(f'ws://127.0.0.1:{port}{ws_path}', safe='')}")
            time.sleep(6)
            close_viser_toasts(page.locator("body"))
            time.sleep(0.5)
            page.screenshot(path=str(out / "viewer.png"))
        browser.close()
    viewer.stop()
    print(f"screenshots in {out}")


if __name__ == "__main__":
    args = sys.argv[1:]
    only = None
    if "--only" in args:
        i = args.index("--only")
        only = set(args[i + 1].split(","))
        del args[i:i + 2]
    main(Path(args[0]) if args else Path("docs/img"), Path(args[1]) if len(args) > 1 else None, only)
