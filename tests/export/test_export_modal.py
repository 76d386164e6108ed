"""The real block-diagonal modal form the native FMUs store.  Reference: the state
space's own frequency response (StateSpace.frequency_response, complex modal form with
both members of every pair); agreement to round-off, scaled by cond(V) as any modal
evaluation is."""
from __future__ import annotations

import numpy as np
import pytest

from trackcore.export.modal import real_modal_form
from trackcore.statespace import StateSpace


@pytest.mark.parametrize("model", ["two_dof", "fe2d", "synthetic"])
def test_real_modal_form_has_the_frequency_response_of_the_state_space(exported_models, model):
    ss = exported_models[model].state_space
    modal = real_modal_form(ss)
    assert modal.n_states == ss.n_states
    assert (modal.n_inputs, modal.n_outputs) == (len(ss.input_names), len(ss.output_names))
    assert np.all(modal.pair_lambda[:, 0] < 0) and np.all(modal.pair_lambda[:, 1] > 0)
    f = np.linspace(0.0, 4000.0, 801)
    g, g_ref = modal.frequency_response(f), ss.frequency_response(f)
    scale = np.abs(g_ref).max(axis=0)
    condition = np.linalg.cond(np.linalg.eig(ss.A)[1])          # 2-norm condition of the eigenvectors
    assert np.all(np.abs(g - g_ref).max(axis=0) <= 1e3 * np.finfo(float).eps * condition * scale)


def test_synthetic_model_has_real_and_oscillating_modes(exported_models):
    """The synthetic model exercises the C core's general path: two inputs, four
    outputs, 1x1 (overdamped) and 2x2 blocks."""
    modal = real_modal_form(exported_models["synthetic"].state_space)
    assert modal.n_real >= 2 and modal.n_pairs >= 1 and (modal.n_inputs, modal.n_outputs) == (2, 4)
    assert np.all(modal.real_lambda < 0)


def _ss(A, B=None, C=None, D=None):
    n = len(A)
    B = np.ones((n, 1)) if B is None else B
    C = np.ones((1, n)) if C is None else C
    D = np.zeros((1, 1)) if D is None else D
    return StateSpace(np.asarray(A, float), np.asarray(B, float), np.asarray(C, float), np.asarray(D, float))


def test_models_that_cannot_be_stepped_modally_are_refused():
    with pytest.raises(ValueError, match="feedthrough"):
        real_modal_form(_ss([[-1.0]], D=np.ones((1, 1))))
    with pytest.raises(ValueError, match="non-finite"):
        real_modal_form(_ss([[np.nan]]))
    with pytest.raises(ArithmeticError, match="not asymptotically stable"):
        real_modal_form(_ss([[0.0, 1.0], [-1.0, 0.0]]))
    with pytest.raises(ArithmeticError, match="defective"):
        real_modal_form(_ss([[-1.0, 1.0], [0.0, -1.0]]))
    with pytest.raises(ValueError, match="shapes"):
        real_modal_form(_ss([[-1.0]], B=np.ones((2, 1))))
