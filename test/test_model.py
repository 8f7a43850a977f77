"""Model-core tests: each component against its equation, the books, the reproduction (no ROS)."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from flywheel_hybrid.model.books import BOOK_KEYS, EnergyBooks
from flywheel_hybrid.model.controllers import ComponentControllers
from flywheel_hybrid.model.cycles import SHIPPED, load_cycle
from flywheel_hybrid.model.engine import EngineMap
from flywheel_hybrid.model.modes import Mode
from flywheel_hybrid.model.pedal import PedalMap
from flywheel_hybrid.model.plant import Driveline, wheel_acceleration_eq2
from flywheel_hybrid.model.signals import ActuatorCommand, Pedals, SignalError, Setpoints
from flywheel_hybrid.model.sim import run
from flywheel_hybrid.model.strategy import SteeringManagement
from flywheel_hybrid.params import load_params

P = load_params()
LOSSLESS = dict(cvt_lossless=True, cvt_pump_torque_nm=0.0, clutch_drag_torque_nm=0.0,
                flywheel_loss_at_min_w=0.0, flywheel_loss_at_max_w=0.0,
                cvt_primary_inertia_kg_m2=0.001)    # the least the schema allows (an open primary needs one)


def locked_plant(p, w_w=20.0, ratio=1.0):
    """A hybrid plant in hybrid mode (C1 = C2 = C3 = 1, engine on) at wheel speed w_w."""
    d = Driveline(p)
    d.engine_on = True
    d.l1 = d.l2 = d.l3 = True
    d.i = ratio
    d.w_w = w_w
    d.w_p = w_w * d.fd / ratio
    d.w_e = d.w_p
    d.w_f = d.i_f * d.w_p
    d.e_stored0 = d.stored_energy()
    return d


def full(p):
    c = p.clutch_max_torque_nm
    return dict(c1_torque_nm=c, c2_torque_nm=c, c3_torque_nm=c)


@pytest.mark.parametrize("ratio,ratio_cmd,t_e", [(1.0, 1.0, 60.0), (0.8, 1.5, 80.0), (2.0, 1.2, 20.0)])
def test_plant_locked_dynamics_match_eq2(ratio, ratio_cmd, t_e):
    p = P.replace(**LOSSLESS)
    d = locked_plant(p, ratio=ratio)
    dt = p.control_period_s
    w0, i0 = d.w_w, d.i
    cmd = ActuatorCommand(engine_on=1.0, engine_torque_nm=t_e, cvt_ratio=ratio_cmd, brake_torque_nm=0.0, **full(p))
    d.step(cmd, dt)
    a_plant = (d.w_w - w0) / dt
    di = (d.i - i0) / dt
    t_w = d.c_aero * w0 ** 2 + d.t_roll                                   # eq. (3)
    # the locked primary turns with the engine: its inertia counts as the engine's in eq. (2)
    j_e = p.engine_inertia_kg_m2 + p.cvt_primary_inertia_kg_m2
    a_eq2 = wheel_acceleration_eq2(i0, di, w0, t_e, t_w, j_e, p.flywheel_inertia_kg_m2,
                                   d.i_f, d.j_w, 1.0 / p.final_drive_ratio)
    assert_allclose(a_plant, a_eq2, rtol=1e-9)


@pytest.mark.parametrize("i,di,t_e", [(0.5, 0.3, 100.0), (1.7, -0.8, 30.0), (2.4, 0.0, 0.0)])
def test_eq2_is_the_power_balance(i, di, t_e):
    j_e, j_f, i_f, j_w, i_frg, w_w = 0.12, 1.12, 2.4, 100.0, 1 / 5.5, 15.0
    t_w = 60.0
    a = wheel_acceleration_eq2(i, di, w_w, t_e, t_w, j_e, j_f, i_f, j_w, i_frg)
    w_p = w_w / (i_frg * i)
    dw_p = a / (i_frg * i) - w_w * di / (i_frg * i * i)
    j_p = j_e + i_f ** 2 * j_f
    residual = t_e * w_p - j_p * w_p * dw_p - (j_w * a + t_w) * w_w
    assert abs(residual) < 1e-9 * max(1.0, abs(t_e * w_p))


def test_road_load_eq3():
    d = Driveline(P)
    r = P.wheel_radius_m
    assert_allclose(d.c_aero, 0.5 * P.air_density_kg_m3 * P.drag_area_m2 * r ** 3)
    assert_allclose(d.t_roll, P.vehicle_mass_kg * 9.81 * P.rolling_resistance_coeff * r)
    assert_allclose(d.j_w, P.vehicle_mass_kg * r ** 2 + P.wheel_inertia_kg_m2)


@pytest.mark.parametrize("w_f,loss_w", [(400.0, 130.0), (650.0, 210.0), (525.0, 170.0)])
def test_flywheel_loss_linear_seed_values(w_f, loss_w):
    p = P.replace(clutch_drag_torque_nm=0.0)
    d = Driveline(p)
    d.w_f = w_f
    d.e_stored0 = d.stored_energy()
    dt = 0.001
    d.step(ActuatorCommand(0.0, 0.0, p.cvt_ratio_min, 0.0, 0.0, 0.0, 0.0), dt)
    # free flywheel: eq. (5) P_f = -J_f w_f dw_f/dt equals the loss
    p_f = -p.flywheel_inertia_kg_m2 * w_f * (d.w_f - w_f) / dt
    assert_allclose(p_f, loss_w, rtol=2e-3)
    assert_allclose(d.book.flywheel_loss, loss_w * dt, rtol=2e-3)
    assert_allclose(d.stored_energy(), 0.5 * p.flywheel_inertia_kg_m2 * d.w_f ** 2)   # eq. (4)


def test_energy_books_have_one_field_per_book_key():
    """Every book the plant adds to is one of BOOK_KEYS (the residual sums exactly those), in that order."""
    import ast
    import flywheel_hybrid.model as model_package
    # the source beside the package's (uncompiled) __init__: a module mypyc compiled in place reports
    # a __file__ of its own (``model/flywheel_hybrid/model/books.cpython-311-...so``), not the .py
    src = os.path.join(os.path.dirname(model_package.__file__), "books.py")
    tree = ast.parse(open(src, encoding="utf-8").read())
    init = next(f for c in tree.body if isinstance(c, ast.ClassDef) and c.name == "EnergyBooks"
                for f in c.body if isinstance(f, ast.FunctionDef) and f.name == "__init__")
    fields = [t.attr for st in init.body if isinstance(st, ast.Assign) for t in st.targets]
    assert fields == list(BOOK_KEYS)
    b = EnergyBooks()
    assert b.as_dict() == dict.fromkeys(BOOK_KEYS, 0.0)
    d = Driveline(load_params(), EngineMap(load_params()))
    assert list(d.books())[:len(BOOK_KEYS)] == list(BOOK_KEYS)


def test_open_clutch_drag_torque():
    p = P.replace(flywheel_loss_at_min_w=0.0, flywheel_loss_at_max_w=0.0, cvt_pump_torque_nm=0.0)
    d = Driveline(p)
    d.w_f = 500.0
    d.e_stored0 = d.stored_energy()
    dt = 0.001
    d.step(ActuatorCommand(0.0, 0.0, p.cvt_ratio_min, 0.0, 0.0, 0.0, 0.0), dt)
    torque = -p.flywheel_inertia_kg_m2 * (d.w_f - 500.0) / dt
    assert_allclose(torque, p.clutch_drag_torque_nm, rtol=1e-6)        # seed IV: 0.5 Nm


def test_c2_engagement_loss_is_eq12():
    """Engaging the flywheel onto the still primary dissipates half the flywheel's energy drop."""
    p = P.replace(**dict(LOSSLESS, cvt_primary_inertia_kg_m2=0.02))
    d = Driveline(p)
    d.w_f = 600.0
    d.e_stored0 = d.stored_energy()
    cap = p.clutch_engage_torque_nm
    e_f0 = 0.5 * p.flywheel_inertia_kg_m2 * d.w_f ** 2
    for _ in range(400):
        d.step(ActuatorCommand(0.0, 0.0, p.cvt_ratio_min, 0.0, cap, 0.0, 0.0), 0.001)
        if d.l2:
            break
    assert d.l2
    e_f1 = 0.5 * p.flywheel_inertia_kg_m2 * d.w_f ** 2
    eq12 = 0.5 * (e_f0 - e_f1)
    assert_allclose(d.book.c2_engagement, eq12, rtol=0.02)


