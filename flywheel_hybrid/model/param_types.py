"""The parameter set as the model core sees it: every parameter and its type (ROS-free).

Generated from the parameter schema (``flywheel_hybrid/params``) by ``scripts/gen_docs.py``;
do not edit.  :class:`flywheel_hybrid.params.Params` provides these attributes; the model
annotates its parameter sets with :class:`ParamSet` so that ``p.<name>`` has its type, and the
components that read parameters every tick keep a :class:`ModelParams` copy (:func:`model_params`).
"""
from __future__ import annotations

from typing import Any, Final, Protocol

PARAMETER_NAMES: Final = (
    "air_density_kg_m3", "bus_bitrate", "bus_channel", "bus_interface", "bus_log_format",
    "bus_lost_after_cycles", "bus_max_frame_age_s", "c2_max_closing_slip_rad_s", "charge_at_standstill",
    "charge_sustaining_max_runs", "charge_sustaining_tolerance_rad_s", "clutch_drag_torque_nm",
    "clutch_engage_torque_nm", "clutch_lock_speed_tol_rad_s", "clutch_max_torque_nm", "control_period_s",
    "cvt_eff_ratio", "cvt_eff_table", "cvt_eff_torque_nm", "cvt_efficiency_file", "cvt_lossless",
    "cvt_primary_inertia_kg_m2", "cvt_pump_torque_nm", "cvt_ratio_max", "cvt_ratio_min",
    "cvt_ratio_rate_max_per_s", "cvt_ratio_time_constant_s", "cycle", "decouple_flywheel_at_standstill",
    "derive_flywheel_gear_ratio", "direct_min_engine_speed_rad_s", "drag_area_m2", "drive_quality_iwr_max_pct",
    "drive_quality_iwr_min_pct", "drive_quality_max_excursion_s", "drive_quality_rating_limit_pct",
    "drive_quality_rmsse_max_m_s", "drive_quality_sample_period_s", "driveline", "driver_preview_s",
    "driver_speed_gain_1_s", "ecms_equivalence_factor", "ecms_reference_speed_rad_s", "ecms_soc_gain",
    "ecms_start_band_rad_s", "engine_best_range_bsfc_tolerance", "engine_cutoff_min_speed_rad_s",
    "engine_friction_torque_nm", "engine_fuel_cutoff", "engine_full_load_torque_nm", "engine_idle_fuel_g_s",
    "engine_idle_speed_rad_s", "engine_inertia_kg_m2", "engine_map_file", "engine_map_fuel_g_s",
    "engine_map_speed_rad_s", "engine_map_torque_nm", "engine_rev_limit_band_rad_s",
    "engine_speed_gain_nm_per_rad_s", "engine_start_fuel_g", "engine_sync_rate_rad_s2", "final_drive_ratio",
    "flywheel_gear_ratio", "flywheel_inertia_kg_m2", "flywheel_initial_speed_rad_s", "flywheel_loss_at_max_w",
    "flywheel_loss_at_min_w", "flywheel_max_speed_rad_s", "flywheel_min_speed_rad_s",
    "flywheel_overspeed_margin", "flywheel_window_action", "fuel_density_kg_l", "fuel_lower_heating_value_j_kg",
    "fuel_map_scale", "graph_nodes", "graph_start_timeout_s", "heartbeat_timeout_s", "hybrid_strategy",
    "launch_engine_speed_rad_s", "lockstep", "lockstep_realtime", "lockstep_timeout_s", "lockstep_wake",
    "pedal_max_brake_force_n", "pedal_max_drive_force_n", "pedal_max_drive_power_w", "plant_overspeed_margin",
    "realtime_lock_memory", "realtime_priority", "record_dir", "recorder_take_period_s", "results_file",
    "rolling_resistance_coeff", "spin_mode", "standstill_speed_m_s", "trace_miss_tolerance_m_s",
    "vehicle_mass_kg", "wheel_inertia_kg_m2", "wheel_radius_m", "window_boost_exit_ratio_fraction",
    "window_direct_exit_fraction", "window_guard_band_rad_s", "window_lead_time_s",
)


