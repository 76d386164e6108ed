"""FE2DTrack.fmu -- Model 2 of Shih et al. (2017), the 2D FE half track.

Timoshenko rail on discrete sleepers (railpad, half sleeper mass, ballast), reduced to a
small passive state-space model at initialisation.  Input ``wheel_force`` [N, positive
pressing the rail down]; outputs ``rail_displacement`` [m, positive down] and
``rail_velocity`` [m/s] at the load point.  Built by ``build_fmus.py``, which bundles
trackcore into the FMU's resources; all behaviour is in ``trackcore.fmi.TrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
fmi = importlib.import_module(_BUNDLE + ".fmi")


class FE2DTrack(fmi.TrackSlave):
    description = ("Model 2 (Shih et al., ICSV24 2017): 2D FE half track, Timoshenko rail on discrete "
                   "sleepers, reduced to a passive state-space model; exact zero-order-hold stepping.")
    model = "fe2d"
