"""Figure 8 of the paper (Section 3.2.2): rigid (Model 3) against flexible (Model 4)
sleepers with soft (32.5 MN/m) and stiff (130 MN/m) ballast, both with the damping
ratio of the nominal ballast (:meth:`TrackParameters.with_same_damping_ratio`: c_b
scales with sqrt(k_b / 65 MN/m)), equal loads on both rails, with the analytical
solution (rigid sleeper) for reference.  Computed and reported by
:func:`trackcore.studies.figure7.stiffness_study`.
"""
from __future__ import annotations

from .figure7 import stiffness_study

#: Ballast stiffnesses per half sleeper of Fig. 8 [N/m].
BALLAST_STIFFNESSES = (32.5e6, 130e6)

STUDY = stiffness_study(
    "figure8", "Figure 8: Models 3 and 4 with soft (32.5 MN/m) and stiff (130 MN/m) ballast",
    "Figure 8: rigid vs flexible sleepers, soft and stiff ballast",
    "Paper: similar phenomena as with the nominal parameters (Fig. 6b): the sleeper flexibility "
    "mainly lowers the second resonance.",
    "ballast_stiffness", "k_b", BALLAST_STIFFNESSES)
