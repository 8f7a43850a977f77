"""The validated parameter set (:class:`Params`, a flat view of the component configurations),
parameter files, map data files, overrides and the cross-checks between parameters.

This module imports no ROS package.
"""
from __future__ import annotations

import os
from typing import Any, Iterable, Mapping

import yaml

from flywheel_hybrid.params.schema import COMPONENTS, MAP_TABLES, SCHEMA, SHIPPED_MAP_FILES, SPECS, component_names
from flywheel_hybrid.params.spec import ParameterError, check_value, yaml_load

_PKG_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CONFIG_DIR_CANDIDATES = (
    os.path.join(os.path.dirname(_PKG_DIR), "config"),
    os.path.join(_PKG_DIR, "config"),
)


def config_dirs() -> list[str]:
    """Where shipped ``config/`` files may be: next to the package, then each ``share/flywheel_hybrid/config``
    of ``AMENT_PREFIX_PATH``."""
    return list(CONFIG_DIR_CANDIDATES) + _share_config_dirs()


def config_dir() -> str:
    """The shipped ``config/`` directory (the first of :func:`config_dirs` holding the parameter and map files)."""
    names = ("driveline.yaml",) + tuple(SHIPPED_MAP_FILES.values())
    for base in config_dirs():
        if all(os.path.isfile(os.path.join(base, n)) for n in names):
            return base
    raise ParameterError(f"cannot find the shipped config/ files {list(names)} next to the package or in"
                         " share/flywheel_hybrid")


def default_config_files() -> list[str]:
    """Return the shipped parameter files (ROS 2 params-file layout): ``config/driveline.yaml``."""
    return [os.path.join(config_dir(), "driveline.yaml")]


def _share_config_dirs() -> list[str]:
    out = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            out.append(os.path.join(prefix, "share", "flywheel_hybrid", "config"))
    return out


def map_file_path(file_param: str, value: str) -> str:
    """The data file a map file parameter names ('' = the shipped one)."""
    return value or os.path.join(config_dir(), SHIPPED_MAP_FILES[file_param])


