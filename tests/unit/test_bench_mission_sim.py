"""bench/mission_sim.py keeps the folders of the runs that fell short (their logs, truth and
recording are what a diagnosis needs) and lets the others go with the temporary folder."""

from __future__ import annotations

import importlib.util
import stat

from tests.conftest import ROOT

_spec = importlib.util.spec_from_file_location("mission_sim", ROOT / "bench" / "mission_sim.py")
mission_sim = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mission_sim)


def _run(tmp, name, seed, exit_code, delivered, sep=1.2):
    (tmp / name).mkdir()
    (tmp / name / "truth.json").write_text("{}")
    return {"run_dir": str(tmp / name), "exit": exit_code, "delivered": delivered, "objects": 6,
            "seed": seed, "wind_m_s": 3.0, "min_separation_m": sep}


def test_only_the_runs_that_fell_short_are_kept(tmp_path, monkeypatch):
    runs_dir = tmp_path / "runs"
    runs_dir.mkdir()
    runs = [_run(runs_dir, "mission-a", 0, 1, 5), _run(runs_dir, "mission-b", 1, 0, 6),
            _run(runs_dir, "mission-c", 2, 1, 6)]
    monkeypatch.setattr(mission_sim.tempfile, "tempdir", str(tmp_path))
    mission_sim.keep_failed(runs, None)
    assert runs[1]["run_dir"] is None
    kept = [runs[0]["run_dir"], runs[2]["run_dir"]]
    assert [k.rsplit("/", 1)[1] for k in kept] == ["seed0-wind3-mission-a", "seed2-wind3-mission-c"]
    parent = (tmp_path / kept[0]).parent
    assert parent.name.startswith("fleet-bench-failed-")
    assert stat.S_IMODE(parent.stat().st_mode) == 0o700  # logs and keys stay private
    assert (parent / "seed0-wind3-mission-a" / "truth.json").exists()
    assert not (runs_dir / "mission-a").exists() and (runs_dir / "mission-b").exists()
    there = tmp_path / "given"
    again = [_run(runs_dir, "mission-d", 3, 0, 4)]
    mission_sim.keep_failed(again, str(there))
    assert again[0]["run_dir"] == str(there / "seed3-wind3-mission-d")
    close = [_run(runs_dir, "mission-e", 4, 0, 6, sep=0.2), _run(runs_dir, "mission-f", 5, 0, 6)]
    mission_sim.keep_failed(close, str(there))
    assert close[0]["run_dir"] == str(there / "seed4-wind3-mission-e"), "two drones 0.2 m apart"
    assert close[1]["run_dir"] is None
