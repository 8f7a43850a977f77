"""Parameters of the flywheel hybrid driveline, declared once, per component.

Each component has a typed, frozen configuration class whose fields declare its parameters
(name, default = the shipped value, unit, valid range, source, meaning), one module per
component group: ``run`` (run and monitor), ``vehicle``, ``engine``, ``cvt``, ``clutches``,
``flywheel``, ``strategy``, ``driver``, ``controllers``, ``graph`` (graph and vehicle bus).
``schema`` collects them (``COMPONENTS``, ``SCHEMA``); ``core`` holds :class:`Params`, the
validated flat view the model core reads (``p.vehicle_mass_kg``; ``p.component("engine")``
gives the typed :class:`EngineConfig`), and loads ROS 2 parameter files; ``docs`` generates
``docs/PARAMETERS.md`` and ``config/driveline.yaml`` from the same declarations.

The engine and CVT maps are no parameters: they are tables of data files (``config/engine_map.yaml``,
``config/cvt_efficiency.yaml``, written by ``scripts/make_maps.py``) named by the parameters
``engine_map_file`` and ``cvt_efficiency_file``.

Sources are written as ``seed <section>`` (Serrarens 1998), ``[S] <reference>`` (a cited
published value), ``assumed`` (an engineering choice the seed does not make) or
``calibrated`` (fitted openly, ``flywheel-hybrid calibrate``).

This package imports no ROS package.
"""
from flywheel_hybrid.params.core import (CONFIG_DIR_CANDIDATES, ParamView, Params, config_dir, config_dirs,
                                         default_config_files, drivelines, load_from_args, load_params, map_file_path,
                                         parse_override, read_map_file, read_param_file)
from flywheel_hybrid.params.docs import config_yaml, param_types_py, schema_markdown
from flywheel_hybrid.params.schema import COMPONENTS, MAP_TABLES, SCHEMA, SPECS, component_names
from flywheel_hybrid.params.spec import ParameterError, ParamSpec, check_value, param, yaml_load

__all__ = ["CONFIG_DIR_CANDIDATES", "COMPONENTS", "MAP_TABLES", "SCHEMA", "SPECS", "ParamSpec", "ParamView",
           "ParameterError", "Params", "check_value", "component_names", "config_dir", "config_dirs", "config_yaml",
           "default_config_files", "drivelines", "load_from_args", "load_params", "map_file_path", "param",
           "param_types_py", "parse_override", "read_map_file", "read_param_file", "schema_markdown", "yaml_load"]
