"""Per-frequency condensation of the rail elements' interior (bubble) dofs in the
frequency response (:class:`trackcore.system.InteriorCondensation`).

Reference: the same system solved without condensation, one sparse/band LU of the whole
dynamic stiffness per frequency (``SecondOrderSystem._receptance``).  The condensation
is exact algebra (a Schur complement), so the two agree to round-off."""
from __future__ import annotations

import numpy as np
import pytest

from trackcore import registry
from trackcore.parameters import TrackParameters
from trackcore.system import InteriorCondensation, SecondOrderSystem, log_frequencies

F = log_frequencies(10.0, 3000.0, 60)


def _driving_point_error(system: SecondOrderSystem) -> float:
    h = system.receptance(F)
    ref = system._receptance(F)
    scale = np.max(np.abs(ref), axis=0)          # per output/input pair, over frequency
    return float(np.max(np.abs(h - ref) / scale))


@pytest.mark.parametrize("model, options", [
    ("fe2d", {}),
    ("fe2d", dict(rail_element="p1", load_position="midspan")),
    ("fe2d", dict(rail_element="p3", elements_per_span=4, ends="absorbing", n_sleepers=31)),
    ("fe3d_rigid_sleeper", dict(n_sleepers=21)),
    ("fe3d_flexible_sleeper", dict(n_sleepers=15)),
])
def test_condensed_response_equals_the_full_solve(model, options):
    system = registry.build_system(model, TrackParameters(), **options)
    condensation = system._condensation()
    assert condensation is not None
    assert condensation.interior["k"].shape[0] == 1            # a uniform mesh: one element kind
    assert condensation.nodal.n_dofs < system.n_dofs
    assert _driving_point_error(system) < 1e-11


def test_small_model5_condenses_too():
    system = registry.build_system("fe3d_ballast", TrackParameters(), n_sleepers=5, footprint_elements=1,
                                   gap_elements=2, ballast_layers=2, sleeper_element_length=0.3)
    assert system._condensation() is not None
    assert _driving_point_error(system) < 1e-11


def test_the_iie_rail_has_nothing_to_condense():
    system = registry.build_system("fe2d", TrackParameters(), rail_element="iie")
    assert system.element_interior is None and system._condensation() is None


def _with(system: SecondOrderSystem, **changes) -> SecondOrderSystem:
    fields = dict(mass=system.mass, damping=system.damping, stiffness=system.stiffness,
                  hysteretic_stiffness=system.hysteretic_stiffness, input_matrix=system.input_matrix,
                  output_matrix=system.output_matrix, element_interior=system.element_interior)
    fields.update(changes)
    return SecondOrderSystem(**fields)


def test_elements_that_differ_are_condensed_each_with_its_own_blocks():
    system = registry.build_system("fe2d", TrackParameters(), n_sleepers=9)
    i = system.element_interior[5, 0]
    mass = system.mass.tolil()
    mass[i, i] *= 1.5                                            # one element heavier inside
    changed = _with(system, mass=mass.tocsr())
    assert changed._condensation().interior["m"].shape[0] == 2
    assert _driving_point_error(changed) < 1e-11


@pytest.mark.parametrize("change", ["load_inside", "coupled_interiors"])
def test_systems_it_does_not_fit_are_solved_whole(change):
    system = registry.build_system("fe2d", TrackParameters(), n_sleepers=9)
    el = system.element_interior
    if change == "load_inside":
        b = system.input_matrix.copy()
        b[el[3, 1], 0] = 1.0
        changed = _with(system, input_matrix=b, output_matrix=b.T)
    else:
        k = system.stiffness.tolil()
        k[el[3, 0], el[4, 0]] = k[el[4, 0], el[3, 0]] = 1.0e3     # a spring between two elements' interiors
        changed = _with(system, stiffness=k.tocsr())
    assert InteriorCondensation.of(changed) is None
    np.testing.assert_allclose(changed.receptance(F), changed._receptance(F), rtol=0, atol=0)


@pytest.mark.parametrize("ends", ["semi_infinite", "semi_infinite_analytical"])
def test_condensation_carries_the_semi_infinite_ends(ends):
    """The semi-infinite end stiffness acts on nodal dofs; the condensed system keeps it."""
    system = registry.build_system("fe2d", TrackParameters(), n_sleepers=5, ends=ends)
    condensation = system._condensation()
    assert condensation is not None and len(condensation.nodal.boundary) == 1
    assert _driving_point_error(system) < 1e-11
