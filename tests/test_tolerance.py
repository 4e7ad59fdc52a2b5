"""experiments.tolerance on a synthetic sweep table: the reference, the first value that doubles the metric, an
abnormal stop counted as not tolerated, the ranking along an axis."""

from __future__ import annotations

import math

import pandas as pd

from experiments.tolerance import compute_tolerances, format_tables, rank_controllers


def _table() -> pd.DataFrame:
    rows = []
    for ctrl, base, slope in (("a", 1.0, 10.0), ("b", 0.5, 100.0)):
        for delay in (0.0, 0.01, 0.05):
            for loss in (0.0, 0.5):
                value = base * (1 + slope * delay) * (1 + loss)
                stop = "settled"
                if ctrl == "b" and delay == 0.05:
                    stop = "joint_limit"
                rows.append({"scenario": "s", "controller": ctrl, "axis:delay": delay, "axis:loss": loss,
                             "rms": value, "status": "ok", "stop_reason": stop,
                             "time_to_goal": 10.0 if stop == "settled" else math.nan})
    table = pd.DataFrame(rows)
    table["normal"] = table["stop_reason"].isin(("duration", "settled"))
    return table


def test_the_tolerance_is_the_first_value_reaching_the_factor_or_stopping():
    rows = {r["controller"]: r for r in compute_tolerances(_table(), "rms", 2.0)}
    a, b = rows["a"], rows["b"]
    assert a["reference"] == 1.0 and b["reference"] == 0.5
    # a: 1 + 10·0.01 = 1.1 (< 2), 1 + 10·0.05 = 1.5 (< 2): never within the range
    assert a["tolerance"]["axis:delay"] == (None, 0.05)
    # b: 1 + 100·0.01 = 2.0 (≥ 2) at 0.01
    assert b["tolerance"]["axis:delay"] == (0.01, 0.05)
    # loss 0.5 gives 1.5 × for both: never doubles
    assert a["tolerance"]["axis:loss"] == (None, 0.5) and b["tolerance"]["axis:loss"] == (None, 0.5)
    assert b["normal"] == 4 / 6 and a["normal"] == 1.0 and b["at_goal"] == 4 / 6


def test_an_abnormal_stop_counts_as_not_tolerated_and_leaves_the_ranking():
    table = _table()
    table.loc[(table["controller"] == "a") & (table["axis:delay"] == 0.01), "stop_reason"] = "tracking_error"
    table["normal"] = table["stop_reason"].isin(("duration", "settled"))
    rows = {r["controller"]: r for r in compute_tolerances(table, "rms", 2.0)}
    assert rows["a"]["tolerance"]["axis:delay"] == (0.01, 0.05)
    ranks = {(r["axis"], r["value"]): r for r in rank_controllers(table, "rms")}
    assert [c for c, _ in ranks[("axis:delay", 0.0)]["ranking"]] == ["b", "a"]
    assert ranks[("axis:delay", 0.05)]["stopped"] == ["b"]
    assert ranks[("axis:delay", 0.01)]["stopped"] == ["a"]
    text = format_tables(table, "rms", 2.0)
    assert "| s | a | 0.01 | > 0.5 |" in text and "| s | b | 0.01 | > 0.5 |" in text


def test_a_folder_without_results_is_refused(tmp_path, capsys):
    from experiments.tolerance import main

    assert main([str(tmp_path)]) == 2
    assert "holds no results.parquet" in capsys.readouterr().err