def test_cvt_ratio_limits_and_rate():
    p = P
    d = locked_plant(p.replace(**LOSSLESS), w_w=30.0, ratio=1.0)
    dt = p.control_period_s
    for _ in range(10):
        d.step(ActuatorCommand(1.0, 20.0, 10.0, brake_torque_nm=0.0, **full(p)), dt)
    assert d.i <= 1.0 + 10 * dt * p.cvt_ratio_rate_max_per_s + 1e-12
    for _ in range(500):
        d.step(ActuatorCommand(1.0, 20.0, 10.0, brake_torque_nm=0.0, **full(p)), dt)
    assert d.i == pytest.approx(p.cvt_ratio_max)
    c = ComponentControllers(p)
    sp = Setpoints(9.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0)
    m = Driveline(p).measure()
    cmd = c.step(sp, m, dt)
    assert cmd.cvt_ratio == pytest.approx(p.cvt_ratio_min + p.cvt_ratio_rate_max_per_s * dt)


def test_pump_torque_on_primary():
    p = P.replace(**dict(LOSSLESS, cvt_pump_torque_nm=2.0))
    d = locked_plant(p, w_w=20.0)
    w_p = d.w_p
    dt = 0.001
    d.step(ActuatorCommand(1.0, 50.0, d.i, brake_torque_nm=0.0, **full(p)), dt)
    assert_allclose(d.book.cvt_pump, 2.0 * 0.5 * (w_p + d.w_p) * dt, rtol=1e-9)


