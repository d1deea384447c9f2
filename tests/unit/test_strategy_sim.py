"""The fast strategy simulator, its lease mutex and the `fleet mission` CLI."""

from __future__ import annotations


import pytest

from fleet.cli import main as fleet_main
from fleet.fastsim.strategy import STRATEGIES, Sim
from fleet.mission.field import field_from_enu, load, rectangle
from fleet.mission.plan import build_plan
from tests.conftest import ROOT

SMALL = build_plan(field_from_enu("small", [(0, 0), (30, 0), (30, 24), (0, 24)], rectangle(15, 2.5, 4, 4)), 3)


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("seed", [1, 2])
def test_every_strategy_delivers_all_discs_and_never_enters_without_the_lease(strategy, seed):
    r = Sim(SMALL, strategy, seed, n_discs=4).run()
    assert r.completed and r.all_delivered, f"seed {seed} {strategy}: {r}"
    assert r.ungranted_s == 0.0, f"seed {seed} {strategy}: in the zone without the lease for {r.ungranted_s} s"
    assert r.zone_overlap_s == 0.0, f"seed {seed} {strategy}: two drones in the zone for {r.zone_overlap_s} s"
    assert r.lease_grants >= 4


def test_runs_are_deterministic_per_seed():
    a = Sim(SMALL, "shared", 7, n_discs=4).run()
    b = Sim(SMALL, "shared", 7, n_discs=4).run()
    c = Sim(SMALL, "shared", 8, n_discs=4).run()
    assert a == b and a != c


def test_shared_survives_a_lost_drone_while_riscuer_leaves_its_area():
    lost = []
    for seed in range(4):
        s = Sim(SMALL, "shared", seed, n_discs=4, lose_at_s=30.0, lose_uav=2).run()
        assert s.completed and s.all_delivered, f"seed {seed}: shared lost discs with uav 2: {s}"
        lost.append(Sim(SMALL, "riscuer", seed, n_discs=4, lose_at_s=30.0, lose_uav=2).run().delivered < 4)
    assert any(lost), "riscuer should miss discs in the lost drone's area on some layouts"


def test_unknown_strategy_is_refused():
    with pytest.raises(Exception, match="unknown strategy 'greedy'"):
        Sim(SMALL, "greedy", 1)


def test_cli_plan_draws_a_png_and_prints_a_summary(tmp_path, capsys):
    out = tmp_path / "plan.png"
    rc = fleet_main(["mission", "plan", "--field", str(ROOT / "deploy/field-paper.toml"), "--uavs", "3",
                     "--out", str(out)])
    assert rc == 0 and out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"
    printed = capsys.readouterr().out
    assert '"uavs": [{"uav": 1' in printed


def test_cli_reports_a_bad_field_file_with_exit_code_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\ncorners = []\n')
    rc = fleet_main(["mission", "plan", "--field", str(bad), "--out", str(tmp_path / "p.png")])
    assert rc == 2 and "drop_zone" in capsys.readouterr().err


def test_paper_field_plan_matches_the_deploy_file():
    plan = build_plan(load(ROOT / "deploy/field-paper.toml"), 3)
    assert [round(u.partition.area) for u in plan.uavs] == [round(plan.uavs[0].partition.area)] * 3


def test_predict_flies_the_given_layout_and_sends_everyone_home_once_all_are_delivered():
    from fleet.fastsim.predict import predict

    out = predict(SMALL.field, [(5.0, 20.0), (25.0, 18.0)], 3, runs=1)
    assert out["discs"] == 2 and out["all_delivered_rate"] == 1.0, out
    assert out["all_delivered_s"] < out["mission_s"] < out["all_delivered_s"] + 60.0, \
        "the operator's go_home: landed soon after the last delivery, not after the whole scan"


def test_the_full_stack_camera_sees_each_frame_late_and_repeats_it_until_the_next():
    from fleet.fastsim import simkin

    p = simkin.SimParams(p_detect_centre=1.0, noise_base_m=0.0, noise_per_m=0.0,
                         frame_period_s=0.1, frame_latency_s=0.25)
    sim = Sim(SMALL, "shared", 3, layout=[(5.0, 20.0)], params=p)
    a = sim.agents[0]
    a.drone.pos = [5.0, 20.0, 3.0]  # right above the disc
    seen = []
    for k in range(12):  # the FSM's 20 Hz ticks over 0.55 s
        sim.now = 0.05 * k
        seen.append(sim._camera(a))
    # nothing until the first frame (captured at 0) is 0.25 s old; then each frame's fix with
    # its capture instant, held until the next one is old enough (one frame per 0.1 s)
    assert seen[:5] == [((), None)] * 5
    assert [round(t, 2) for _, t in seen[5:]] == [0.0, 0.0, 0.1, 0.1, 0.2, 0.2, 0.3]
    assert all(xy == [(5.0, 20.0)] for xy, _ in seen[5:])
    # without a frame period (bench/mission.py's default) a frame every step, seen at once
    plain = Sim(SMALL, "shared", 3, layout=[(5.0, 20.0)])
    plain.agents[0].drone.pos = [5.0, 20.0, 3.0]
    xy, fix_s = plain._camera(plain.agents[0])
    assert fix_s is None and len(xy) == 1 and abs(xy[0][0] - 5.0) < 0.5
