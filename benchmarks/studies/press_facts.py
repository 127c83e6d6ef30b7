"""What happened at the object, trial by trial, for folders of saved trials (``fardp eval --out``, or the
``eval*`` folders of ``benchmarks/e2e_button.py``): mode and speed at first contact, when the object gave way,
how far the policy's target kept going after it, the peak load against the rating, and for trials that never
touched, how far short they stopped. Then the medians per outcome (success, excess_force, timeout, ...).

The contrast to look for: a 30 Hz scripted press pushes ~1.3 mm past the click and succeeds; at 10 Hz it
pushes ~4 mm and overloads (benchmarks/studies/press_reactivity.py). "onset s" is when the target first went 1 mm past
where it was at the event, "tick s" when the next chunk began (policies that report slow ticks): an onset at the
tick says a freshly drawn chunk restarted the push, an onset before it that the running chunk carried on.

    python benchmarks/studies/press_facts.py runs/e2e/eval [more folders ...] [--json-only]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

COLUMNS = (("seed", "seed", "{}"), ("outcome", "failure", "{}"), ("lane", "lane", "{}"),
           ("contact s", "contact_t", "{:.2f}"), ("mode", "mode_at_contact", "{}"),
           ("mm/s in", "approach_mm_s", "{:.1f}"), ("event s", "event_t", "{:.2f}"),
           ("mode@ev", "mode_at_event", "{}"), ("push mm", "push_after_event_mm", "{:.1f}"),
           ("onset s", "push_onset_after_event_s", "{:.2f}"), ("tick s", "tick_after_event_s", "{:.2f}"),
           ("peak/limit", "peak_ratio", "{:.2f}"), ("peak-ev s", "peak_after_event_s", "{:.2f}"),
           ("short mm", "short_mm", "{:.1f}"))


def table(facts) -> str:
    rows = [[h for h, _, _ in COLUMNS]]
    for f in facts:
        d = f.as_dict()
        d["failure"] = "success" if f.outcome == "success" else f.failure
        rows.append(["-" if d[k] is None else fmt.format(d[k]) for _, k, fmt in COLUMNS])
    widths = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", help="folders of saved trials (<name>.json + <name>.npz)")
    ap.add_argument("--json-only", action="store_true", help="print only the JSON summary line")
    args = ap.parse_args(argv)
    from fardp.eval.press import press_facts, summarize_press
    from fardp.records import load_trials

    out = {"benchmark": "press_facts", "folders": {}}
    for folder in args.folders:
        if not Path(folder).is_dir():
            raise SystemExit(f"press_facts: {folder} is not a folder of saved trials")
        trials = sorted(load_trials(folder), key=lambda r: (r.seed is None, r.seed))
        if not trials:
            raise SystemExit(f"press_facts: no saved trials in {folder}")
        facts = [press_facts(r) for r in trials]
        if not args.json_only:
            print(f"== {folder} ({len(facts)} trials, {trials[0].method})\n{table(facts)}\n")
        out["folders"][folder] = summarize_press(facts)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
