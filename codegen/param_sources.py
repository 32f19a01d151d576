"""Where a config holds each C parameter field (PARAMETER_SOURCES, a view of the one parameter
table, codegen/param_table.py) and how a loaded config is read at such a place (value_at).

Read by config validation (codegen/config.py: the values it checks the constraints on, the keys its
messages name), by the controllers (codegen/controllers.py: Param.config_key, hence the spec's
config_key) and by the binding (simulation/params.py: params_from_config reads a config at the
spec's config_key through value_at). Pure Python: a run imports it.
"""
from codegen.param_table import PARAMETERS, FieldSource

__all__ = ["FieldSource", "PARAMETER_SOURCES", "MISSING", "value_at"]


# Where a config holds each C parameter field: a view of the one parameter table (max_angle is a
# code constant, in no row of this view).
PARAMETER_SOURCES = {name: row.source for name, row in PARAMETERS.items() if row.source is not None}
MISSING = object()  # value_at: the config has nothing at that path


def value_at(cfg, path):
    """What a config (a Config, or a dict of validated sections) holds at a FieldSource path;
    MISSING where it has no such section or attribute."""
    path, _, window = path.partition("[")
    call = path.endswith("()")
    section, *rest = path.removesuffix("()").split(".")
    obj = cfg.get(section, MISSING) if isinstance(cfg, dict) else getattr(cfg, section, MISSING)
    for part in rest:
        if obj is None or obj is MISSING or not hasattr(obj, part):
            return MISSING
        obj = getattr(obj, part)
    if obj is None or obj is MISSING:
        return MISSING
    if call:
        obj = obj()
    if window:
        lo, hi = window.rstrip("]").split(":")
        obj = obj[int(lo):int(hi)]
    return obj
