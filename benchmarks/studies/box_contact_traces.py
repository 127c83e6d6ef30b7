"""How the box's trials fail in contact, read from their saved traces (issue 21, the box).

The box is pushed on its back face until it tips up against the backstop, then held there for 0.5 s: too
little push and it sinks back (the trial ends as lost contact once the tool has been off the face for 1 s),
2.5 N more than it needs and the backstop gives way (overload). This reads the 30 Hz traces of trials saved by
``fardp eval --out`` and sorts each trial that touched the box by what its contact phase did:

- ``never_up``: the box never reached the backstop;
- ``sank_pressing``: it was up, then sank back while the tool was still on the face (too little push);
- ``let_go``: it was up, and the tool left the face before it had been held for 0.5 s;
- ``held``: held for 0.5 s (the event), whatever came after;
- ``overload``: the backstop gave way (the ``excess_force`` failure), with or without being up.

Per class it gives the box's angle where the push stopped (the target furthest along +x while touching; the
backstop is at 0.26 rad) and how far the target then went back: a policy that stops short and runs the
demonstrator's retract (3 cm back to its standoff) shows a small angle and a large back-off.

It also reports, per trial, when the tool first touched the box (the demonstrations touch it at 5.3 s and are
done by 8.4 s of the 10 s a trial has), the longest time up, the push while up and its peak, and how far the commanded
target led the tool in x while in contact (the impedance lag that makes the push: 1 mm is about 0.9 N).

    fardp eval --policy benchmarks/checkpoints/dual_box_flip/fardp --task dual_box_flip --trials 40 \\
        --latency profile --mode l --out runs/box_trace/eval_l
    python benchmarks/studies/box_contact_traces.py runs/box_trace/eval_* --out benchmarks/studies/results/box_contact_traces.json
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

BOX_Q = 3  # index of the hinge angle in the box's low-dim observation (fixture x y z, then q)
CLASSES = ("never_up", "sank_pressing", "let_go", "held", "overload")


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the True runs of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(int))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]))


def contact_phase(rec) -> dict | None:
    """What the contact phase of one box trial did; None when the tool never touched the box."""
    from fardp.sim.tasks.dual_box_flip import HOLD_UP_S, UP_ANGLE, UP_TOLERANCE

    tr = rec.traces
    t = tr["object_q"].t
    q, contact = tr["object_q"].values, tr["contact"].values > 0
    if not contact.any():
        return None
    up = q >= UP_ANGLE - UP_TOLERANCE
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    up_runs = runs(up)
    longest_up = max(((b - a) * dt for a, b in up_runs), default=0.0)
    force = tr["contact_force"].values
    lag_mm = 1000 * (tr["target_x"].values - tr["tcp_x"].values)
    if rec.failure_category == "other":
        cls = "overload"
    elif longest_up >= HOLD_UP_S - 1e-6 or bool(tr["event"].values.max() > 0):
        cls = "held"
    elif not up.any():
        cls = "never_up"
    else:  # up but not for long enough: was the tool still on the face when the box left the backstop?
        a, b = max(up_runs, key=lambda r: r[1] - r[0])
        cls = "sank_pressing" if b < len(contact) and contact[min(b, len(contact) - 1)] else "let_go"
    # where the push stopped: the box's angle when the target was furthest along +x while touching, and how far
    # the target then went back (the demonstrator's retract after its hold runs 3 cm back to the standoff)
    tx = tr["target_x"].values
    touching = np.nonzero(contact)[0]
    i_peak = touching[np.argmax(tx[touching])]
    return {"seed": rec.seed, "outcome": rec.outcome, "failure_category": rec.failure_category, "class": cls,
            "q_max": round(float(q.max()), 4), "longest_up_s": round(longest_up, 3),
            "first_touch_s": round(float(t[np.argmax(contact)]), 2),
            "push_up_median_n": round(float(np.median(force[up & contact])), 2) if (up & contact).any() else None,
            "push_peak_n": round(float(force[contact].max()), 2),
            "lag_in_contact_median_mm": round(float(np.median(lag_mm[contact])), 2),
            "q_at_push_peak": round(float(q[i_peak]), 4),
            "backed_off_mm": round(float(1000 * (tx[i_peak] - tx[i_peak:].min())), 1),
            "box_mass": (rec.info.get("params") or {}).get("box_mass"),
            # the push that holds this trial's box against the backstop (its hidden mass and centre of mass)
            "hold_force_n": _hold_force(rec.info.get("params"))}


def _hold_force(params: dict | None) -> float | None:
    from fardp.sim.tasks.dual_box_flip import DualBoxFlip

    try:
        return round(DualBoxFlip().actuation_force(params), 2)
    except (KeyError, TypeError):  # a trial that does not record the box's physics
        return None


def summarize_folder(folder: Path) -> dict:
    from fardp.records import load_trials

    trials = load_trials(folder)
    if not trials:
        raise SystemExit(f"{folder}: no saved trials")
    rows = [r for r in (contact_phase(rec) for rec in trials) if r is not None]
    counts = {c: sum(r["class"] == c for r in rows) for c in CLASSES}
    by_cat: dict = {}
    for r in rows:
        if r["failure_category"]:
            by_cat.setdefault(r["failure_category"], {}).setdefault(r["class"], 0)
            by_cat[r["failure_category"]][r["class"]] += 1

    def med(key, sel):
        v = [r[key] for r in rows if sel(r) and r[key] is not None]
        return round(float(np.median(v)), 2) if v else None

    return {"folder": folder.name, "method": trials[0].method, "trials": len(trials),
            "successes": sum(t.outcome == "success" for t in trials), "touched": len(rows), "classes": counts,
            "classes_by_failure": by_cat,
            "lag_in_contact_median_mm": {"success": med("lag_in_contact_median_mm", lambda r: r["outcome"] == "success"),
                                         "lost_contact": med("lag_in_contact_median_mm",
                                                             lambda r: r["failure_category"] == "lost_contact")},
            "first_touch_median_s": med("first_touch_s", lambda r: True),
            "hold_force_median_n": {c: med("hold_force_n", lambda r, c=c: r["class"] == c) for c in CLASSES},
            "q_at_push_peak_median": {c: med("q_at_push_peak", lambda r, c=c: r["class"] == c) for c in CLASSES},
            "backed_off_mm_median": {c: med("backed_off_mm", lambda r, c=c: r["class"] == c) for c in CLASSES},
            "push_up_median_n": {"success": med("push_up_median_n", lambda r: r["outcome"] == "success"),
                                 "sank_pressing": med("push_up_median_n", lambda r: r["class"] == "sank_pressing")},
            "rows": rows}


def demo_facts(data: Path, touch_n: float = 1.5) -> dict:
    """The same facts of the demonstrations, up to each one's success_t: when the tool first touched the box
    (force above ``touch_n``), the box's angle where the push peaked (the low-dim observation starts with the
    box's fixture position and hinge angle, DualBoxFlip.lowdim), and the lead of the target over the tool while touching."""
    from fardp.data.episodes import EpisodeDataset, dataset_hash
    from fardp.data.windows import DataConfig, retract_start

    ds = EpisodeDataset(data)
    touch, q_peak, lag, done, retract = [], [], [], [], []
    for name in ds.names:
        ep = ds.load(name)
        st = float(ep.attrs["success_t"])
        w, tg, tp, ld = ep["wrench"], ep["tcp_target"], ep["tcp_pose"], ep["lowdim"]
        f = np.linalg.norm(w.data[:, :3], axis=1)
        pressing = (f > touch_n) & (w.t <= st)
        touch.append(float(w.t[np.argmax(pressing)]))
        m = tg.t <= st
        t_peak = tg.t[m][np.argmax(tg.data[m, 0])]
        retract.append(st - retract_start(tg.t[m], tg.data[m, 0], DataConfig().retract_speed))
        q_peak.append(float(ld.data[max(np.searchsorted(ld.t, t_peak, side="right") - 1, 0), BOX_Q]))
        tc = w.t[pressing]
        i = np.clip(np.searchsorted(tg.t, tc), 0, len(tg.t) - 1)
        j = np.clip(np.searchsorted(tp.t, tc), 0, len(tp.t) - 1)
        lag.append(float(1000 * np.median(tg.data[i, 0] - tp.data[j, 0])))
        done.append(st)
    return {"demos": str(data), "demos_hash": dataset_hash(data), "episodes": len(ds.names),
            "first_touch_median_s": round(float(np.median(touch)), 2),
            "success_t_median_s": round(float(np.median(done)), 2), "success_t_max_s": round(float(max(done)), 2),
            "q_at_push_peak_median": round(float(np.median(q_peak)), 3), "q_at_push_peak_min": round(float(min(q_peak)), 3),
            "lag_in_contact_median_mm": round(float(np.median(lag)), 2),
            "retract_start_before_success_median_s": round(float(np.median(retract)), 2)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("evals", nargs="+", help="folders of saved box trials (fardp eval --out)")
    p.add_argument("--demos", default=None, help="the box's demos (demos.zarr): the same facts of the demonstrations")
    p.add_argument("--out", default=None, help="write the summaries as JSON here")
    args = p.parse_args(argv)
    out = [summarize_folder(Path(f)) for f in args.evals]
    demos = demo_facts(Path(args.demos)) if args.demos else None
    if demos:
        print(f"demos: first touch {demos['first_touch_median_s']} s, done by {demos['success_t_median_s']} s (max "
              f"{demos['success_t_max_s']}), push peaked at q {demos['q_at_push_peak_median']} (min "
              f"{demos['q_at_push_peak_min']}), lag in contact {demos['lag_in_contact_median_mm']} mm")
    for s in out:
        print(f"{s['folder']:16s} {s['successes']}/{s['trials']} success, {s['touched']} touched the box: "
              + ", ".join(f"{c} {n}" for c, n in s["classes"].items())
              + f" | first touch {s['first_touch_median_s']} s | push stopped at q {s['q_at_push_peak_median']['never_up']}"
              f" (never up), backed off {s['backed_off_mm_median']['never_up']} mm"
              + f" | lag in contact (mm) success {s['lag_in_contact_median_mm']['success']}, lost contact "
              f"{s['lag_in_contact_median_mm']['lost_contact']} | push while up (N) success "
              f"{s['push_up_median_n']['success']}, sank {s['push_up_median_n']['sank_pressing']}")
    if args.out:
        Path(args.out).write_text(json.dumps({"benchmark": "box_contact_traces", "demos": demos, "evaluations": out},
                                             indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
