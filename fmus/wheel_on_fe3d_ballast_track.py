"""WheelOnFE3DBallastTrack.fmu -- a wheel, its Hertz contact and an irregularity on
Model 5, flexible sleepers on a brick-element ballast layer (half track, symmetric load).

Ships the reduced model of the default parameters (2 kHz band, as FE3DBallastTrack.fmu);
other parameters are reduced at initialisation and disk-cached.  All behaviour is in
``trackcore.fmi.WheelOnTrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
wheel = importlib.import_module(_BUNDLE + ".fmi.wheel")


class WheelOnFE3DBallastTrack(wheel.WheelOnTrackSlave):
    description = ("Wheel (unsprung mass), Hertz contact and irregularity on Model 5 (Shih et al., "
                   "ICSV24 2017): half track, Timoshenko rail and sleepers on an eight-node-brick ballast "
                   "layer, reduced (rational Arnoldi, 2 kHz) to a passive state-space model; monolithic, "
                   "implicit in the contact.")
    model = "fe3d_ballast"