def test_gamma_is_the_fuel_optimum():
    e = EngineMap(P)
    speeds = np.linspace(e.speed_min_rad_s, e.speed_max_rad_s, 300)
    for pw in (8e3, 15e3, 25e3, 40e3):
        w_opt = e.optimal_speed_for_power(pw)
        f_opt = e.fuel_g_s(w_opt, pw / w_opt)
        others = [e.fuel_g_s(w, pw / w) for w in speeds if pw / w <= e.full_load(w)]
        assert f_opt <= min(others) * 1.02      # Gamma is a smoothed fit of the raw optima
        assert_allclose(e.gamma(w_opt), pw / w_opt, rtol=0.03)
    lo, hi = e.line.best_range_rad_s
    k = int(np.argmin(e.line.bsfc_g_kwh))
    assert lo <= e.line.speed_rad_s[k] <= hi
    d = Driveline(P)
    assert_allclose(d.i_f, P.flywheel_min_speed_rad_s / lo)     # seed III: w_f^min at the range start


@pytest.mark.parametrize("p_wd,coupled", [(8000.0, False), (-6000.0, False), (5000.0, True), (30000.0, True)])
def test_eq10_online_step_matches_solve_ivp(p_wd, coupled):
    s = SteeringManagement(P)
    j = s.j_fp + P.cvt_primary_inertia_kg_m2 + (P.engine_inertia_kg_m2 if coupled else 0.0)
    w0, dt, n = 230.0, P.control_period_s, 300
    w = w0
    for _ in range(n):
        w = s.eq10_step(w, p_wd, coupled, dt)
    sol = solve_ivp(lambda t, y: [s.eq10_rhs(y[0], p_wd, coupled, j)], (0.0, n * dt), [w0],
                    rtol=1e-10, atol=1e-10)
    assert_allclose(w, sol.y[0, -1], rtol=1e-5)
    # the step's written-out slopes are eq10_rhs exactly (Heun: mean of the two slopes)
    k1 = s.eq10_rhs(w0, p_wd, coupled, j)
    k2 = s.eq10_rhs(w0 + dt * k1, p_wd, coupled, j)
    assert s.eq10_step(w0, p_wd, coupled, dt) == w0 + 0.5 * dt * (k1 + k2)


