"""Bad parameters and bad cycle files are refused with a clear reason (no ROS)."""
import os

import pytest

from flywheel_hybrid.cli import main as cli_main
from flywheel_hybrid.model.cycles import CycleError, load_cycle
from flywheel_hybrid.params import (COMPONENTS, MAP_TABLES, ParameterError, SPECS, component_names,
                                    default_config_files, load_params, map_file_path, parse_override, read_map_file,
                                    read_param_file)


def write(tmp_path, name, text):
    path = os.path.join(tmp_path, name)
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return path


@pytest.mark.parametrize("line,needle", [
    ("vehicle_mass_kg: -5.0", "below the valid range"),
    ("vehicle_mass_kg: 1.0e+9", "above the valid range"),
    ("vehicle_mass_kg: 'heavy'", "expected a number"),
    ("driveline: 'electric'", "is not one of"),
    ("engine_fuel_cutoff: 3", "expected a bool"),
    ("no_such_parameter: 1.0", "unknown parameter"),
    ("graph_start_timeout_s: 'soon'", "expected a number"),
    ("cvt_ratio_min: .nan", "not finite"),
])
def test_bad_parameter_file_names_parameter_and_file(tmp_path, line, needle):
    path = write(tmp_path, "bad.yaml", f"/**:\n  ros__parameters:\n    {line}\n")
    with pytest.raises(ParameterError) as e:
        load_params(default_config_files() + [path])
    msg = str(e.value)
    assert needle in msg
    assert "bad.yaml" in msg
    assert line.split(":")[0] in msg


def test_cross_checks():
    p = load_params()
    with pytest.raises(ParameterError, match="flywheel_max_speed_rad_s"):
        p.replace(flywheel_max_speed_rad_s=300.0)
    with pytest.raises(ParameterError, match="engine_map_fuel_g_s"):
        p.replace(engine_map_fuel_g_s=[1.0, 2.0])
    with pytest.raises(ParameterError, match="engine_start_fuel_g"):
        p.replace(engine_start_fuel_g=0.0)


def test_not_ros_layout_and_missing_file(tmp_path):
    with pytest.raises(ParameterError, match="ros__parameters"):
        read_param_file(write(tmp_path, "x.yaml", "vehicle_mass_kg: 1000.0\n"))
    with pytest.raises(ParameterError, match="not valid YAML"):
        read_param_file(write(tmp_path, "y.yaml", "/**: [unclosed\n"))
    with pytest.raises(ParameterError, match="nope.yaml"):
        read_param_file(os.path.join(tmp_path, "nope.yaml"))


def test_every_declared_parameter_is_in_config_and_back():
    seen = {}
    for f in default_config_files():
        seen.update(read_param_file(f))
    for file_param, tables in MAP_TABLES.items():           # the maps: tables of their data files
        seen.update(read_map_file(file_param, map_file_path(file_param, "")))
    assert set(seen) == set(SPECS), set(SPECS) ^ set(seen)
    for spec in SPECS.values():
        assert spec.unit and spec.source and spec.description and spec.component, spec.name


def test_a_map_table_is_no_parameter_and_its_file_is_checked(tmp_path):
    with pytest.raises(ParameterError, match="'engine_map_fuel_g_s' is a map table.*engine_map_file"):
        load_params(default_config_files() + [write(tmp_path, "m.yaml", "/**:\n  ros__parameters:\n"
                                                    "    engine_map_fuel_g_s: [1.0]\n")])
    with pytest.raises(ParameterError, match="missing tables.*engine_friction_torque_nm"):
        load_params(overrides={"engine_map_file": write(tmp_path, "e.yaml", "engine_map_speed_rad_s: [1.0]\n")})


def test_a_map_file_of_the_same_tables_gives_the_same_set(tmp_path):
    p = load_params()
    text = open(map_file_path("cvt_efficiency_file", ""), encoding="utf-8").read()
    q = p.replace(cvt_efficiency_file=write(tmp_path, "cvt.yaml", text))
    assert {k: q[k] for k in q if k != "cvt_efficiency_file"} == {k: p[k] for k in p if k != "cvt_efficiency_file"}
    scaled = text.replace("0.81", "0.71")         # table values only (the ratios have one decimal)
    assert q.replace(cvt_efficiency_file=write(tmp_path, "cvt2.yaml", scaled)).cvt_eff_table != p.cvt_eff_table


def test_component_configs_are_the_flat_set_grouped():
    p = load_params()
    engine = p.component("engine")
    assert type(engine).__name__ == "EngineConfig" and engine.fuel_map_scale == p.fuel_map_scale
    assert sum(len(component_names((c,))) for c in COMPONENTS) == len(SPECS)
    view = p.view(("vehicle",), "test")
    assert view.vehicle_mass_kg == p.vehicle_mass_kg
    with pytest.raises(AttributeError, match="belongs to component 'engine'"):
        view.engine_inertia_kg_m2


