"""Track parameters (paper Table 1), their validation, derived quantities (eqs. 1-3)
and the transformation to each model's inputs (Table 2).

All quantities are SI: m, kg, s, N, Pa.  Symbols in brackets are the paper's.

Damping of the two resilient layers can be given either as a viscous dashpot
(``railpad_damping`` c_p, ``ballast_damping`` c_b, in N s/m, Table 1 defaults) or
as a hysteretic loss factor (``railpad_loss_factor`` eta_p, ``ballast_loss_factor``
eta_b: complex stiffness k(1 + i eta)).  Setting a loss factor replaces that
layer's default dashpot; setting both explicitly is an error.  Hysteretic damping
is a frequency-domain idealisation (it is not causal), so the time-domain path
(reduction, stepping, FMUs) accepts viscous damping only and raises a
:class:`ParameterError` otherwise (see :meth:`TrackParameters.require_viscous`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import NamedTuple

__all__ = [
    "ParameterError",
    "ResourceError",
    "NumericalError",
    "ParameterSpec",
    "PARAMETERS",
    "TABLE1_PARAMETERS",
    "ModelOption",
    "parameter_info",
    "SpringDashpot",
    "TrackParameters",
    "changed_from_table1",
    "ModelInputs",
    "table2_inputs",
    "TABLE2_MODELS",
    "WHEEL_FORCE_LIMIT",
    "FREQUENCY_RANGE",
    "MAX_FREQUENCY_POINTS",
    "REDUCTION_F_MAX_RANGE",
    "REDUCTION_TOLERANCE_RANGE",
]


class ParameterError(ValueError):
    """A physical parameter or model option has an invalid value.

    The message always names the parameter and the offending value.
    """


def _number(name: str, value, unit: str = "") -> float:
    """``value`` as a finite float, or ParameterError naming ``name`` and the value."""
    u = f" {unit}" if unit else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number{u}, got {value!r}") from None
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a real number{u}, got {value!r}")
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite{u}, got {v!r}")
    return v


def _check(name: str, value, *, kind: str, unit: str = "", lower: float | None = None,
           upper: float | None = None, reason: str = "") -> float:
    """Validate one scalar; return it as float.

    kind: 'positive' (> 0), 'nonnegative' (>= 0), 'poisson' (-1 < nu < 0.5); then the
    physical range [lower, upper] (None: that side unbounded; a Poisson ratio's upper
    bound 0.5 is excluded), whose ``reason`` the message gives."""
    v = _number(name, value, unit)
    u = f" {unit}" if unit else ""
    if kind == "positive" and not v > 0.0:
        raise ParameterError(f"{name} must be positive{u}, got {v!r}")
    if kind == "nonnegative" and not v >= 0.0:
        raise ParameterError(f"{name} must be zero or positive{u}, got {v!r}")
    if kind == "poisson" and not (-1.0 < v < 0.5):
        raise ParameterError(f"{name} must lie in (-1, 0.5), got {v!r}")
    too_low = lower is not None and v < lower
    too_high = upper is not None and (v >= upper if kind == "poisson" else v > upper)
    if too_low or too_high:
        span = f"[{_g(lower)}, {_g(upper)}{')' if kind == 'poisson' else ']'}"
        why = f" ({reason})" if reason else ""
        raise ParameterError(f"{name} must lie in {span}{' ' + unit if unit and unit != '1' else ''}{why}, got {v!r}")
    return v


def _g(x) -> str:
    return "-inf" if x is None else f"{x:g}"


class ResourceError(ParameterError):
    """A problem too large for this machine, refused before it is built: the message
    names the model, the options that make it large, and the estimated size and memory."""


class NumericalError(ArithmeticError):
    """A computation that failed or gave a result that cannot be physical (a singular
    dynamic stiffness, non-finite values, a driving-point receptance with Im(H) > 0);
    the message names the cause and the parameters it points to."""


class SpringDashpot(NamedTuple):
    """A resilient element: stiffness k [N/m], viscous damping c [N s/m] and
    hysteretic loss factor eta [-].  (Per unit length: N/m^2 and N s/m^2.)"""

    stiffness: float
    damping: float
    loss_factor: float

    def dynamic_stiffness(self, omega):
        """Complex dynamic stiffness k(1 + i eta) + i omega c at angular frequency
        omega [rad/s] (time dependence e^{i omega t})."""
        return self.stiffness * (1.0 + 1j * self.loss_factor) + 1j * omega * self.damping

    def scaled(self, factor: float) -> "SpringDashpot":
        """Stiffness and damping multiplied by ``factor`` (loss factor unchanged)."""
        return SpringDashpot(self.stiffness * factor, self.damping * factor, self.loss_factor)


class ParameterSpec(NamedTuple):
    """Metadata of one track parameter: Table 1 (or typical) default, the validation
    ``kind`` ('positive' > 0, 'nonnegative' >= 0, 'poisson' in (-1, 0.5)), SI unit,
    description (with the paper's symbol), and the physical range ``lower`` ..
    ``upper`` [unit] every value must lie in, with the ``reason`` for it (the table in
    ``docs/parameters.md``).  The library, the CLI and the FMU model description
    (min/max) use this one range."""

    default: float
    kind: str
    unit: str
    description: str
    lower: float
    upper: float
    reason: str

    @property
    def bounds(self) -> tuple[float, float]:
        """(lower, upper) bound of the value [unit] (a Poisson ratio's upper bound is
        excluded)."""
        return self.lower, self.upper

    def check(self, name: str, value) -> float:
        """``value`` validated against kind and range (ParameterError naming ``name``)."""
        return _check(name, value, kind=self.kind, unit=self.unit, lower=self.lower, upper=self.upper,
                      reason=self.reason)


class ModelOption(NamedTuple):
    """A model option: its default, description and SI unit (None: dimensionless or
    not a number), and for a number its range ``lower`` .. ``upper`` with the
    ``reason`` (None: no bound on that side)."""

    default: object
    description: str
    unit: str | None = None
    lower: float | None = None
    upper: float | None = None
    reason: str = ""

    def check(self, name: str, value) -> object:
        """A number ``value`` checked against the range (ParameterError naming ``name``
        and the value); integer options must be integers.  Other values pass through."""
        if isinstance(self.default, bool) or not isinstance(self.default, (int, float)):
            return value
        if isinstance(self.default, int):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value:
                raise ParameterError(f"{name} must be an integer, got {value!r}")
            value = int(value)
        else:
            value = _number(name, value, self.unit or "")
        lo, hi = self.lower, self.upper
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            unit = f" {self.unit}" if self.unit else ""
            why = f" ({self.reason})" if self.reason else ""
            raise ParameterError(f"{name} must lie in [{_g(lo)}, {_g(hi)}]{unit}{why}, got {value!r}")
        return value


# Reasons of the ranges (short; the table with sources is docs/parameters.md).  The ranges
# hold every real ballasted track with a margin, and the limit cases the verification
# uses (supports 16 times denser, a rigid ballast); at their corners every model's
# receptance is finite and passive (tests/test_bounds.py).
_STIFF = "pads and ballast of real track lie in 10 MN/m - 5 GN/m; the range adds the rigid-layer limit"
_DASH = ("critical damping 2 sqrt(k m) of the stiffest layer (1e13 N/m) under 1 t is 6e9 N s/m; "
         "real layers are below 1e6 N s/m")
_ETA = ("loss factors of elastomers and ballast are 0.05-0.5; the loss factor equal to Table 1's ballast "
        "dashpot at 400 Hz (omega c / k) is 4.4, and 10 bounds that equivalence")
_NU = "isotropic solids used in track have 0 <= nu < 0.5 (0.5: incompressible)"
_KAPPA = "shear coefficient kappa = shear area / area, at most 1; below 0.05 the shear stiffness vanishes"

#: Every track parameter, name -> ParameterSpec.  Order = Table 1 first.
PARAMETERS: dict[str, ParameterSpec] = {name: ParameterSpec(*spec) for name, spec in {
    "rail_density": (7850.0, "positive", "kg/m^3", "rail density rho_r", 1.0, 20000.0,
                     "solid rails 1000 (polymers) to 19300 (tungsten); down to 1 for the massless (static) limit"),
    "rail_youngs_modulus": (2.1e11, "positive", "Pa", "rail Young's modulus E", 1e9, 1e12,
                            "any structural solid, polymers (1 GPa) to diamond (1.2 TPa); steel 210 GPa"),
    "rail_area": (0.00763, "positive", "m^2", "rail cross-section area A_r", 1e-4, 0.1,
                  "light rails 1e-3 m^2, heavy and crane rails 0.01-0.02 m^2"),
    "rail_second_moment": (3.055e-5, "positive", "m^4", "rail second moment of area I", 1e-7, 1e-2,
                           "light rails 4e-7 m^4, heavy rails 1e-4 m^4; thinner rails defeat the exact Floquet solution"),
    "rail_shear_coefficient": (0.4, "positive", "1", "rail shear coefficient kappa", 0.05, 1e6,
                               _KAPPA + "; up to 1e6 for the Euler-Bernoulli limit (no shear deformation)"),
    "rail_poisson_ratio": (0.3, "poisson", "1", "rail Poisson ratio nu (G = E/(2(1+nu)))", 0.0, 0.5, _NU),
    "railpad_stiffness": (195e6, "positive", "N/m", "railpad stiffness k_p", 1e5, 1e13, _STIFF),
    "railpad_damping": (17.44e3, "nonnegative", "N.s/m", "railpad viscous damping c_p", 0.0, 1e10, _DASH),
    "sleeper_mass": (325.0, "positive", "kg", "total sleeper mass M_s", 1.0, 5000.0,
                     "timber 30-100 kg, concrete 250-400 kg, switch bearers to 1 t; 1 kg for denser-support limits"),
    "sleeper_spacing": (0.65, "positive", "m", "sleeper spacing L_s", 0.02, 2.0,
                        "real track 0.5-0.75 m; down to 0.02 m for the continuous-support limit (L_s / 16)"),
    "ballast_stiffness": (65e6, "positive", "N/m", "ballast stiffness per half sleeper k_b", 1e5, 1e13, _STIFF),
    "ballast_damping": (114.5e3, "nonnegative", "N.s/m", "ballast viscous damping per half sleeper c_b", 0.0,
                        1e10, _DASH),
    "railpad_loss_factor": (0.0, "nonnegative", "1", "railpad hysteretic loss factor eta_p", 0.0, 10.0, _ETA),
    "ballast_loss_factor": (0.0, "nonnegative", "1", "ballast hysteretic loss factor eta_b", 0.0, 10.0, _ETA),
    "rail_loss_factor": (0.0, "nonnegative", "1", "rail loss factor eta_r (on E and G)", 0.0, 1.0,
                         "steel rails 1e-4 - 0.02; 1 is already a rubber"),
    # 3D models (paper Section 2.2.2)
    "rail_gauge_spacing": (1.5, "positive", "m", "distance between the two rail centres (rail seats)", 0.5, 2.5,
                           "narrow gauge 0.6 m to broad gauge 1.676 m, plus the rail head width"),
    "sleeper_length": (2.6, "positive", "m", "sleeper length L_sl", 0.6, 5.0,
                       "sleepers 1.5-2.8 m; longer than the gauge spacing, at most a switch bearer's 5 m"),
    "sleeper_width": (0.25, "positive", "m", "sleeper width L_sw", 0.05, 1.0,
                      "sleepers 0.15-0.3 m, wide sleepers 0.57 m"),
    "sleeper_height": (0.2, "positive", "m", "sleeper height h_s", 0.02, 1.0,
                       "sleepers 0.12-0.25 m deep; 1 m is a block, no longer a beam"),
    "sleeper_youngs_modulus": (3e10, "positive", "Pa", "sleeper Young's modulus", 1e8, 1e15,
                               "polymer (1 GPa), timber (10 GPa), concrete (30-40 GPa), steel (210 GPa); up to "
                               "1e15 for the rigid-sleeper limit (Model 4 stiffened 1e4 times is Model 3)"),
    "sleeper_poisson_ratio": (0.15, "poisson", "1", "sleeper Poisson ratio", 0.0, 0.5, _NU),
    "sleeper_shear_coefficient": (0.85, "positive", "1", "sleeper shear coefficient", 0.05, 1.0, _KAPPA),
    # Model 5 (ballast layer, eq. 3)
    "ballast_correction_factor": (0.4, "nonnegative", "m", "load-spreading correction c of eq. (3)", 0.0, 5.0,
                                  "c widens the loaded strip L_sw + c; more than a few metres is no spreading"),
    "ballast_density": (1800.0, "positive", "kg/m^3", "ballast bulk density", 100.0, 5000.0,
                        "bulk ballast 1500-1900 kg/m^3; solid rock at most 3000"),
    "ballast_poisson_ratio": (0.3, "poisson", "1", "ballast Poisson ratio", 0.0, 0.5, _NU),
    "ballast_top_half_width": (1.3, "positive", "m", "half width of the ballast top w_b1", 0.3, 10.0,
                               "ballast shoulders 1.3-2 m from the centre line"),
    "ballast_bottom_half_width": (1.6, "positive", "m", "half width of the ballast bottom w_b2", 0.3, 20.0,
                                  "the bottom is at least as wide as the top"),
    "ballast_height": (0.3, "positive", "m", "ballast layer height h_b", 0.02, 3.0,
                       "ballast 0.2-0.5 m deep, with sub-ballast up to 1.5 m"),
}.items()}

#: Largest wheel force an FMU accepts [N] (either sign): 10 MN, about 20 times the largest
#: measured wheel-rail impact forces (wheel flats, dipped joints: 0.3-0.5 MN; static
#: wheel loads 50-170 kN).  A larger force has no meaning for a linear track model and is
#: refused like NaN (fmi2Discard, state unchanged).
WHEEL_FORCE_LIMIT = 1.0e7

#: Frequencies a receptance is computed at [Hz]: 1 mHz to 100 kHz.  Above 100 kHz the
#: bending wavelength of a rail (< 2 cm) is below its cross-section's size and no beam
#: model means anything (the models are compared up to 2 kHz).
FREQUENCY_RANGE = (1e-3, 1e5)
#: Most frequencies one receptance evaluates: a curve needs a few hundred; 10^5 points of
#: the default fe2d take about 2 minutes here, and each point of a big model a sparse LU.
MAX_FREQUENCY_POINTS = 100_000

#: Band of a model-order reduction [Hz]: its upper frequency f_max lies in this range.
#: 10 kHz is twice the range in which a beam model of the rail holds (its cross-section
#: deforms from about 5 kHz: foot flapping, web bending); a wider band only inflates the
#: reduced model (f_max = 1e9 Hz gave 472 states in 39 s and no meaning).
REDUCTION_F_MAX_RANGE = (20.0, 1.0e4)
#: Relative receptance error a reduction may be asked for: below 1e-6 the error estimate
#: itself is round-off; 0.5 is the loosest that still describes the track.
REDUCTION_TOLERANCE_RANGE = (1e-6, 0.5)


#: The Table 1 parameters of a half track with viscous damping.  The loss factors are
#: left out (hysteretic damping is frequency-domain only); ``rail_poisson_ratio`` (not in
#: Table 1, G = E / (2 (1 + nu))) is in because the Timoshenko rail uses it.
TABLE1_PARAMETERS: tuple[str, ...] = (
    "rail_density", "rail_youngs_modulus", "rail_area", "rail_second_moment",
    "rail_shear_coefficient", "rail_poisson_ratio", "railpad_stiffness", "railpad_damping",
    "sleeper_mass", "sleeper_spacing", "ballast_stiffness", "ballast_damping",
)

#: Parameters whose default depends on the choice of damping model.
_DAMPING_PAIRS = {
    "railpad_damping": "railpad_loss_factor",
    "ballast_damping": "ballast_loss_factor",
}


def parameter_info() -> dict[str, tuple[float, str, str]]:
    """Map parameter name -> (Table 1 default, unit, description)."""
    return {k: (v.default, v.unit, v.description) for k, v in PARAMETERS.items()}


@dataclass(frozen=True, kw_only=True)
class TrackParameters:
    """Validated track parameters, SI units, Table 1 defaults (paper ref. [5]).

    Keyword-only.  ``railpad_damping`` / ``ballast_damping`` (N s/m) default to
    Table 1's 17.44e3 and 114.5e3, i.e. damping ratios of about 0.1 at the second
    (~400 Hz) and 0.5 at the first (~100 Hz) resonance.  If the matching loss factor
    is given instead, the dashpot defaults to 0; giving both raises
    :class:`ParameterError`.  ``rail_poisson_ratio`` is not in Table 1: 0.3, so that
    G = E / 2.6.  ``ballast_density`` (1800 kg/m^3) and ``ballast_poisson_ratio``
    (0.3) are not in the paper either; they are typical values for fresh ballast
    (e.g. Thompson, Railway Noise and Vibration, 2009; Indraratna et al., Advanced
    Rail Geotechnology - Ballasted Track, 2011, list 1500-1900 kg/m^3 and 0.2-0.35).
    """

    rail_density: float = 7850.0
    rail_youngs_modulus: float = 2.1e11
    rail_area: float = 0.00763
    rail_second_moment: float = 3.055e-5
    rail_shear_coefficient: float = 0.4
    rail_poisson_ratio: float = 0.3
    railpad_stiffness: float = 195e6
    railpad_damping: float | None = None
    sleeper_mass: float = 325.0
    sleeper_spacing: float = 0.65
    ballast_stiffness: float = 65e6
    ballast_damping: float | None = None
    railpad_loss_factor: float | None = None
    ballast_loss_factor: float | None = None
    rail_loss_factor: float = 0.0
    rail_gauge_spacing: float = 1.5
    sleeper_length: float = 2.6
    sleeper_width: float = 0.25
    sleeper_height: float = 0.2
    sleeper_youngs_modulus: float = 3e10
    sleeper_poisson_ratio: float = 0.15
    sleeper_shear_coefficient: float = 0.85
    ballast_correction_factor: float = 0.4
    ballast_density: float = 1800.0
    ballast_poisson_ratio: float = 0.3
    ballast_top_half_width: float = 1.3
    ballast_bottom_half_width: float = 1.6
    ballast_height: float = 0.3

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.default is None:   # damping / loss factor left to its default
                continue
            object.__setattr__(self, f.name, PARAMETERS[f.name].check(f.name, value))
        for damping, loss in _DAMPING_PAIRS.items():
            if getattr(self, damping) is not None and getattr(self, loss) is not None:
                raise ParameterError(
                    f"{damping}={getattr(self, damping)!r} and {loss}={getattr(self, loss)!r} "
                    f"are both set: give either a viscous dashpot or a loss factor for this layer"
                )
        if self.sleeper_length <= self.rail_gauge_spacing:
            raise ParameterError(
                f"sleeper_length must exceed rail_gauge_spacing={self.rail_gauge_spacing!r} m, "
                f"got {self.sleeper_length!r} m"
            )
        if self.ballast_bottom_half_width < self.ballast_top_half_width:
            raise ParameterError(
                "ballast_bottom_half_width must be at least ballast_top_half_width="
                f"{self.ballast_top_half_width!r} m, got {self.ballast_bottom_half_width!r} m"
            )

    # ----------------------------------------------------------------- construction
    @classmethod
    def names(cls) -> list[str]:
        """Parameter names in declaration order."""
        return [f.name for f in dataclasses.fields(cls)]

    def replace(self, **changes) -> "TrackParameters":
        """A copy with some parameters changed (validated again).

        Unknown names raise :class:`ParameterError`."""
        unknown = sorted(set(changes) - set(self.names()))
        if unknown:
            raise ParameterError(f"unknown parameter {unknown[0]!r}; known: {', '.join(self.names())}")
        given = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        given.update(changes)
        return TrackParameters(**given)

    def as_dict(self) -> dict[str, float | None]:
        """Parameters as given (None where the damping default applies)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def resolved(self) -> dict[str, float]:
        """Every parameter's value in use [SI], the damping defaults resolved: two
        parameter sets describe the same track exactly when these are equal."""
        values = self.as_dict()
        for stiffness, layer in (("railpad", self.railpad), ("ballast", self.ballast)):
            values[f"{stiffness}_damping"] = layer.damping
            values[f"{stiffness}_loss_factor"] = layer.loss_factor
        return values

    # ----------------------------------------------------------------- damping
    def _layer(self, stiffness: str, damping: str, loss: str) -> SpringDashpot:
        c = getattr(self, damping)
        eta = getattr(self, loss)
        if c is None:
            c = PARAMETERS[damping].default if eta is None else 0.0
        return SpringDashpot(getattr(self, stiffness), c, 0.0 if eta is None else eta)

    @property
    def railpad(self) -> SpringDashpot:
        """Railpad (per rail seat): k_p [N/m], c_p [N s/m], eta_p."""
        return self._layer("railpad_stiffness", "railpad_damping", "railpad_loss_factor")

    @property
    def ballast(self) -> SpringDashpot:
        """Ballast per half sleeper: k_b [N/m], c_b [N s/m], eta_b."""
        return self._layer("ballast_stiffness", "ballast_damping", "ballast_loss_factor")

    @property
    def is_viscous(self) -> bool:
        """True when no hysteretic loss factor is in use (time-domain capable)."""
        return self.railpad.loss_factor == 0 and self.ballast.loss_factor == 0 and self.rail_loss_factor == 0

    def require_viscous(self, what: str = "time-domain simulation") -> None:
        """Raise :class:`ParameterError` if a hysteretic loss factor is set."""
        for name in ("railpad_loss_factor", "ballast_loss_factor", "rail_loss_factor"):
            v = getattr(self, name)
            if v:
                raise ParameterError(
                    f"{name}={v!r}: {what} accepts viscous damping only (hysteretic damping is "
                    f"non-causal); give railpad_damping / ballast_damping in N s/m instead"
                )

    # ----------------------------------------------------------------- derived quantities
    @property
    def rail_shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) [Pa]."""
        return self.rail_youngs_modulus / (2.0 * (1.0 + self.rail_poisson_ratio))

    @property
    def rail_bending_stiffness(self) -> float:
        """EI [N m^2]."""
        return self.rail_youngs_modulus * self.rail_second_moment

    @property
    def rail_shear_stiffness(self) -> float:
        """kappa G A [N]."""
        return self.rail_shear_coefficient * self.rail_shear_modulus * self.rail_area

    @property
    def rail_mass_per_length(self) -> float:
        """m'_r = rho_r A_r [kg/m]."""
        return self.rail_density * self.rail_area

    @property
    def support_stiffness_per_length(self) -> float:
        """k_s = k_p k_b / (L_s (k_p + k_b)) [N/m^2], eq. (2): pad and ballast in series,
        smeared over one sleeper spacing."""
        kp, kb = self.railpad_stiffness, self.ballast_stiffness
        return kp * kb / (self.sleeper_spacing * (kp + kb))

    @property
    def static_track_stiffness(self) -> float:
        """K_st = 2 sqrt(2) (EI)^{1/4} k_s^{3/4} [N/m], eq. (2): static point stiffness of an
        Euler-Bernoulli rail on a continuous Winkler support k_s."""
        return 2.0 * math.sqrt(2.0) * self.rail_bending_stiffness**0.25 * self.support_stiffness_per_length**0.75

    @property
    def effective_length(self) -> float:
        """L_eff = K_st / k_s [m], eq. (1)."""
        return self.static_track_stiffness / self.support_stiffness_per_length

    def ballast_youngs_modulus(self, correction_factor: float | None = None) -> float:
        """E_b = 2 k_b h_b / ((L_sw + c)(w_b1 + w_b2)) [Pa], eq. (3).

        correction_factor c [m] defaults to ``ballast_correction_factor``."""
        c = self.ballast_correction_factor if correction_factor is None else PARAMETERS[
            "ballast_correction_factor"].check("ballast_correction_factor", correction_factor)
        return (2.0 * self.ballast_stiffness * self.ballast_height
                / ((self.sleeper_width + c) * (self.ballast_top_half_width + self.ballast_bottom_half_width)))

    # ----------------------------------------------------------------- parameter studies
    def with_same_damping_ratio(self, *, railpad_stiffness: float | None = None,
                                ballast_stiffness: float | None = None) -> "TrackParameters":
        """Change k_p and/or k_b keeping the damping ratio of that layer.

        For a mass m on a spring k with dashpot c, zeta = c / (2 sqrt(k m)); with the
        masses unchanged, zeta stays when c scales with sqrt(k_new / k_old).  A loss
        factor is a damping ratio already (eta = 2 zeta at resonance) and is kept."""
        changes = {}
        for name, new, damping in (("railpad_stiffness", railpad_stiffness, "railpad_damping"),
                                   ("ballast_stiffness", ballast_stiffness, "ballast_damping")):
            if new is None:
                continue
            new = PARAMETERS[name].check(name, new)
            changes[name] = new
            layer = self.railpad if name == "railpad_stiffness" else self.ballast
            if getattr(self, _DAMPING_PAIRS[damping]) is None:
                changes[damping] = layer.damping * math.sqrt(new / layer.stiffness)
        return self.replace(**changes)


