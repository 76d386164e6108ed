"""The native wheel-on-track FMU (``trackcore export MODEL --wheel-on-track``) of each
system model declares what the pythonfmu wheel-on-track FMU of that model
declares.  Reference: the pythonfmu FMU's model description (built by
``build_fmus.build``), compared field by field as in test_native_twins.py (every
variable with name, value reference, type, causality, variability, initial,
description, unit, start, min, max; unit definitions; default experiment; outputs and
their dependencies; initial unknowns).  Exported with the default parameters, which are
the pythonfmu FMU's start values."""
from __future__ import annotations

import pytest

from test_native_twins import _compare

MODELS = {"WheelOnTwoDofTrack": "two_dof", "WheelOnFE2DTrack": "fe2d", "WheelOnFE3DBallastTrack": "fe3d_ballast",
          "WheelOnFE3DRigidSleeperTrack": "fe3d_rigid_sleeper",
          "WheelOnFE3DFlexibleSleeperTrack": "fe3d_flexible_sleeper"}


def _native(name, tmp_path):
    from trackcore.export import export_model

    path, _ = export_model(MODELS[name], out=tmp_path / f"{name}.fmu", interface="wheel_on_track",
                           model_identifier=name)
    return str(path)


def test_native_wheel_model_description_equals_the_pythonfmu_one(fmus, tmp_path):
    _compare(fmus["WheelOnTwoDofTrack"], _native("WheelOnTwoDofTrack", tmp_path))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["WheelOnFE2DTrack", "WheelOnFE3DBallastTrack", "WheelOnFE3DRigidSleeperTrack",
                                  "WheelOnFE3DFlexibleSleeperTrack"])
def test_native_wheel_model_description_equals_the_pythonfmu_one_reduced(fmus, tmp_path, name):
    _compare(fmus[name], _native(name, tmp_path))
