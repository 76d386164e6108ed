"""WheelOnTwoDofTrack.fmu -- a wheel (half wheelset), its Hertz contact and an irregularity
on Model 1, the 2-dof co-running track, integrated together inside the FMU.

Input ``vehicle_force`` [N, down, the static load included]; outputs contact force,
wheel and rail motion. All behaviour is in ``trackcore.fmi.WheelOnTrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
wheel = importlib.import_module(_BUNDLE + ".fmi.wheel")


class WheelOnTwoDofTrack(wheel.WheelOnTrackSlave):
    description = ("Wheel (unsprung mass), Hertz contact and irregularity on Model 1 (Shih et al., "
                   "ICSV24 2017), the 2-dof co-running half track; monolithic, implicit in the contact.")
    model = "two_dof"