def changed_from_table1(values: dict) -> dict:
    """The entries of ``values`` (parameter name -> SI value, the damping defaults
    resolved as :meth:`TrackParameters.resolved` gives them) that differ from Table 1's."""
    table1 = TrackParameters().resolved()
    return {k: v for k, v in values.items() if table1.get(k) != v}


# ---------------------------------------------------------------------- Table 2
TABLE2_MODELS = ("analytical", "two_dof", "fe2d", "fe3d_rigid_sleeper", "fe3d_flexible_sleeper", "fe3d_ballast")


@dataclass(frozen=True)
class ModelInputs:
    """One row of the paper's Table 2: the inputs a model takes.

    ``rail_mass`` is per unit length [kg/m] except for the 2-dof model [kg];
    ``railpad`` / ``ballast`` are per support point [N/m, N s/m] or per unit length
    [N/m^2, N s/m^2] for the analytical continuous model; ``sleeper_mass`` is [kg],
    [kg/m] for a distributed sleeper; ``ballast`` is None for Model 5, whose ballast
    is an elastic continuum of Young's modulus ``ballast_youngs_modulus`` [Pa].
    ``units`` names the unit of each entry."""

    model: str
    rail_mass: float
    railpad: SpringDashpot
    ballast: SpringDashpot | None
    sleeper_mass: float
    units: dict = field(default_factory=dict)
    ballast_youngs_modulus: float | None = None