def test_engine_map_shared_by_map_parameters_only():
    from flywheel_hybrid.model import engine as engine_mod

    a = EngineMap.shared(P)
    assert EngineMap.shared(P.replace(vehicle_mass_kg=1500.0, flywheel_inertia_kg_m2=0.8)) is a
    b = EngineMap.shared(P.replace(fuel_map_scale=1.1))
    assert b is not a and b.fuel_g_s(300.0, 60.0) != a.fuel_g_s(300.0, 60.0)
    # the cache key holds every parameter the map is built from: record what EngineMap reads

    class Spy:
        def __init__(self, p):
            self.p, self.read = p, set()

        def __getattr__(self, name):
            self.read.add(name)
            return getattr(self.p, name)

    spy = Spy(P)
    EngineMap(spy)
    assert spy.read == set(engine_mod.MAP_PARAMETERS)


def test_mode_table_is_the_seed_table():
    table = {Mode.IDLE_1: (0, 0, 0), Mode.IDLE_2: (0, 0, 1), Mode.IDLE_3: (0, 1, 0), Mode.IDLE_4: (1, 0, 0),
             Mode.FLYWHEEL: (0, 1, 1), Mode.CHARGING: (1, 1, 0), Mode.DIRECT: (1, 0, 1), Mode.HYBRID: (1, 1, 1)}
    assert len(Mode) == 8
    for mode, row in table.items():
        assert mode.clutches == row
        assert Mode.from_clutches(*row) is mode


def test_pedal_map_and_inverse():
    m = PedalMap(P)
    d = m.step(Pedals(1.0, 0.0), 0.0)
    assert d.power_w == 0.0 and d.torque_nm == pytest.approx(P.pedal_max_drive_force_n * P.wheel_radius_m)
    d = m.step(Pedals(1.0, 0.0), 30.0)
    assert d.power_w == pytest.approx(P.pedal_max_drive_power_w)
    for f, v in ((1200.0, 5.0), (-3000.0, 10.0)):
        ped = m.pedals_for_force(f, v)
        assert m.step(ped, v).power_w == pytest.approx(f * v)


@pytest.mark.parametrize("values", [[math.nan, 0.0], [0.5, math.inf], [1.5, 0.0], [0.1]])
def test_signal_validation_refuses(values):
    with pytest.raises(SignalError):
        Pedals.from_values(values)


@pytest.mark.parametrize("driveline", ["hybrid", "direct"])
@pytest.mark.parametrize("cycle", SHIPPED)
def test_energy_books_close_on_every_cycle(cycle, driveline):
    r = run(P.replace(driveline=driveline), cycle, history=False)
    assert r["energy_residual_fraction"] < 0.005
    b = r["energy_kj"]
    # every loss is dissipation (>= 0), up to the discretisation of the step a clutch locks in
    assert all(v >= -1e-5 * b["fuel"] for k, v in b.items() if k not in ("stored_change", "residual"))


@pytest.mark.parametrize("driveline", ["hybrid", "direct"])
def test_halving_the_time_step(driveline):
    a = run(P.replace(driveline=driveline), "ece15", history=False)
    b = run(P.replace(driveline=driveline, control_period_s=0.005), "ece15", history=False)
    assert abs(b["fuel_g"] - a["fuel_g"]) / a["fuel_g"] < 0.005


