"""WheelOnFE3DRigidSleeperTrack.fmu -- a rigid wheelset with a Hertz contact on each rail
of Model 3, the 3D FE track on rigid sleepers.

Inputs and outputs per rail (``_left``, ``_right``); the track is reduced at
initialisation. All behaviour is in ``trackcore.fmi.WheelOnTrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
wheel = importlib.import_module(_BUNDLE + ".fmi.wheel")


class WheelOnFE3DRigidSleeperTrack(wheel.WheelOnTrackSlave):
    description = ("Rigid wheelset (two Hertz contacts) and irregularity on Model 3 (Shih et al., ICSV24 "
                   "2017), the 3D FE full track on rigid sleepers reduced to a passive state-space "
                   "model; monolithic, implicit in the contacts.")
    model = "fe3d_rigid_sleeper"
