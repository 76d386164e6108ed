"""FE3DRigidSleeperTrack.fmu -- Model 3 of Shih et al. (2017), the 3D FE full track on
rigid sleepers.

Both rails (Timoshenko beams) on rigid sleepers (mass M_s, roll inertia M_s L_sl^2/12,
a railpad at each rail seat, two ballast spring-dashpots under the seats), reduced to a
small passive state-space model at initialisation.  Inputs ``wheel_force_left`` and
``wheel_force_right`` [N, positive pressing the rail down]; outputs
``rail_displacement_left/right`` [m, positive down] and ``rail_velocity_left/right``
[m/s] under the loads.  Built by ``build_fmus.py``, which bundles trackcore into the
FMU's resources; all behaviour is in ``trackcore.fmi.TrackSlave``.
"""
import importlib

_BUNDLE = "trackcore"  # build_fmus.py writes the name of the copy bundled in the FMU here
fmi = importlib.import_module(_BUNDLE + ".fmi")


class FE3DRigidSleeperTrack(fmi.TrackSlave):
    description = ("Model 3 (Shih et al., ICSV24 2017): 3D FE full track, both Timoshenko rails on rigid "
                   "sleepers (bounce and roll), reduced to a passive state-space model; exact zero-order-hold "
                   "stepping.")
    model = "fe3d_rigid_sleeper"