@pytest.mark.parametrize("driveline", ["hybrid", "direct"])
def test_doubling_the_time_step_keeps_the_behaviour(driveline):
    """A coarser period must not change what the driveline does (regression: with the lock
    checked a step late, C1 chased its synchronisation at 20 ms and the flywheel ran empty)."""
    a = run(P.replace(driveline=driveline), "ece15", history=False)
    b = run(P.replace(driveline=driveline, control_period_s=0.02), "ece15", history=False)
    assert abs(b["fuel_g"] - a["fuel_g"]) / a["fuel_g"] < 0.005
    assert b["engine_starts"] == a["engine_starts"] and b["trace_miss_s"] == 0.0
    if driveline == "hybrid":
        assert b["flywheel_speed_min_rad_s"] > P.flywheel_min_speed_rad_s - 10.0


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.04])
def test_clutch_locks_at_the_end_of_the_step_its_slip_crosses_zero(dt):
    """C1 engaging the running engine onto the flywheel-tied primary locks in the step whose
    slip changes sign, however long the step, and the snap's loss closes the books."""
    p = P
    d = Driveline(p)
    d.l2 = True
    d.w_p = d.w_f / d.i_f
    d.engine_on = True
    d.w_e = d.w_p - 1.5                      # synchronised to within the steering's 2 rad/s
    d.e_stored0 = d.stored_energy()
    cap = p.clutch_engage_torque_nm
    cmd = ActuatorCommand(1.0, 0.0, p.cvt_ratio_min, cap, p.clutch_max_torque_nm, 0.0, 0.0)
    n = 0
    while not d.l1 and n < 1000:
        d.step(cmd, dt)
        n += 1
    # the slip closes at cap / J_e + cap / J_group: the lock comes in the first step that ends
    # within the lock tolerance or beyond zero (one step for 10 and 40 ms)
    rate = cap / p.engine_inertia_kg_m2 + cap / (p.cvt_primary_inertia_kg_m2 + d.i_f ** 2 * p.flywheel_inertia_kg_m2)
    assert d.l1 and n == math.ceil((1.5 - p.clutch_lock_speed_tol_rad_s) / rate / dt)
    assert d.w_e == d.w_p and d.measure().c1_locked == 1.0
    b = d.books()
    assert abs(b["residual"]) < 1e-6 * max(1.0, b["fuel"] + b["c1_engagement"])


def test_reproduction_protocol():
    """Calibrated direct within 3 % of 6.7 l/100 km; hybrid predicted with no tuning."""
    d = run(P.replace(driveline="direct"), "ece15", history=False)
    h = run(P.replace(driveline="hybrid"), "ece15", history=False)
    assert abs(d["fuel_l_per_100km"] - 6.7) / 6.7 < 0.03
    assert 4.5 <= h["fuel_l_per_100km_charge_corrected"] <= 5.5
    assert h["engine_starts"] == 2
    assert h["flywheel_speed_min_rad_s"] == pytest.approx(P.flywheel_min_speed_rad_s, abs=10.0)
    assert h["flywheel_speed_max_rad_s"] == pytest.approx(P.flywheel_max_speed_rad_s, abs=2.0)
    assert d["trace_miss_s"] == 0.0 and h["trace_miss_s"] == 0.0


def test_core_imports_no_ros():
    code = ("import sys, flywheel_hybrid.model.sim, flywheel_hybrid.params, flywheel_hybrid.ros.contract, "
            "flywheel_hybrid.studies.report, flywheel_hybrid.studies.calibration, flywheel_hybrid.ros.recording, "
            "flywheel_hybrid.ros.msg_defs_text, flywheel_hybrid.studies.design; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_msgs', 'rosgraph_msgs', "
            "'builtin_interfaces', 'rcl_interfaces')]; print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_cycles_shipped_and_distances():
    c = load_cycle("ece15")
    assert c.duration_s == 195.0
    assert_allclose(c.distance_m, 1014.6, atol=0.5)
    assert_allclose(load_cycle("nedc").distance_m, 11013.0, rtol=2e-3)
    assert c.speed(13.0) == pytest.approx(15 / 3.6 * 0.5, rel=1e-3)
