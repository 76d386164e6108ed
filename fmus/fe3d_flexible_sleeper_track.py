"""FE3DFlexibleSleeperTrack.fmu -- Model 4 of Shih et al. (2017), the 3D FE full track on
flexible sleepers.

Both rails (Timoshenko beams) on Timoshenko-beam sleepers (mass M_s spread along
L_sl, a railpad at each rail seat, a ballast spring-dashpot 2 k_b / n_s at each of the
n_s = 14 sleeper nodes), reduced to a small passive state-space model at
initialisation.  Inputs ``wheel_force_left`` and ``wheel_force_right`` [N, positive
pressing the rail down]; outputs ``rail_displacement_left/right`` [m, positive down]
and ``rail_velocity_left/right`` [m/s] under the loads.  Built by ``build_fmus.py``,
which bundles trackcore into the FMU's resources; all behaviour is in
``trackcore.fmi.TrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
fmi = importlib.import_module(_BUNDLE + ".fmi")


class FE3DFlexibleSleeperTrack(fmi.TrackSlave):
    description = ("Model 4 (Shih et al., ICSV24 2017): 3D FE full track, both Timoshenko rails on "
                   "Timoshenko-beam sleepers on distributed ballast springs, reduced to a passive state-space "
                   "model; exact zero-order-hold stepping.")
    model = "fe3d_flexible_sleeper"
