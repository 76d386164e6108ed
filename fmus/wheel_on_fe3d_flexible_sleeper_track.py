"""WheelOnFE3DFlexibleSleeperTrack.fmu -- a rigid wheelset on Model 4, the 3D FE track on
Timoshenko-beam sleepers, contacts solved inside.

Per rail: ``vehicle_force_left``, ``contact_force_right``, ...; reduced at
initialisation. All behaviour is in ``trackcore.fmi.WheelOnTrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
wheel = importlib.import_module(_BUNDLE + ".fmi.wheel")


class WheelOnFE3DFlexibleSleeperTrack(wheel.WheelOnTrackSlave):
    description = ("Rigid wheelset (two Hertz contacts) and irregularity on Model 4 (Shih et al., ICSV24 "
                   "2017), the 3D FE full track on Timoshenko-beam sleepers reduced to a passive state- "
                   "space model; monolithic, implicit in the contacts.")
    model = "fe3d_flexible_sleeper"
