"""Reading a run's summary back (:mod:`sim.summary`): summaries written before 2026-12-24 name the controller ``gain``
and the scenario ``scene``; they read as today's ``controller`` and ``scenario``, every other key and value as it
was. (What a summary holds is checked where runs are made: tests/test_simulate_cli.py, tests/test_runner.py.)"""

from __future__ import annotations

import json

from sim.summary import RENAMED_KEYS, normalise_summary, read_summary

TODAY = {"scenario": "paper_bar", "controller": "lqr", "ic": 1, "stop_reason": "duration", "peak_axial_force": 2.5,
         "goal": [[0.0, 0.5, 0.8], [0.0, -0.5, 0.8]], "platform_travel": {"distance": 1.0, "yaw_deg": 0.0}}
OLD = {"scene": "paper_bar", "gain": "lqr", "ic": 1, "stop_reason": "duration", "peak_axial_force": 2.5,
       "goal": [[0.0, 0.5, 0.8], [0.0, -0.5, 0.8]], "platform_travel": {"distance": 1.0, "yaw_deg": 0.0}}


def test_an_old_summary_reads_with_todays_keys_in_their_place():
    back = normalise_summary(OLD)
    assert back == TODAY and list(back) == list(TODAY)
    assert not set(RENAMED_KEYS) & set(back)


def test_a_summary_of_today_reads_as_it_is():
    assert normalise_summary(TODAY) == TODAY and list(normalise_summary(TODAY)) == list(TODAY)


def test_an_old_key_beside_its_new_name_stays():
    """A results table's row keeps its own columns: ``coopsim bench``'s ``scene`` (free | the object's kind) beside
    the run's ``scenario``; an old bench row's ``gain`` still becomes ``controller``."""
    row = {"name": "r", "scenario": "paper_bar", "controller": "lqr", "scene": "free"}
    assert normalise_summary(row) == row
    old_bench = {"name": "r", "scenario": "paper_bar", "gain": "lqr", "scene": "free"}
    assert normalise_summary(old_bench) == {"name": "r", "scenario": "paper_bar", "controller": "lqr",
                                            "scene": "free"}


def test_read_summary_reads_a_file_or_a_dict(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(OLD))
    assert read_summary(path) == TODAY and read_summary(str(path)) == TODAY
    assert read_summary(OLD) == TODAY
    path.write_text(json.dumps(TODAY))
    assert read_summary(path) == TODAY