class ParamSet(Protocol):
    """The attributes of a parameter set (units and ranges: docs/PARAMETERS.md)."""

    air_density_kg_m3: float
    bus_bitrate: int
    bus_channel: str
    bus_interface: str
    bus_log_format: str
    bus_lost_after_cycles: int
    bus_max_frame_age_s: float
    c2_max_closing_slip_rad_s: float
    charge_at_standstill: bool
    charge_sustaining_max_runs: int
    charge_sustaining_tolerance_rad_s: float
    clutch_drag_torque_nm: float
    clutch_engage_torque_nm: float
    clutch_lock_speed_tol_rad_s: float
    clutch_max_torque_nm: float
    control_period_s: float
    cvt_eff_ratio: tuple[float, ...]
    cvt_eff_table: tuple[float, ...]
    cvt_eff_torque_nm: tuple[float, ...]
    cvt_efficiency_file: str
    cvt_lossless: bool
    cvt_primary_inertia_kg_m2: float
    cvt_pump_torque_nm: float
    cvt_ratio_max: float
    cvt_ratio_min: float
    cvt_ratio_rate_max_per_s: float
    cvt_ratio_time_constant_s: float
    cycle: str
    decouple_flywheel_at_standstill: bool
    derive_flywheel_gear_ratio: bool
    direct_min_engine_speed_rad_s: float
    drag_area_m2: float
    drive_quality_iwr_max_pct: float
    drive_quality_iwr_min_pct: float
    drive_quality_max_excursion_s: float
    drive_quality_rating_limit_pct: float
    drive_quality_rmsse_max_m_s: float
    drive_quality_sample_period_s: float
    driveline: str
    driver_preview_s: float
    driver_speed_gain_1_s: float
    ecms_equivalence_factor: float
    ecms_reference_speed_rad_s: float
    ecms_soc_gain: float
    ecms_start_band_rad_s: float
    engine_best_range_bsfc_tolerance: float
    engine_cutoff_min_speed_rad_s: float
    engine_friction_torque_nm: tuple[float, ...]
    engine_fuel_cutoff: bool
    engine_full_load_torque_nm: tuple[float, ...]
    engine_idle_fuel_g_s: float
    engine_idle_speed_rad_s: float
    engine_inertia_kg_m2: float
    engine_map_file: str
    engine_map_fuel_g_s: tuple[float, ...]
    engine_map_speed_rad_s: tuple[float, ...]
    engine_map_torque_nm: tuple[float, ...]
    engine_rev_limit_band_rad_s: float
    engine_speed_gain_nm_per_rad_s: float
    engine_start_fuel_g: float
    engine_sync_rate_rad_s2: float
    final_drive_ratio: float
    flywheel_gear_ratio: float
    flywheel_inertia_kg_m2: float
    flywheel_initial_speed_rad_s: float
    flywheel_loss_at_max_w: float
    flywheel_loss_at_min_w: float
    flywheel_max_speed_rad_s: float
    flywheel_min_speed_rad_s: float
    flywheel_overspeed_margin: float
    flywheel_window_action: str
    fuel_density_kg_l: float
    fuel_lower_heating_value_j_kg: float
    fuel_map_scale: float
    graph_nodes: str
    graph_start_timeout_s: float
    heartbeat_timeout_s: float
    hybrid_strategy: str
    launch_engine_speed_rad_s: float
    lockstep: bool
    lockstep_realtime: bool
    lockstep_timeout_s: float
    lockstep_wake: str
    pedal_max_brake_force_n: float
    pedal_max_drive_force_n: float
    pedal_max_drive_power_w: float
    plant_overspeed_margin: float
    realtime_lock_memory: bool
    realtime_priority: int
    record_dir: str
    recorder_take_period_s: float
    results_file: str
    rolling_resistance_coeff: float
    spin_mode: str
    standstill_speed_m_s: float
    trace_miss_tolerance_m_s: float
    vehicle_mass_kg: float
    wheel_inertia_kg_m2: float
    wheel_radius_m: float
    window_boost_exit_ratio_fraction: float
    window_direct_exit_fraction: float
    window_guard_band_rad_s: float
    window_lead_time_s: float


