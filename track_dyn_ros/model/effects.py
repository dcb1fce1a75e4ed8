"""The catalogue of physical effects a simple track model may lack (used by the discrepancy
workflow, :mod:`track_dyn_ros.inverse.discrepancy`).

A :class:`~track_dyn_ros.model.spec.ModelSpec` says which model is used and which effects are
switched on; :meth:`ModelSpec.model` (or :func:`build_track_model`) turns it, the track
parameters and the effects' own extra parameters into a
:class:`~track_dyn_ros.model.track.TrackModel`. Each :class:`Effect` names a model extension,
says what it means physically, where it is expected to act (directions and a frequency range),
which extra parameters it brings (with bounds), and how it changes the model.

A new effect is one instance registered with :func:`register_effect`; the workflow finds it in
:data:`EFFECTS` and needs no change.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Mapping

import numpy as np

from track_dyn_ros.model.direction import Direction
from track_dyn_ros.model.kinds import sleeper_kind_of
from track_dyn_ros.model.parameters import TrackParameters
from track_dyn_ros.model.spec import ModelSpec
from track_dyn_ros.model.track import Support, TrackModel


@dataclass(frozen=True)
class ExtraParameter:
    """A parameter an effect adds: start value and bounds, in its own unit; ``log`` says whether
    the fit works on its logarithm (positive scale parameters) or on the value itself."""

    name: str
    start: float
    lower: float
    upper: float
    unit: str = "-"
    log: bool = False

    def __post_init__(self) -> None:
        if not self.lower <= self.start <= self.upper:
            raise ValueError(f"{self.name}: start must lie within [lower, upper]")
        if self.log and self.lower <= 0:
            raise ValueError(f"{self.name}: a log-scaled parameter needs lower > 0")


@dataclass(frozen=True)
class Effect:
    """A named model extension for the discrepancy workflow.

    name, description (the physics in words); directions and band_hz (where it is expected to
    act); parameters (extra, fitted with the track parameters); configure (changes the model
    specification, e.g. the rail kind); modify (changes the built model, e.g. its supports);
    applies (whether the effect can be added to a specification)."""

    name: str
    description: str
    directions: tuple[str, ...]
    band_hz: tuple[float, float]
    parameters: tuple[ExtraParameter, ...] = ()
    configure: Callable[[ModelSpec], ModelSpec] = lambda spec: spec
    modify: Callable[[TrackModel, TrackParameters, Mapping[str, float]], TrackModel] | None = None
    applies: Callable[[ModelSpec], bool] = field(default=lambda spec: True)


EFFECTS: dict[str, Effect] = {}


def register_effect(effect: Effect) -> Effect:
    if effect.name in EFFECTS:
        raise ValueError(f"effect {effect.name!r} is already registered")
    EFFECTS[effect.name] = effect
    return effect


def effect(name: str) -> Effect:
    """The registered effect ``name``; ValueError naming the known ones otherwise."""
    try:
        return EFFECTS[name]
    except KeyError:
        raise ValueError(f"effects: unknown effect {name!r}; registered: {sorted(EFFECTS)}") from None


def build_track_model(params: TrackParameters, direction: str, spec: ModelSpec,
                      extra: Mapping[str, float] | None = None) -> TrackModel:
    """The TrackModel of ``spec`` for ``params`` with the effects' ``extra`` parameter values
    (missing ones take the spec's or their start values)."""
    return spec.model(params, direction, extra)


# --------------------------------------------------------------------------- the catalogue
_BOTH = tuple(d.value for d in Direction)

def _test_bay(model: TrackModel) -> tuple[int, int]:
    """Indices of the two sleepers bounding the mid-span excitation bay."""
    x = model.support_positions
    xm = model.mid_span_x()
    right = int(np.searchsorted(x, xm))
    return right - 1, right


def _stiffening_pad(model: TrackModel, params: TrackParameters, extra) -> TrackModel:
    beta = extra["pad_stiffening_exponent"]
    pads: dict[int, object] = {}
    supports = []
    for s in model.supports:
        if s.pad is not None and id(s.pad) not in pads:
            pads[id(s.pad)] = s.pad.replace(frequency_exponent=beta, reference_frequency_hz=100.0)
        supports.append(Support(s.position, pads[id(s.pad)] if s.pad is not None else None, s.sleeper))
    return model.with_supports(supports)


def _hanging_sleepers(model: TrackModel, params: TrackParameters, extra) -> TrackModel:
    # the same sleeper (its registered kind) on a fraction of the ballast
    left, right = _test_bay(model)
    supports = list(model.supports)
    for index, key in ((left, "support_fraction_before"), (right, "support_fraction_after")):
        kind = sleeper_kind_of(supports[index].sleeper)
        sleeper = kind.build(params.sleeper, params.ballast.scaled(extra[key]))
        supports[index] = Support(supports[index].position, supports[index].pad, sleeper)
    return model.with_supports(supports)


def _irregular_spacing(model: TrackModel, params: TrackParameters, extra) -> TrackModel:
    # the sleeper beyond the excited bay moves; the one before it stays where the measured
    # excitation offset is referred to, so that the hammer stays at the middle of the bay
    left, right = _test_bay(model)
    x = model.support_positions.copy()
    x[right] = x[left] + extra["test_bay_length_factor"] * params.sleeper_spacing
    supports = [Support(float(p), s.pad, s.sleeper) for p, s in zip(x, model.supports)]
    return model.with_supports(supports)


register_effect(Effect(
    name="flexible_sleeper",
    description="Bending modes of the monobloc sleeper (a Timoshenko beam on ballast instead of a "
                "rigid half-sleeper mass): resonances 100-1000 Hz that the rail feels through stiff "
                "pads (paper §2.4, §4.1).",
    directions=_BOTH, band_hz=(100.0, 1000.0),
    configure=lambda spec: replace(spec, sleeper="flexible"),
    applies=lambda spec: spec.sleeper != "flexible"))

register_effect(Effect(
    name="pad_stiffening",
    description="Frequency-dependent rail-pad stiffness: elastomer pads stiffen with frequency, "
                "k(f) = k(100 Hz) (f/100 Hz)^beta, which raises the decay rate above ~1 kHz "
                "(paper §2.3, §3.2).",
    directions=_BOTH, band_hz=(500.0, 5000.0),
    parameters=(ExtraParameter("pad_stiffening_exponent", 0.1, 0.0, 0.5),),
    modify=_stiffening_pad))

register_effect(Effect(
    name="cross_section_deformation",
    description="Deformation of the rail cross-section (web bending, foot flapping): the 2.5D FE "
                "rail instead of a Timoshenko beam; matters above ~1.5 kHz (paper §1, §4.2).",
    directions=_BOTH, band_hz=(1500.0, 5000.0),
    configure=lambda spec: replace(spec, rail="fe"),
    applies=lambda spec: spec.rail != "fe"))

register_effect(Effect(
    name="hanging_sleepers",
    description="Voided (hanging) sleepers at the test point: the ballast under the two sleepers "
                "bounding the excited bay carries only a fraction of its nominal stiffness and "
                "damping, softening the track below ~500 Hz.",
    directions=_BOTH, band_hz=(40.0, 500.0),
    parameters=(ExtraParameter("support_fraction_before", 0.5, 0.0, 1.0),
                ExtraParameter("support_fraction_after", 0.5, 0.0, 1.0)),
    modify=_hanging_sleepers))

register_effect(Effect(
    name="distributed_pad",
    description="The rail pad as three springs across the foot instead of one: the vertical pad "
                "stiffness then also resists roll of the rail, which matters laterally (paper §4.3).",
    directions=(Direction.LATERAL.value,), band_hz=(40.0, 1000.0),
    configure=lambda spec: replace(spec, pad_config="three"),
    applies=lambda spec: spec.pad_config == "one"))

register_effect(Effect(
    name="irregular_spacing",
    description="Irregular sleeper spacing at the test point: the excited bay is longer or shorter "
                "than nominal (the sleeper beyond it is displaced), which moves the local "
                "pinned-pinned resonance of the point mobility.",
    directions=_BOTH, band_hz=(300.0, 2000.0),
    parameters=(ExtraParameter("test_bay_length_factor", 1.0, 0.6, 1.4),),
    modify=_irregular_spacing))
