"""Imported modal data: the CSV format, its checks, and the model it drives.

References: the analytic modes of a simply supported Euler beam written as a CSV (independent
of the FE model), Frýba's DAF table, and the FE model's own modes exported and read back.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmus.bridge.modal_csv import read_modal_csv, write_modal_csv
from fmus.bridge.model import BridgeModel
from fmus.bridge.params import BridgeParams

L, E, I, MU = 25.0, 2.87e9, 2.9, 2303.0
P = 1.0e5
F1 = (np.pi / L) ** 2 * np.sqrt(E * I / MU) / (2 * np.pi)
PARAMS = BridgeParams(spans=(L,), E=E, Iy=I, m=MU, A=1.0, Iz=29.0, J=5.8, G=1.148e9, Im=MU,
                      rotary_inertia=False, element_size=0.5, zeta=0.0, f_cut=0.0)  # fmt: skip


def analytic_csv(path, n_modes: int = 8, n_stations: int = 201, modal_mass: bool = False):
    """Sine modes of a simply supported beam, mass-normalised: sqrt(2 / (m L)) sin(j pi x / L)."""
    x = np.linspace(0, L, n_stations)
    j = np.arange(1, n_modes + 1)
    shape = np.sin(np.outer(x, j) * np.pi / L)
    freq = j**2 * F1
    if not modal_mass:
        write_modal_csv(path, x, freq, shape * np.sqrt(2 / (MU * L)), 0 * shape, 0 * shape)
        return
    with open(path, "w") as fh:  # unnormalised shapes with their modal masses m L / 2
        fh.write("# analytic modes\nmode,frequency,x,w,v,theta_x,modal_mass\n")
        for k in range(n_modes):
            for i in range(n_stations):
                row = (k + 1, freq[k], x[i], shape[i, k], 0.0, 0.0, MU * L / 2)
                fh.write(",".join(f"{value:.17g}" for value in row) + "\n")


def test_analytic_modes_give_the_fryba_daf(tmp_path):
    path = tmp_path / "ss.csv"
    analytic_csv(path, n_modes=8)
    m = BridgeModel.from_modal_csv(str(path), PARAMS, n_modes_max=8)
    assert m.first_vertical_frequency() == pytest.approx(F1, rel=1e-12)
    alpha = 0.5
    v = alpha * 2 * F1 * L
    n = int(np.ceil(L / v * F1 * 400))
    dt = L / v / n
    w = [m.step(v * dt * i, 0.0, P, 0.0, dt).w_mid[0] for i in range(1, n + 1)]
    ws = P * L**3 / (48 * E * I)
    assert -min(w) / ws == pytest.approx(1.705, rel=5e-3)  # benchmarks.md, 100-mode series
    # the static output of imported modes is the truncated modal sum: for a centred load,
    # PL^3/48EI x (96/pi^4) x sum over odd j <= 8 of 1/j^4 (the full sum is pi^4/96)
    stat = m.static_response(L / 2, 0.0, P)
    truncated = ws * 96 / np.pi**4 * sum(1 / j**4 for j in (1, 3, 5, 7))
    assert stat.w_mid[0] == pytest.approx(-truncated, rel=1e-9)
    np.testing.assert_array_equal(stat.Rz, 0.0)  # no supports known: reactions unavailable


def test_modal_mass_column_normalises_the_shapes(tmp_path):
    analytic_csv(tmp_path / "a.csv", n_modes=3)
    analytic_csv(tmp_path / "b.csv", n_modes=3, modal_mass=True)
    a, b = read_modal_csv(tmp_path / "a.csv", L), read_modal_csv(tmp_path / "b.csv", L)
    np.testing.assert_allclose(b.w, a.w, rtol=1e-12, atol=1e-18)


def test_fe_modes_round_trip_through_csv(tmp_path):
    fe = BridgeModel.from_params(PARAMS, f_cut=150.0, static_correction=False)
    stations = np.linspace(0, L, 101)
    fe.export_modal_csv(str(tmp_path / "fe.csv"), stations)
    imp = BridgeModel.from_modal_csv(str(tmp_path / "fe.csv"), PARAMS, f_cut=150.0)
    np.testing.assert_allclose(imp.modes.freq_hz, fe.modes.freq_hz, rtol=1e-12)
    assert imp.modes.kind == fe.modes.kind
    x = np.random.default_rng(5).uniform(0, L, 40)
    for a, b in zip(imp.mode_shapes_at(x), fe.mode_shapes_at(x), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=2e-4 * np.abs(b).max())
    # an eccentric load crossing: the two models agree while it is on the deck
    v, dt = 20.0, 0.002
    for model in (fe, imp):
        model.reset()
    for i in range(1, int(L / v / dt)):
        ra = fe.step(v * dt * i, 1.5, P, 1e3, dt)
        rb = imp.step(v * dt * i, 1.5, P, 1e3, dt)
    ref = np.abs(ra.w).max()
    assert np.abs(rb.w - ra.w).max() < 1e-3 * ref
    assert np.abs(rb.w_mid - ra.w_mid).max() < 1e-3 * np.abs(ra.w_mid).max()


BAD = {
    "missing column": ("mode,frequency,x,w,v\n1,1.0,0,0,0\n", "lacks column(s) theta_x"),
    "not a number": (
        "mode,frequency,x,w,v,theta_x\n1,1.0,0,0,0,0\n1,1.0,12.5,abc,0,0\n1,1.0,25,0,0,0\n",
        "line 3 w = 'abc' is not a number",
    ),
    "nan": (
        "mode,frequency,x,w,v,theta_x\n1,1.0,0,0,0,0\n1,1.0,12.5,nan,0,0\n1,1.0,25,0,0,0\n",
        "line 3 w = 'nan' is not finite",
    ),
    "stations differ": (
        "mode,frequency,x,w,v,theta_x\n1,1.0,0,0,0,0\n1,1.0,12.5,1,0,0\n1,1.0,25,0,0,0\n"
        "2,4.0,0,0,0,0\n2,4.0,25,0,0,0\n",
        "mode 2 has 2 stations that differ",
    ),
    "short deck": (
        "mode,frequency,x,w,v,theta_x\n1,1.0,0,0,0,0\n1,1.0,10,1,0,0\n1,1.0,20,0,0,0\n",
        "stations span [0, 20] m, the deck [0, 25] m",
    ),
    "bad frequency": (
        "mode,frequency,x,w,v,theta_x\n1,-1.0,0,0,0,0\n1,-1.0,12.5,1,0,0\n1,-1.0,25,0,0,0\n",
        "frequency must be one positive value",
    ),
    "ragged row": ("mode,frequency,x,w,v,theta_x\n1,1.0,0,0,0\n", "line 2 has 5 fields"),
    "empty": ("", "file is empty"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_csv_raises_a_clear_error(tmp_path, case):
    text, message = BAD[case]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match="^Bridge: modal_csv ") as info:
        BridgeModel.from_modal_csv(str(path), PARAMS, n_modes_max=4)
    assert message in str(info.value)


def test_missing_csv_file(tmp_path):
    with pytest.raises(ValueError, match="file not found"):
        BridgeModel.from_modal_csv(str(tmp_path / "none.csv"), PARAMS, n_modes_max=4)


def test_cutoff_that_keeps_no_imported_mode(tmp_path):
    analytic_csv(tmp_path / "a.csv", n_modes=3)
    with pytest.raises(ValueError, match="keeps none of the imported modes"):
        BridgeModel.from_modal_csv(str(tmp_path / "a.csv"), PARAMS, f_cut=1.0)
