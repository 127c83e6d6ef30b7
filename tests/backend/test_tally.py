"""The one success count behind the lab's rates: aborted trials are counted apart, never as failures."""
from backend.results.tally import Tally


def test_aborted_trials_are_neither_successes_nor_failures():
    t = Tally()
    for outcome, count in (("success", 3), ("failure", 5), ("aborted", 2)):
        t.add(outcome, count)
    f = t.fields()
    assert (f["k"], f["n"], f["aborted"], f["rate"]) == (3, 8, 2, 3 / 8)
    assert 0 < f["ci_low"] < 3 / 8 < f["ci_high"] < 1


def test_nothing_ended_has_no_rate():
    t = Tally()
    assert t.add("aborted") is False
    assert t.fields()["rate"] is None and t.fields()["n"] == 0
