"""TwoDofTrack.fmu -- Model 1 of Shih et al. (2017), the 2-dof co-running track.

Input ``wheel_force`` [N, positive pressing the rail down]; outputs ``rail_displacement``
[m, positive down] and ``rail_velocity`` [m/s].  Built by ``build_fmus.py``, which bundles
trackcore into the FMU's resources; all behaviour is in ``trackcore.fmi.TrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
fmi = importlib.import_module(_BUNDLE + ".fmi")


class TwoDofTrack(fmi.TrackSlave):
    description = ("Model 1 (Shih et al., ICSV24 2017): 2-dof co-running half track, rail and half-sleeper "
                   "masses over L_eff on railpad and ballast. Exact zero-order-hold stepping.")
    model = "two_dof"
