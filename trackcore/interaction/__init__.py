"""Wheel-rail interaction: time-domain impact simulation on every track model.

A wheel (half a wheelset) on the half-track models, a rigid wheelset on the two-rail
models, with an optional primary suspension, on a non-linear Hertz contact, excited by
a wheel flat (through the wheel-centre trajectory), a rounded flat, a dipped joint, a
sinusoidal roughness or a measured profile, integrated together with the track's passive
reduced state space (or, for verification, its full FE model with Newmark).  SI units.
Formulas, derivations and sources: ``docs/interaction.md``.

    from trackcore.interaction import simulate_impact, WheelFlat
    res = simulate_impact("fe2d", irregularity=WheelFlat(0.05), speed=100 / 3.6)
    res.summary()["peak_contact_force_n"]
"""
from .contact import HertzContact, contact_ellipse, hertz_constant, hertz_force, linearised_stiffness, \
    static_compression
from .irregularity import (KINDS, DippedJoint, Irregularity, RoundedFlat, Sine, TabulatedProfile, WheelFlat,
                           make_irregularity, rail_profile_trajectory, read_profile_csv, wheel_centre_trajectory)
from .result import CSV_COLUMNS, SUMMARY_KEYS, ImpactResult, loss_of_contact_time
from .solver import DEFAULT_TIME_STEP, METHODS, integrate, make_stepper, simulate_impact, split_parameters
from .stepper import (InteractionStepper, ModalDecomposition, ModalTrack, NewmarkTrack, RigidTrack, VehicleStepper,
                      check_time_step, foh_coefficients, modal_decomposition, solve_contact)
from .track import DEFAULT_F_MAX, DEFAULT_TOLERANCE, ImpactTrack, build_track
from .vehicle import Vehicle, VehicleModel

__all__ = [
    "simulate_impact", "make_stepper", "integrate", "split_parameters", "build_track", "ImpactTrack", "ImpactResult",
    "InteractionStepper", "ModalTrack", "ModalDecomposition", "modal_decomposition", "NewmarkTrack", "RigidTrack", "VehicleStepper",
    "Vehicle", "VehicleModel", "HertzContact", "hertz_constant", "contact_ellipse", "hertz_force",
    "linearised_stiffness", "static_compression", "Irregularity", "WheelFlat", "RoundedFlat", "DippedJoint",
    "Sine", "TabulatedProfile", "make_irregularity", "wheel_centre_trajectory", "rail_profile_trajectory",
    "read_profile_csv", "KINDS", "CSV_COLUMNS", "SUMMARY_KEYS", "loss_of_contact_time", "check_time_step",
    "foh_coefficients", "solve_contact", "DEFAULT_F_MAX", "DEFAULT_TOLERANCE", "DEFAULT_TIME_STEP", "METHODS",
]