class ModelParams:
    """The values of a parameter set as typed attributes (the compiled core reads fields).

    A node's parameter set holds only its own components' parameters: those it lacks stay unset
    here too, and reading one raises the set's own AttributeError (which names the component).
    """

    air_density_kg_m3: float
    bus_bitrate: int
    bus_channel: str
    bus_interface: str
    bus_log_format: str
    bus_lost_after_cycles: int
    bus_max_frame_age_s: float
    c2_max_closing_slip_rad_s: float
    charge_at_standstill: bool
    charge_sustaining_max_runs: int
    charge_sustaining_tolerance_rad_s: float
    clutch_drag_torque_nm: float
    clutch_engage_torque_nm: float
    clutch_lock_speed_tol_rad_s: float
    clutch_max_torque_nm: float
    control_period_s: float
    cvt_eff_ratio: tuple[float, ...]
    cvt_eff_table: tuple[float, ...]
    cvt_eff_torque_nm: tuple[float, ...]
    cvt_efficiency_file: str
    cvt_lossless: bool
    cvt_primary_inertia_kg_m2: float
    cvt_pump_torque_nm: float
    cvt_ratio_max: float
    cvt_ratio_min: float
    cvt_ratio_rate_max_per_s: float
    cvt_ratio_time_constant_s: float
    cycle: str
    decouple_flywheel_at_standstill: bool
    derive_flywheel_gear_ratio: bool
    direct_min_engine_speed_rad_s: float
    drag_area_m2: float
    drive_quality_iwr_max_pct: float
    drive_quality_iwr_min_pct: float
    drive_quality_max_excursion_s: float
    drive_quality_rating_limit_pct: float
    drive_quality_rmsse_max_m_s: float
    drive_quality_sample_period_s: float
    driveline: str
    driver_preview_s: float
    driver_speed_gain_1_s: float
    ecms_equivalence_factor: float
    ecms_reference_speed_rad_s: float
    ecms_soc_gain: float
    ecms_start_band_rad_s: float
    engine_best_range_bsfc_tolerance: float
    engine_cutoff_min_speed_rad_s: float
    engine_friction_torque_nm: tuple[float, ...]
    engine_fuel_cutoff: bool
    engine_full_load_torque_nm: tuple[float, ...]
    engine_idle_fuel_g_s: float
    engine_idle_speed_rad_s: float
    engine_inertia_kg_m2: float
    engine_map_file: str
    engine_map_fuel_g_s: tuple[float, ...]
    engine_map_speed_rad_s: tuple[float, ...]
    engine_map_torque_nm: tuple[float, ...]
    engine_rev_limit_band_rad_s: float
    engine_speed_gain_nm_per_rad_s: float
    engine_start_fuel_g: float
    engine_sync_rate_rad_s2: float
    final_drive_ratio: float
    flywheel_gear_ratio: float
    flywheel_inertia_kg_m2: float
    flywheel_initial_speed_rad_s: float
    flywheel_loss_at_max_w: float
    flywheel_loss_at_min_w: float
    flywheel_max_speed_rad_s: float
    flywheel_min_speed_rad_s: float
    flywheel_overspeed_margin: float
    flywheel_window_action: str
    fuel_density_kg_l: float
    fuel_lower_heating_value_j_kg: float
    fuel_map_scale: float
    graph_nodes: str
    graph_start_timeout_s: float
    heartbeat_timeout_s: float
    hybrid_strategy: str
    launch_engine_speed_rad_s: float
    lockstep: bool
    lockstep_realtime: bool
    lockstep_timeout_s: float
    lockstep_wake: str
    pedal_max_brake_force_n: float
    pedal_max_drive_force_n: float
    pedal_max_drive_power_w: float
    plant_overspeed_margin: float
    realtime_lock_memory: bool
    realtime_priority: int
    record_dir: str
    recorder_take_period_s: float
    results_file: str
    rolling_resistance_coeff: float
    spin_mode: str
    standstill_speed_m_s: float
    trace_miss_tolerance_m_s: float
    vehicle_mass_kg: float
    wheel_inertia_kg_m2: float
    wheel_radius_m: float
    window_boost_exit_ratio_fraction: float
    window_direct_exit_fraction: float
    window_guard_band_rad_s: float
    window_lead_time_s: float

    def __init__(self, p: ParamSet) -> None:
        self._source = p
        for name in PARAMETER_NAMES:
            if hasattr(p, name):
                setattr(self, name, getattr(p, name))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._source, name)          # only for a parameter the set lacks


def model_params(p: ParamSet) -> ModelParams:
    """``p`` as :class:`ModelParams` (``p`` itself when it is one already)."""
    return p if isinstance(p, ModelParams) else ModelParams(p)