def table2_inputs(params: TrackParameters, model: str, *, n_ballast_springs: int = 14) -> ModelInputs:
    """Table 2 of the paper: the equivalent inputs of ``model`` from ``params``.

    model: one of :data:`TABLE2_MODELS`.  n_ballast_springs (n_s) is the number of
    ballast springs under one flexible sleeper (Model 4).

    The 2-dof row: Table 2 prints the sleeper mass as M_s L_eff / L_s.  The 2-dof model
    is a half track (one rail, one rail seat, k_b per half sleeper), so the consistent
    mass is that of a half sleeper, (M_s / 2) L_eff / L_s -- the same half-sleeper mass
    per unit length the analytical model uses (M_s / (2 L_s)).  This function uses the
    consistent reading; ``docs/results.md`` shows the evidence (first resonance).
    """
    p = params
    Ls = p.sleeper_spacing
    mr = p.rail_mass_per_length
    if model == "analytical":
        return ModelInputs(model, mr, p.railpad.scaled(1 / Ls), p.ballast.scaled(1 / Ls),
                           p.sleeper_mass / (2 * Ls),
                           dict(rail_mass="kg/m", railpad="N/m^2", ballast="N/m^2", sleeper_mass="kg/m"))
    if model == "two_dof":
        s = p.effective_length / Ls
        return ModelInputs(model, mr * p.effective_length, p.railpad.scaled(s), p.ballast.scaled(s),
                           0.5 * p.sleeper_mass * s,
                           dict(rail_mass="kg", railpad="N/m", ballast="N/m", sleeper_mass="kg"))
    if model == "fe2d":
        return ModelInputs(model, mr, p.railpad, p.ballast, 0.5 * p.sleeper_mass,
                           dict(rail_mass="kg/m", railpad="N/m", ballast="N/m", sleeper_mass="kg"))
    if model == "fe3d_rigid_sleeper":
        return ModelInputs(model, mr, p.railpad, p.ballast, p.sleeper_mass,
                           dict(rail_mass="kg/m", railpad="N/m", ballast="N/m", sleeper_mass="kg"))
    if model == "fe3d_flexible_sleeper":
        n = int(n_ballast_springs)
        if n < 2 or n != n_ballast_springs:
            raise ParameterError(f"n_ballast_springs must be an integer >= 2, got {n_ballast_springs!r}")
        return ModelInputs(model, mr, p.railpad, p.ballast.scaled(2.0 / n), p.sleeper_mass / p.sleeper_length,
                           dict(rail_mass="kg/m", railpad="N/m", ballast="N/m", sleeper_mass="kg/m"))
    if model == "fe3d_ballast":
        return ModelInputs(model, mr, p.railpad, None, p.sleeper_mass / p.sleeper_length,
                           dict(rail_mass="kg/m", railpad="N/m", sleeper_mass="kg/m",
                                ballast_youngs_modulus="Pa"),
                           ballast_youngs_modulus=p.ballast_youngs_modulus())
    raise ParameterError(f"unknown model {model!r} for Table 2; known: {', '.join(TABLE2_MODELS)}")
