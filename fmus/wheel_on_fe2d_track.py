"""WheelOnFE2DTrack.fmu -- a wheel, its Hertz contact and an irregularity on Model 2, the
2D FE half track (reduced at initialisation), integrated together inside.

The stiff contact is solved here; a vehicle couples through ``vehicle_force`` [N, down,
the static load included]. All behaviour is in ``trackcore.fmi.WheelOnTrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
wheel = importlib.import_module(_BUNDLE + ".fmi.wheel")


class WheelOnFE2DTrack(wheel.WheelOnTrackSlave):
    description = ("Wheel (unsprung mass), Hertz contact and irregularity on Model 2 (Shih et al., "
                   "ICSV24 2017), the 2D FE half track reduced to a passive state-space model; "
                   "monolithic, implicit in the contact.")
    model = "fe2d"
