"""The dynamic-programming fuel optimum (`flywheel-hybrid optimum`): built from the model's own
components, a bound below the strategies like for like, converged in its grid, and a clear
error for input it cannot solve."""
import json

import numpy as np
import pytest

from flywheel_hybrid.cli import main
from flywheel_hybrid.model.cycles import Cycle
from flywheel_hybrid.model.engine import EngineMap
from flywheel_hybrid.model.modes import Mode
from flywheel_hybrid.model.plant import CvtEfficiency
from flywheel_hybrid.model.sim import run
from flywheel_hybrid.params import load_params
from flywheel_hybrid.studies import optimum
from flywheel_hybrid.studies.optimum_dp import MODES, Programme
from flywheel_hybrid.studies.optimum_model import StepModel

TOL = optimum.CONVERGENCE_TOLERANCE


def _trip() -> Cycle:
    """100 s of stop and go (1 Hz): two launches, cruises, two stops; the flywheel alone cannot do it."""
    knots = [(0, 0.0), (3, 0.0), (15, 12.0), (45, 12.0), (55, 0.0), (62, 0.0), (70, 8.0), (85, 8.0), (92, 0.0),
             (100, 0.0)]
    t = np.arange(101.0)
    v = np.interp(t, [k[0] for k in knots], [k[1] for k in knots])
    return Cycle("trip", tuple(float(x) for x in t), tuple(float(x) for x in v))


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.fixture(scope="module")
def trip_model(params):
    return StepModel(params.replace(driveline="hybrid"), _trip())


def test_the_step_model_uses_the_models_engine_and_variator_tables(params, trip_model):
    rng = np.random.default_rng(1)
    eng, cvt = EngineMap(params), CvtEfficiency(params)
    w = rng.uniform(90.0, 600.0, 50)
    tq = rng.uniform(0.0, 100.0, 50)
    t_max, _ = trip_model.limits(w)
    ok = tq <= t_max
    rate = trip_model.fuel_rate(w, tq, brake=True)
    np.testing.assert_allclose(rate[ok], [eng.fuel_g_s(a, b) for a, b in zip(w[ok], tq[ok])], rtol=1e-12)
    assert np.all(np.isinf(rate[~ok]))
    rows = trip_model.fuel_rows(w)
    np.testing.assert_allclose(trip_model._fuel_on_rows(rows, np.arange(50), tq),
                               [eng._fuel(a, b) for a, b in zip(w, tq)], rtol=1e-12)
    ratio = rng.uniform(0.4, 2.5, 50)
    np.testing.assert_allclose(trip_model.cvt_efficiency(tq, ratio), [cvt.at(a, b) for a, b in zip(tq, ratio)],
                               rtol=1e-12)
    full = [eng.full_load(x) for x in w]
    np.testing.assert_allclose(t_max, full, rtol=1e-12)


def test_the_band_and_the_precomputed_run_downs_are_the_full_computation(trip_model):
    """On the grid the coupled modes try only the end speeds the engine and the losses can reach (the
    others only waste flywheel energy into the brake); the run-down modes are precomputed."""
    grid = np.linspace(trip_model.w_min, trip_model.w_max, 41)
    prog = Programme(trip_model, grid)
    v_next = np.linspace(5.0, 0.0, len(grid)) ** 1.5
    v_next[:3] = np.inf
    compared = 0
    for k in (2, 6, 15, 30, 50, 53, 66, 88):
        lo, hi = trip_model.coupled_reach(k, grid)
        for dm in MODES:
            banded = prog.stage(k, dm, grid, v_next, on_grid=True)[0]
            full, w1 = prog.stage(k, dm, grid, v_next, on_grid=False)[:2]
            assert np.all((banded >= full - 1e-12) | np.isinf(full)), (k, dm.name)
            inside = (w1 >= lo - 1e-9) & (w1 <= hi + 1e-9) | np.isinf(full)
            np.testing.assert_allclose(banded[inside], full[inside], rtol=1e-12, err_msg=f"step {k}, mode {dm.name}")
            compared += int(np.sum(inside & np.isfinite(full)))
    assert compared > 600


@pytest.mark.parametrize("driveline", ["hybrid", "direct"])
def test_the_optimum_is_below_the_strategy_like_for_like(params, trip_model, driveline):
    cycle = _trip()
    strat = run(params.replace(driveline=driveline), cycle, history=False)
    assert strat["trace_miss_s"] == 0.0
    if driveline == "direct":
        best = optimum.direct_optimum(StepModel(params.replace(driveline="direct"), cycle))["fuel_g"]
    else:
        w0, w1 = (min(max(strat[k], trip_model.w_min), trip_model.w_max)
                  for k in ("flywheel_speed_start_rad_s", "flywheel_speed_end_rad_s"))
        res = optimum.solve(trip_model, 101, w0, w1)
        assert res["end_speed_rad_s"] >= w1 - 1e-9
        traj = res["trajectory"]["flywheel_speed_rad_s"]
        assert min(traj) >= trip_model.w_min - 1e-9 and max(traj) <= trip_model.w_max + 1e-9
        best = res["fuel_g"]
    assert strat["engine_starts"] >= 1 and 0.0 < best <= strat["fuel_g"]


