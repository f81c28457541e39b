"""skibot from Python: the skiing robot of the Robotica 2009 paper, simulated in Rust.

    import skibot
    summary = skibot.run(preset="paper", seed=3)            # a whole run, its summary
    sim = skibot.Sim(overrides={"terrain.slope_deg": 8.0})  # the upper level stepped from here
    obs = sim.reset(seed=1)
    while obs is not None:
        obs = sim.step(curvature=0.0, stance_height=0.20)
    print(sim.outcome, sim.summary()["time_s"])

`obs` is what the paper's upper level gets at each of its steps (30 Hz): the lower level's
report (`obs["lower"]`: inclination, stability index, speed, margins...), the GPS speed and
perception (`obs["perception"]`: the gates seen, the tracked target). `Sim.truth()` gives the
plant's true state for analysis. Scenario errors are ValueError naming the field.

Gymnasium environments (`pip install skibot[gym]`): `skibot/Slalom-v0` (see skibot.envs).
"""

from ._skibot import Sim as _Sim, run as _run, presets  # noqa: F401

__all__ = ["Sim", "run", "presets", "toml_value"]


def toml_value(v):
    """A Python value as a TOML value (what `--set KEY=VALUE` takes)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if v != v or v in (float("inf"), float("-inf")):
            return {float("inf"): "inf", float("-inf"): "-inf"}.get(v, "nan")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as a TOML value")


def _overrides(overrides):
    return [(k, toml_value(v)) for k, v in (overrides or {}).items()]


def _flatten(table, prefix=""):
    """A nested scenario dict as {dotted key: value}: tables are walked, lists kept whole."""
    out = {}
    for k, v in table.items():
        if not isinstance(k, str):
            raise TypeError(f"scenario key {k!r} is not a string")
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _resolve(scenario, preset, overrides):
    """(file, preset, overrides as pairs) from a scenario given as a file, a dict or nothing.

    A dict is a scenario file's contents as Python values (`{"terrain": {"slope_deg": 10}}`),
    over the default or over its own `"preset"`; `overrides` apply after it."""
    if isinstance(scenario, dict):
        table = dict(scenario)
        own = table.pop("preset", None)
        if own is not None and preset is not None and own != preset:
            raise ValueError(f"preset given twice: {own!r} in the scenario and {preset!r}")
        merged = _flatten(table)
        merged.update(overrides or {})
        return None, own if own is not None else preset, _overrides(merged)
    if scenario is not None and not isinstance(scenario, (str, bytes)) and not hasattr(scenario, "__fspath__"):
        raise TypeError("scenario must be a file path, a dict or None")
    if scenario is not None and not isinstance(scenario, str):
        import os
        scenario = os.fsdecode(scenario)
    return scenario, preset, _overrides(overrides)


class Sim(_Sim):
    """One scenario (a file path, a dict of a scenario file's contents, a preset or the
    default, with `overrides` as {dotted key: value}), run after run. See the module's doc."""

    def __new__(cls, scenario=None, preset=None, overrides=None, builtin=False):
        return super().__new__(cls, *_resolve(scenario, preset, overrides), builtin)


def run(scenario=None, preset=None, overrides=None, seed=None):
    """Runs a scenario (a file path, a dict, a preset or the default) to the end with its own
    upper level; returns the summary (a dict)."""
    return _run(*_resolve(scenario, preset, overrides), seed)


try:  # the environments register themselves when Gymnasium is there
    from . import envs  # noqa: F401
except ImportError:  # pragma: no cover
    pass
