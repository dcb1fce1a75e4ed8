"""The effect catalogue of the discrepancy workflow lives in :mod:`track_dyn_ros.model.effects`
(effects are model extensions: pure physics). Re-exported here for the workflow's users;
``ModelConfig`` is :class:`~track_dyn_ros.model.spec.BaselineSpec`: a ModelSpec with the
workflow's baseline defaults."""
from __future__ import annotations

from track_dyn_ros.model.effects import EFFECTS, Effect, ExtraParameter, build_track_model, effect, register_effect
from track_dyn_ros.model.spec import BaselineSpec, ModelSpec

__all__ = ["EFFECTS", "Effect", "ExtraParameter", "ModelConfig", "ModelSpec", "build_track_model", "effect",
           "register_effect"]

#: The baseline specification with fields overridden (beam rail, mass sleepers, one pad spring).
ModelConfig = BaselineSpec