def test_the_charge_sustaining_optimum_is_converged_and_refining_does_not_raise_it(trip_model):
    w, search = optimum.charge_sustaining_start(trip_model, 51)
    assert any(s[0] == w for s in search) and w == min(search, key=lambda s: s[1])[0]
    res = optimum.converged(trip_model, 201, w, w)
    assert res["converged"] and res["convergence_fraction"] < TOL
    assert res["end_speed_rad_s"] >= w - 1e-9
    assert res["coarse"]["fuel_g"] == optimum.solve(trip_model, 101, w, w)["fuel_g"]
    fuels = [optimum.solve(trip_model, n, w, w, trajectory=n != 201)["fuel_g"] for n in (51, 101)] + [res["fuel_g"]]
    for coarse, fine in zip(fuels, fuels[1:]):
        assert fine <= coarse * (1.0 + TOL)


def test_input_it_cannot_solve_is_a_clear_error(tmp_path, capsys):
    steep = tmp_path / "steep.csv"
    steep.write_text("t_s,v_mps\n0,0\n1,0\n2,30\n3,30\n4,0\n5,0\n")
    assert main(["optimum", "--cycle", str(steep)]) == 2
    err = capsys.readouterr().err
    assert "cannot deliver" in err and "t = 1.0 s" in err and "Traceback" not in err
    assert main(["optimum", "--set", "flywheel_max_speed_rad_s=400"]) == 2
    assert "flywheel_max_speed_rad_s" in capsys.readouterr().err
    trip = tmp_path / "trip.csv"
    c = _trip()
    trip.write_text("t_s,v_mps\n" + "".join(f"{t},{v}\n" for t, v in zip(c.t_s, c.v_mps)))
    assert main(["optimum", "--cycle", str(trip), "--start-speed", "300", "--grid", "41"]) == 2
    assert "outside the window" in capsys.readouterr().err
    assert main(["optimum", "--cycle", str(trip), "--grid", "5"]) == 2
    assert "--grid" in capsys.readouterr().err


def test_ece15_optimum_command(tmp_path, params):
    out, png = tmp_path / "opt.json", tmp_path / "opt.png"
    assert main(["optimum", "--cycle", "ece15", "--grid", "101", "--json", str(out), "--plot", str(png)]) == 0
    doc = json.loads(out.read_text())
    assert png.stat().st_size > 10000
    assert doc["grid"]["fine_points"] == 101 and doc["grid"]["coarse_points"] == 51
    assert doc["run_time_s"] > 0.0 and doc["fuel_l_per_100km"] > 0.0
    for case in ("charge_sustaining", "like_for_like"):
        r = doc["hybrid"][case]
        assert r["converged"] and abs(r["fine"]["fuel_g"] - r["coarse"]["fuel_g"]) / r["fine"]["fuel_g"] < TOL
        assert r["fine"]["grid_points"] == 101 and r["coarse"]["grid_points"] == 51
    assert doc["fuel_g"] == doc["hybrid"]["charge_sustaining"]["fuel_g"]
    lfl, strat = doc["hybrid"]["like_for_like"], doc["strategy"]
    assert lfl["start_speed_rad_s"] == strat["hybrid"]["flywheel_speed_start_rad_s"]
    assert lfl["fuel_g"] <= strat["hybrid"]["fuel_g"]
    assert doc["direct"]["fuel_g"] <= strat["direct"]["fuel_g"]
    assert doc["strategy_over_optimum"]["hybrid_like_for_like"] == strat["hybrid"]["fuel_g"] / lfl["fuel_g"]
    tr = doc["trajectories"]
    n = len(tr["t_s"]) - 1
    assert n == 195
    for case in ("charge_sustaining", "like_for_like"):
        t = tr[case]
        assert len(t["flywheel_speed_rad_s"]) == n + 1 and len(t["mode"]) == len(t["engine_on"]) == n
        assert 400.0 - 1e-9 <= min(t["flywheel_speed_rad_s"]) and max(t["flywheel_speed_rad_s"]) <= 650.0 + 1e-9
        assert set(t["engine_on"]) <= {0, 1} and {Mode(m) for m in t["mode"]} <= {dm.mode for dm in MODES}
        assert sum(t["fuel_g"]) == pytest.approx(doc["hybrid"][case]["fuel_g"])
        assert t["flywheel_speed_rad_s"][-1] >= doc["hybrid"][case]["end_speed_min_rad_s"] - 1e-9
    assert len(tr["direct"]["mode"]) == n
