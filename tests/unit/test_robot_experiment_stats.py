"""Wilson intervals and the report renderers of app.experiment."""

from __future__ import annotations

import pytest

from app.experiment import CONDITIONS, _cell, markdown_table, wilson


@pytest.mark.parametrize("k, n, lo, hi", [(0, 10, 0.0, 0.2775), (5, 10, 0.2366, 0.7634),
                                          (10, 10, 0.7225, 1.0), (38, 100, 0.2910, 0.4779)])
def test_wilson_matches_reference_values(k, n, lo, hi):
    a, b = wilson(k, n)
    assert a == pytest.approx(lo, abs=1e-4) and b == pytest.approx(hi, abs=1e-4)


def test_wilson_without_trials_is_uninformative():
    assert wilson(0, 0) == (0.0, 1.0)
    assert _cell(0, 0)["rate"] is None


def test_markdown_table_has_a_row_per_scope_and_a_column_per_condition():
    cell = _cell(1, 2)
    empty = _cell(0, 0)
    res = {"results": {c: {"overall": cell, "seen": cell, "unseen": empty,
                           "flat/seen": cell, "flat/unseen": empty} for c in CONDITIONS},
           "categories": ["flat"], "n_pairs": 4, "n_trials": 8, "physics_params_version": 1}
    md = markdown_table(res)
    lines = [ln for ln in md.splitlines() if ln.startswith("|")]
    assert len(lines) == 2 + 3  # header, rule, overall, seen, flat/seen (empty rows dropped)
    assert all(ln.count("|") == len(CONDITIONS) + 2 for ln in lines)
    assert "50 % (1/2)" in md