@pytest.mark.parametrize("text,needle", [
    ("time,speed\n0,0\n1,1\n", "header"),
    ("t_s,v_mps\n0,0\n1,abc\n", "line 3: not a number"),
    ("t_s,v_mps\n0,0\n1,-2\n", "line 3: negative speed"),
    ("t_s,v_mps\n0,0\n1,1\n1,2\n", "line 4: time 1.0 does not increase"),
    ("t_s,v_mps\n0,0\n1,nan\n", "line 3: value is not finite"),
    ("t_s,v_mps\n0,0\n", "at least two samples"),
    ("t_s,v_mps\n1,0\n2,0\n", "start at 0"),
    ("t_s,v_mps\n0,0,3\n1,1\n", "line 2: expected 2 columns"),
])
def test_bad_cycle_files(tmp_path, text, needle):
    path = write(tmp_path, "c.csv", text)
    with pytest.raises(CycleError) as e:
        load_cycle(path)
    assert needle in str(e.value)
    assert "c.csv" in str(e.value)


def test_unknown_cycle_name():
    with pytest.raises(CycleError, match="neither a shipped cycle"):
        load_cycle("ece99")


def test_cli_reports_errors_cleanly(tmp_path, capsys):
    assert cli_main(["simulate", "--cycle", "ece99", "--driveline", "direct"]) == 2
    assert "neither a shipped cycle" in capsys.readouterr().err
    assert cli_main(["simulate", "--set", "vehicle_mass_kg=-1", "--driveline", "direct"]) == 2
    assert "vehicle_mass_kg" in capsys.readouterr().err


def test_user_cycle_runs(tmp_path):
    path = write(tmp_path, "mine.csv", "t_s,v_mps\n0,0\n2,0\n8,6\n14,6\n20,0\n22,0\n")
    out = os.path.join(tmp_path, "o.json")
    # a 22 s trace is too short for the J2951 ratings to stay inside +-3 % (the model driver trails
    # a launch by a few tenths of a m/s): accepted here, judged in test_results.py
    assert cli_main(["simulate", "--cycle", path, "--json", out, "--allow-trace-miss"]) == 0
    import json
    doc = json.load(open(out))
    assert doc["cycle"]["name"] == "mine"
    assert doc["results"]["hybrid"]["trace_miss_s"] < 1.0
    assert doc["results"]["hybrid"]["drive_quality"]["rms_speed_error_km_h"] < 1.0


def test_bom_header_is_accepted_and_an_all_zero_cycle_refused(tmp_path):
    path = write(tmp_path, "bom.csv", "\ufefft_s,v_mps\n0,0\n10,5\n20,0\n")
    assert load_cycle(path).v_mps == (0.0, 5.0, 0.0)
    with pytest.raises(CycleError, match="0 throughout"):
        load_cycle(write(tmp_path, "zero.csv", "t_s,v_mps\n0,0\n10,0\n"))


def test_a_cycle_with_as_many_samples_as_seconds_but_uneven_spacing_is_read_right(tmp_path):
    c = load_cycle(write(tmp_path, "c.csv", "t_s,v_mps\n0,0\n1,0\n2.5,3\n"))
    assert c.speed(2.0) == pytest.approx(2.0) and c.speed(2.4) == pytest.approx(2.8)


@pytest.mark.parametrize("text", ["4.3e7", "4.3E+7", "43e6", "4.3e+07"])
def test_scientific_notation_is_a_number_in_files_and_overrides(tmp_path, text):
    path = write(tmp_path, "sci.yaml", f"/**:\n  ros__parameters:\n    fuel_lower_heating_value_j_kg: {text}\n")
    assert load_params(default_config_files() + [path]).fuel_lower_heating_value_j_kg == float(text)
    assert parse_override(f"fuel_lower_heating_value_j_kg={text}") == ("fuel_lower_heating_value_j_kg", float(text))
    quoted = write(tmp_path, "q.yaml", f"/**:\n  ros__parameters:\n    fuel_lower_heating_value_j_kg: '{text}'\n")
    with pytest.raises(ParameterError, match="expected a number"):
        load_params(default_config_files() + [quoted])


@pytest.mark.parametrize("override,needle", [
    ("flywheel_initial_speed_rad_s=100", "must lie in the flywheel window"),
    ("cvt_primary_inertia_kg_m2=0", "below the valid range"),
    ("engine_idle_speed_rad_s=50", "outside the engine map's speeds"),
    ("drive_quality_iwr_max_pct=-3", "must exceed 'drive_quality_iwr_min_pct'"),
    ("vehicle_mass_kg=[", "not a YAML scalar"),
])
def test_contradictory_or_impossible_values_are_refused_in_one_line(capsys, override, needle):
    assert cli_main(["simulate", "--driveline", "hybrid", "--set", override]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_lockstep_realtime_needs_a_chain_priority_above_the_recorders():
    """With lockstep_realtime the recorder runs at SCHED_FIFO 1: a chain at 1 too would not preempt it."""
    with pytest.raises(ParameterError, match="'realtime_priority' must be 0 or >= 2 with 'lockstep_realtime'"):
        load_params(overrides={"lockstep_realtime": True, "realtime_priority": 1})
    for prio in (0, 2):
        assert load_params(overrides={"lockstep_realtime": True, "realtime_priority": prio}).realtime_priority == prio
    assert load_params(overrides={"realtime_priority": 1}).realtime_priority == 1     # the real-time mode alone


def test_unreachable_calibration_target_is_one_line(capsys):
    assert cli_main(["calibrate", "--target", "0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "not reachable" in err and len(err.splitlines()) == 1
