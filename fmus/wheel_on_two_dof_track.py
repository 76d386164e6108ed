"""WheelOnTwoDofTrack.fmu -- a wheel on Model 1 of Shih et al. (2017), the 2-dof co-running track.

A wheel on this track, with its Hertz contact and a built-in irregularity, integrated
together inside the FMU (the stiff contact is solved here, in internal steps of at most
``time_step``).  Input ``vehicle_force`` [N, positive down, the static load included] and ``irregularity`` [m]; outputs ``contact_force`` [N], ``wheel_displacement`` [m], ``wheel_velocity`` [m/s], ``rail_displacement`` [m], ``rail_velocity`` [m/s].  All behaviour is in
``trackcore.fmi.WheelOnTrackSlave``; built by ``build_fmus.py``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
fmi = importlib.import_module(_BUNDLE + ".fmi")


class WheelOnTwoDofTrack(fmi.WheelOnTrackSlave):
    description = ("Wheel (unsprung mass), Hertz contact and irregularity on Model 1 (Shih et al., ICSV24 2017), the 2-dof co-running half track; monolithic, implicit in the contact.")
    model = "two_dof"
