"""Screenshots for the README: ``python tests/browser/make_screenshots.py [OUT_DIR] [RUN_DIR]``
(default docs/img). Seeds a throwaway lab with synthetic sim trials of several methods (the results
page), adds the eval trials of a real run if RUN_DIR is given (e.g. from ``fardp pipeline --config
tiny --out RUN_DIR``), then photographs the results page, a trial page and the viewer with Debian
chromium."""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from lab_dash import CHROMIUM_ARGS, chromium_path, register_paper_methods, trial_payload  # noqa: E402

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
    from fardp.eval.records import load_trials

    chosen = None
    with lab.app.state.session_factory() as session:
        for record in load_trials(run_dir / "eval" / "trials"):
            trial, _ = ingest_record(session, record, None, None)
            session.flush()
            if chosen is None and "mode" in record.traces and record.traces["mode"].values.max() >= 0.5:
                chosen = trial.id
        session.commit()
    return chosen


def main(out: Path, run_dir: Path | None = None) -> None:
    from lab_dash_fixtures import free_port
    from lab_helpers import Lab
    from lab_server import LiveServer
    from playwright.sync_api import sync_playwright

    from backend.migrate import upgrade
    from backend.viewer.server import Viewer
    from backend.viewer.source import TrialSource
    from backend.viewer.tickets import TicketChecker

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
        page.screenshot(path=str(out / "dashboard-results.png"), full_page=True)
        if run_dir is not None:  # after the results picture, whose tables are the synthetic ones
            trial_id = add_run_trials(lab, run_dir) or trial_id
        page.goto(f"{server.url}/trials/{trial_id}")
        page.wait_for_selector("#trial-root[data-ready=true]")
        time.sleep(4)  # the embedded viewer connects and draws
        close_viser_toasts(page.frame_locator("#viewer-frame").locator("body"))
        time.sleep(0.5)
        page.screenshot(path=str(out / "dashboard-trial.png"), full_page=True)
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
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/img"), Path(sys.argv[2]) if len(sys.argv) > 2 else None)