def _read_yaml(path: str, what: str):
    try:
        with open(path, encoding="utf-8-sig") as f:
            return yaml_load(f)
    except OSError as e:
        raise ParameterError(f"{what} {path}: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ParameterError(f"{what} {path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except yaml.YAMLError as e:
        raise ParameterError(f"{what} {path}: not valid YAML: {' '.join(str(e).split())}") from None


def read_map_file(file_param: str, path: str) -> dict[str, tuple]:
    """The tables of one map data file (a YAML mapping ``table_name: [values]``), checked one by one."""
    doc = _read_yaml(path, "map file")
    tables = MAP_TABLES[file_param]
    if not isinstance(doc, dict):
        raise ParameterError(f"map file {path}: expected a mapping of the tables {list(tables)}")
    unknown = [k for k in doc if k not in tables]
    missing = [t for t in tables if t not in doc]
    if unknown or missing:
        raise ParameterError(f"map file {path} ({file_param}): unknown tables {unknown}, missing tables {missing}")
    return {t: check_value(SPECS[t], doc[t], path) for t in tables}


class Params(Mapping):
    """Validated, immutable parameter set with attribute access (``p.vehicle_mass_kg``): the flat
    view of the component configurations (``p.component("engine")`` gives the typed one)."""

    def __init__(self, values: Mapping[str, Any], sources: Mapping[str, str] | None = None):
        missing = [n for n in SPECS if n not in values]
        if missing:
            raise ParameterError(f"missing parameters: {missing}")
        unknown = [n for n in values if n not in SPECS]
        if unknown:
            raise ParameterError(f"unknown parameters: {unknown}")
        sources = dict(sources or {})
        self._adopt({n: check_value(SPECS[n], values[n], sources.get(n, "")) for n in SPECS}, sources)

    def _adopt(self, vals: dict[str, Any], sources: dict[str, str]) -> None:
        """Take values that each passed ``check_value``, then check across them."""
        object.__setattr__(self, "_values", vals)
        object.__setattr__(self, "_sources", sources)
        for k, v in vals.items():          # plain attributes: fast access in the control loop
            object.__setattr__(self, k, v)
        _check_cross(self)

    def __getattr__(self, name: str) -> Any:
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        raise AttributeError("Params is immutable; use replace()")

    def __getitem__(self, k):
        return self._values[k]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def replace(self, **changes: Any) -> "Params":
        """Return a copy with some values changed; a changed map file parameter reads its tables
        again unless they are given too.  The changed values are checked, the others were when
        this set was made (a sweep replaces a few values per variant; checking the map tables
        again took a tenth of a compiled run), and the cross-field checks run on the whole."""
        vals = dict(self._values)
        src = dict(self._sources)
        for k, v in changes.items():
            if k not in SPECS:
                raise ParameterError(f"unknown parameter '{k}'")
            vals[k] = check_value(SPECS[k], v, "override")
            src[k] = "override"
        for file_param, tables in MAP_TABLES.items():
            if file_param in changes and not any(t in changes for t in tables):
                path = map_file_path(file_param, vals[file_param])
                vals.update(read_map_file(file_param, path))
                src.update(dict.fromkeys(tables, path))
        out = Params.__new__(Params)
        out._adopt(vals, src)
        return out

    def source_of(self, name: str) -> str:
        """Return the file (or 'override'/'default') a value came from."""
        return self._sources.get(name, "default")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict of all values."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self._values.items()}

    def component(self, name: str):
        """The typed configuration of one component (``vehicle``, ``engine``, ... see ``COMPONENTS``)."""
        return COMPONENTS[name](**{n: self._values[n] for n in component_names((name,))})

    def view(self, components: Iterable[str], owner: str) -> "ParamView":
        """The parameters of some components only (what a node declares), as a :class:`ParamView`."""
        return ParamView(self, components, owner)


class ParamView:
    """Attribute access to the parameters of some components of a :class:`Params`; any other
    parameter raises AttributeError naming the component it belongs to (a node reads only what
    it declares)."""

    def __init__(self, p: Params, components: Iterable[str], owner: str):
        components = tuple(components)
        object.__setattr__(self, "_owner", owner)
        object.__setattr__(self, "_components", components)
        for n in component_names(components):
            object.__setattr__(self, n, p[n])

    def __getattr__(self, name: str):
        spec = SPECS.get(name)
        if spec is None:
            raise AttributeError(name)
        raise AttributeError(f"parameter '{name}' belongs to component '{spec.component}', which {self._owner}"
                             f" does not declare (its components: {list(self._components)})")

    def __setattr__(self, name, value):
        raise AttributeError("ParamView is immutable")


def _check_cross(p: Params) -> None:
    def bad(msg):
        raise ParameterError(msg)

    if p.flywheel_max_speed_rad_s <= p.flywheel_min_speed_rad_s:
        bad("parameter 'flywheel_max_speed_rad_s' must exceed 'flywheel_min_speed_rad_s'")
    if not p.flywheel_min_speed_rad_s <= p.flywheel_initial_speed_rad_s <= p.flywheel_max_speed_rad_s:
        bad(f"parameter 'flywheel_initial_speed_rad_s' ({p.flywheel_initial_speed_rad_s:g}) must lie in the flywheel"
            f" window 'flywheel_min_speed_rad_s' .. 'flywheel_max_speed_rad_s' ({p.flywheel_min_speed_rad_s:g} .."
            f" {p.flywheel_max_speed_rad_s:g} rad/s)")
    if p.lockstep_realtime and p.realtime_priority == 1:
        bad("parameter 'realtime_priority' must be 0 or >= 2 with 'lockstep_realtime': the recorder then runs at "
            "SCHED_FIFO priority 1, below every node of the chain")
    if p.drive_quality_iwr_max_pct <= p.drive_quality_iwr_min_pct:
        bad("parameter 'drive_quality_iwr_max_pct' must exceed 'drive_quality_iwr_min_pct'")
    if p.cvt_ratio_max <= p.cvt_ratio_min:
        bad("parameter 'cvt_ratio_max' must exceed 'cvt_ratio_min'")
    ns, nt = len(p.engine_map_speed_rad_s), len(p.engine_map_torque_nm)
    if ns < 2 or nt < 2:
        bad("parameters 'engine_map_speed_rad_s' and 'engine_map_torque_nm' need >= 2 breakpoints")
    if len(p.engine_map_fuel_g_s) != ns * nt:
        bad(f"parameter 'engine_map_fuel_g_s' has {len(p.engine_map_fuel_g_s)} values, expected"
            f" {ns} speeds x {nt} torques = {ns * nt}")
    for name in ("engine_full_load_torque_nm", "engine_friction_torque_nm"):
        if len(p[name]) != ns:
            bad(f"parameter '{name}' has {len(p[name])} values, expected one per map speed ({ns})")
    nq, nr = len(p.cvt_eff_torque_nm), len(p.cvt_eff_ratio)
    if nq < 2 or nr < 2:
        bad("parameters 'cvt_eff_torque_nm' and 'cvt_eff_ratio' need >= 2 breakpoints")
    if len(p.cvt_eff_table) != nq * nr:
        bad(f"parameter 'cvt_eff_table' has {len(p.cvt_eff_table)} values, expected {nq * nr}")
    for name in ("engine_map_speed_rad_s", "engine_map_torque_nm", "cvt_eff_torque_nm",
                 "cvt_eff_ratio"):
        _check_even(name, p[name])
    if p.engine_map_torque_nm[0] != 0.0:
        bad("parameter 'engine_map_torque_nm' must start at 0 Nm")
    w_lo, w_hi = p.engine_map_speed_rad_s[0], p.engine_map_speed_rad_s[-1]
    for name in ("engine_idle_speed_rad_s", "launch_engine_speed_rad_s", "direct_min_engine_speed_rad_s"):
        if not w_lo <= p[name] <= w_hi:
            bad(f"parameter '{name}' ({p[name]:g} rad/s) lies outside the engine map's speeds"
                f" 'engine_map_speed_rad_s' ({w_lo:g} .. {w_hi:g} rad/s)")
    j_e = p.engine_inertia_kg_m2
    e_start = p.engine_start_fuel_g * 1e-3 * p.fuel_lower_heating_value_j_kg
    if e_start < 0.5 * j_e * p.engine_idle_speed_rad_s ** 2:
        bad("parameter 'engine_start_fuel_g' is too small to bring the engine inertia to idle speed"
            f" ({e_start:.0f} J < {0.5 * j_e * p.engine_idle_speed_rad_s ** 2:.0f} J)")


def _check_even(name: str, xs: tuple) -> None:
    d = [b - a for a, b in zip(xs, xs[1:])]
    if any(x <= 0 for x in d):
        raise ParameterError(f"parameter '{name}' must be strictly increasing")
    if max(d) - min(d) > 1e-6 * max(abs(xs[0]), abs(xs[-1]), 1.0):
        raise ParameterError(f"parameter '{name}' must be evenly spaced")


def read_param_file(path: str) -> dict[str, Any]:
    """Read one ROS 2 parameter YAML file (``node: ros__parameters:`` layout).

    All ``ros__parameters`` blocks of the file are merged (the wildcard ``/**`` block and
    named node blocks alike).  Unknown parameter names are refused, and so are map tables
    (they live in the data file their map file parameter names).

    Raises
    ------
    ParameterError
        When the file is missing, not YAML, not in the ROS layout, or names an unknown
        parameter.
    """
    doc = _read_yaml(path, "parameter file")
    if not isinstance(doc, dict):
        raise ParameterError(f"parameter file {path}: expected 'node_name: ros__parameters:' blocks")
    out: dict[str, Any] = {}
    for node, block in doc.items():
        if not isinstance(block, dict) or "ros__parameters" not in block:
            raise ParameterError(f"parameter file {path}: block '{node}' has no ros__parameters")
        params = block["ros__parameters"] or {}
        if not isinstance(params, dict):
            raise ParameterError(f"parameter file {path}: block '{node}': ros__parameters is not a mapping")
        for k, v in params.items():
            if k == "use_sim_time":
                continue
            if k not in SPECS:
                raise ParameterError(f"parameter file {path}: unknown parameter '{k}'")
            if SPECS[k].map_file:
                raise ParameterError(f"parameter file {path}: '{k}' is a map table; it is read from the data file"
                                     f" named by '{SPECS[k].map_file}'")
            out[k] = check_value(SPECS[k], v, path)
    return out


def load_params(files: Iterable[str] | None = None, overrides: Mapping[str, Any] | None = None
                ) -> Params:
    """Load and validate a parameter set.

    Parameters
    ----------
    files : iterable of str, optional
        Parameter YAML files, later files override earlier ones.  Default: the shipped
        ``config/driveline.yaml``.
    overrides : mapping, optional
        Final values by name (e.g. from ``--set name=value``).

    Returns
    -------
    Params
        The validated set; the map tables read from the files its map file parameters name.
    """
    files = list(files) if files is not None else default_config_files()
    values: dict[str, Any] = {s.name: s.default for s in SCHEMA}
    sources: dict[str, str] = {}
    for path in files:
        for k, v in read_param_file(path).items():
            values[k] = v
            sources[k] = path
    overrides = dict(overrides or {})
    for k, v in overrides.items():
        if k not in SPECS:
            raise ParameterError(f"unknown parameter '{k}'")
        values[k] = check_value(SPECS[k], v, "override")
        sources[k] = "override"
    for file_param, tables in MAP_TABLES.items():
        path = map_file_path(file_param, values[file_param])
        for t, v in read_map_file(file_param, path).items():
            if t not in overrides:
                values[t] = v
                sources[t] = path
    return Params(values, sources)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``name=value`` (value as YAML scalar) into a checked pair."""
    if "=" not in text:
        raise ParameterError(f"override {text!r}: expected name=value")
    name, raw = text.split("=", 1)
    name = name.strip()
    if name not in SPECS:
        raise ParameterError(f"override {text!r}: unknown parameter '{name}'")
    spec = SPECS[name]
    try:
        value = raw.strip() if spec.kind == "string" else yaml_load(raw)
    except yaml.YAMLError:
        raise ParameterError(f"override {text!r}: the value is not a YAML scalar or list") from None
    return name, check_value(spec, value, "override")


def load_from_args(args, driveline: str | None = None):
    """Parameter set of a command: the shipped files, then ``args.params`` files, then
    ``args.set`` overrides (``NAME=VALUE``), ``args.cycle`` and ``driveline``."""
    overrides = dict(parse_override(s) for s in args.set)
    if driveline:
        overrides["driveline"] = driveline
    overrides["cycle"] = args.cycle
    return load_params(default_config_files() + list(args.params), overrides)


def drivelines(choice: str) -> list[str]:
    """``both`` -> both drivelines (direct first), else the one named."""
    return ["direct", "hybrid"] if choice == "both" else [choice]
