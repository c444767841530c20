"""The hand calibration study's command (``python -m experiments.calibration_study``, as
models/pioneer_at/README.md runs it) refuses a candidates file of the wrong shape in one error
line, before any run, and writes nothing."""

from __future__ import annotations

import json

import pytest

from experiments import calibration_study


@pytest.mark.parametrize("data, says", [
    ({"base": {}}, "a list of"),
    ([{"name": "a", "set": {}}, {"name": 3, "set": {}}], "entry 1 is not"),
    ([{"name": "a"}], "entry 0 is not"),
    ([{"name": "a", "set": [1]}], "entry 0 is not"),
    (["a"], "entry 0 is not"),
])
def test_a_malformed_candidates_file_is_one_error_line(tmp_path, capsys, data, says):
    cands = tmp_path / "cands.json"
    cands.write_text(json.dumps(data))
    out = tmp_path / "study.jsonl"
    with pytest.raises(SystemExit) as done:
        calibration_study.main([str(cands), "--seeds", "1", "--out", str(out), "--smoke"])
    assert done.value.code == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(errors) == 1 and says in errors[0], errors
    assert not out.exists()


def test_a_well_formed_list_passes_the_check_unchanged():
    data = [{"name": "a", "set": {}}, {"name": "b", "set": {"sand_depth_m": 0.02}}]
    assert calibration_study._candidates(data) is data
