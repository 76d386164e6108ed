"""WheelOnFE3DFlexibleSleeperTrack.fmu -- a wheelset on Model 4 of Shih et al. (2017), the 3D FE full track on flexible sleepers, reduced at initialisation.

A wheel on this track, with its Hertz contact and a built-in irregularity, integrated
together inside the FMU (the stiff contact is solved here, in internal steps of at most
``time_step``).  Inputs ``vehicle_force_left/right`` [N, positive down, the static load included] and ``irregularity_left/right`` [m]; outputs per rail with ``_left`` / ``_right``: contact force, wheel and rail displacement and velocity.  All behaviour is in
``trackcore.fmi.WheelOnTrackSlave``; built by ``build_fmus.py``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
fmi = importlib.import_module(_BUNDLE + ".fmi")


class WheelOnFE3DFlexibleSleeperTrack(fmi.WheelOnTrackSlave):
    description = ("Rigid wheelset (two Hertz contacts) and irregularity on Model 4 (Shih et al., ICSV24 2017), the 3D FE full track on Timoshenko-beam sleepers reduced to a passive state-space model; monolithic, implicit in the contacts.")
    model = "fe3d_flexible_sleeper"
