"""Native FMUs of the short Models 2-4 with fitted passive end networks
(ends='semi_infinite_network'), identified through fmpy and compared with the infinite
track -- Model 2: the exact discrete analytical receptance
(trackcore.analytical.discrete_receptance); Models 3-4: the infinite FE track of the same
model (its exact Floquet ends) -- and with the model's own frequency response (the full
M, C, K with the networks, no reduction).

Excitation as in test_fmu_identification.py (trackcore.fmu_validation.identify: periodic
multisine, h = 2e-5 s, lines every 5 Hz, 20 Hz - 2 kHz)."""
from __future__ import annotations

import numpy as np
import pytest

from trackcore import analytical, registry
from trackcore.parameters import TrackParameters

pytestmark = pytest.mark.slow

SHORT = dict(n_sleepers=9, elements_per_span=8, ends="semi_infinite_network")


def test_native_fmu_of_the_short_model_with_network_ends(tmp_path):
    """Identified H of the exported FMU: within 2 % (complex) of the model's own full
    frequency response (reduction + identification error, the FMUs' criterion) and, by
    magnitude, within the 3 % goal of the analytical receptance from 20 Hz to 2 kHz, the
    890-1030 Hz band included.  The networks are shipped with the package."""
    pytest.importorskip("fmpy")
    from trackcore.export import export_model
    from trackcore.fmu_validation import identify

    p = TrackParameters()
    path, _ = export_model("fe2d", p, SHORT, out=tmp_path / "FE2DShort.fmu")
    res = identify(path, model="fe2d", step_size=2e-5, frequency_resolution=5.0, transient_periods=12)
    f, h = res["frequencies"], res["receptance"]
    keep = (f >= 20) & (f <= 2000)
    f, h = f[keep], h[keep]
    own = registry.receptance("fe2d", p, f, **SHORT)
    e_own = np.abs(h - own) / np.abs(own)
    assert e_own.max() < 0.02, (f[e_own.argmax()], e_own.max())
    ref = analytical.discrete_receptance(p, f)
    err = np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)
    assert err.max() < 0.03, (f[err.argmax()], err.max())


@pytest.mark.parametrize("model", ["fe3d_rigid_sleeper", "fe3d_flexible_sleeper"])
def test_native_fmu_of_a_short_two_rail_model_with_network_ends(model, tmp_path):
    """Models 3-4, 9 sleepers, a symmetric and an antisymmetric network per end: the
    exported FMU identified under equal wheel loads and under a left-rail load, within
    2 % (complex) of the model's own full frequency response and, by magnitude, within
    the 3 % goal of the infinite FE track of the same model (ends='semi_infinite', the
    exact Floquet ends) from 20 Hz to 2 kHz, the 890-1030 Hz band included."""
    pytest.importorskip("fmpy")
    from trackcore.export import export_model
    from trackcore.fmu_validation import identify

    p = TrackParameters()
    path, _ = export_model(model, p, SHORT, out=tmp_path / "Short.fmu")
    for case in ("symmetric", "left"):
        res = identify(path, model=model, step_size=2e-5, frequency_resolution=5.0, transient_periods=12,
                       load_case=case)
        f, h = res["frequencies"], res["receptance"]
        keep = (f >= 20) & (f <= 2000)
        f, h = f[keep], h[keep]
        own = registry.receptance(model, p, f, load_case=case, **SHORT)
        e_own = np.abs(h - own) / np.abs(own)
        assert e_own.max() < 0.02, (case, f[e_own.argmax()], e_own.max())
        ref = registry.receptance(model, p, f, load_case=case, **dict(SHORT, ends="semi_infinite"))
        err = np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)
        assert err.max() < 0.03, (case, f[err.argmax()], err.max())
