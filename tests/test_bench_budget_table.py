"""Specification of scripts/bench_budget.py's table: both budgets side by side, paired."""

from __future__ import annotations


def _record(seed: int, budget: str, success: bool, planning: float | None,
            relocations: int | None = 2) -> dict:
    return {"n": 10, "seed": seed, "budget": budget, "success": success,
            "relocations": relocations, "execution_time_s": 100.0 if success else None,
            "planning_time_s": planning}


def test_the_budgets_are_rows_of_their_own_with_median_p90_and_the_pairing(load_script) -> None:
    records = [_record(s, "count", s != 3, float(s + 1)) for s in range(10)]
    records += [_record(s, "wall", s not in (3, 4), 1.0) for s in range(10)]
    rows = load_script("bench_budget").table(records)
    # planning 1..10 s: median 5.5, numpy's linear 90th percentile 9.1
    assert "| 10 | count | 10 | 90 % | 2.00 | 100.00 | 5.50 | 9.10 | 9 of 10 |" in rows
    assert "| 10 | wall | 10 | 80 % | 2.00 | 100.00 | 1.00 | 1.00 | - |" in rows


def test_a_job_that_died_counts_as_a_failure_without_a_planning_time(load_script) -> None:
    records = [_record(0, "count", False, None, relocations=None),
               _record(0, "wall", False, None, relocations=None)]
    rows = load_script("bench_budget").table(records)
    assert "| 10 | count | 1 | 0 % | - | - | - | - | 1 of 1 |" in rows
