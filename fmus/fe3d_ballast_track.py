"""FE3DBallastTrack.fmu -- Model 5 of Shih et al. (2017): flexible (Timoshenko-beam)
sleepers on a brick-element ballast layer, as a half track about the centre line
(symmetric load: the same force on both rails).

Input ``wheel_force`` [N, positive pressing the rail down] on each rail; outputs
``rail_displacement`` [m, positive down] and ``rail_velocity`` [m/s] under it.  All
behaviour is in ``trackcore.fmi.TrackSlave``.  The model is reduced by its registry
strategy (rational Arnoldi, ``trackcore.reduction.arnoldi_reduce``, made for 10^5 dofs;
passive and stable by congruence, poles checked).  The FMU ships the reduced model of its default parameters
(resources/reduced_models/, written by ``build_fmus.py``): initialisation with the
defaults builds the full system (~3 s, to validate the parameters) and reads it.  Other
parameter values are reduced at initialisation (~25-35 s on this 2-core machine for the
default mesh) and cached on disk (``$TRACKCORE_CACHE`` or ~/.cache/trackcore), so a
later initialisation with them, in any process, reads the cache.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
fmi = importlib.import_module(_BUNDLE + ".fmi")


class FE3DBallastTrack(fmi.TrackSlave):
    description = ("Model 5 (Shih et al., ICSV24 2017): half track (symmetric load), Timoshenko rail and "
                   "Timoshenko-beam sleepers on an eight-node-brick ballast layer (trapezoidal section, rigid "
                   "ground), Krylov-reduced to a passive state-space model; exact zero-order-hold stepping.")
    model = "fe3d_ballast"
