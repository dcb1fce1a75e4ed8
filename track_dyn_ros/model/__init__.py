"""Physics of the ballasted track; pure numpy/scipy, no ROS import anywhere below this package.

The model API, importable from here (each name is loaded from its module on first use, so
``import track_dyn_ros.model`` costs nothing)::

    from track_dyn_ros.model import TrackModel, default_frequencies
    model = TrackModel.from_preset("track_a", "vertical")
    response = model.evaluate(default_frequencies())
    response.decay_rate()

Modules: spec (ModelSpec), track (TrackModel, Support, TrackResponse), rail (FERail, BeamRailModel), sleeper
(FlexibleSleeper, MassSleeper), pad (RailPad), parameters (presets), measurement (MeasurementSet,
FrequencyResponse), decay (EN 15461 decay rates), waveguide (free waves), section (56E1 meshes),
hammer_test (synthetic hammer tests).
"""
from __future__ import annotations

import importlib
from typing import Any

#: Public name -> the module (under track_dyn_ros.model) that defines it.
_EXPORTS = {
    "TrackModel": "track", "Support": "track", "TrackResponse": "track",
    "FERail": "rail", "BeamRailModel": "rail",
    "FlexibleSleeper": "sleeper", "MassSleeper": "sleeper",
    "RailPad": "pad",
    "TrackParameters": "parameters", "SleeperParameters": "parameters", "ParameterError": "parameters",
    "load_preset": "parameters", "load_parameters_file": "parameters", "load_sleeper_preset": "parameters",
    "available_presets": "parameters",
    "MeasurementSet": "measurement", "FrequencyResponse": "measurement", "MeasurementError": "measurement",
    "Quantity": "measurement", "Direction": "direction",
    "ModelSpec": "spec",
    "DecayRate": "decay", "decay_rate": "decay", "measured_decay_rate": "decay",
    "third_octave_bands": "decay",
    "FreeRailWaves": "waveguide", "default_frequencies": "waveguide", "solve_free_waves": "waveguide",
    "rail_56e1": "section",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
