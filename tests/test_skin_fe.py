"""The finite-element plate (Bogner-Fox-Schmit) against the closed forms, and the converged skin
model: bonded rib tops, the membrane end pull, mesh convergence, the loaded-curve prediction."""

import numpy as np
import pytest

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.models import cell, cell_skin, skin_fe, skin_sample as ss
from pammorph_mj.physics import plate, plate_fe
from pammorph_mj.physics.skin import load_skin

SS, CL = "simply_supported", "clamped"
Q = 1000.0
D_ISO = plate.isotropic_d_matrix(1e9, 1e-3, 0.3)
# an orthotropic D (D22 / D11 = 0.2, a soft spanwise FMC-like plate)
D_ORTHO = np.array([[1.0, 0.06, 0.0], [0.06, 0.2, 0.0], [0.0, 0.0, 0.08]])


def _centre(w):
    return w[w.shape[0] // 2, w.shape[1] // 2]


@pytest.mark.parametrize("d, a, b", [(D_ISO, 0.1, 0.1), (D_ORTHO, 0.15, 0.1)])
def test_navier_simply_supported_plate(d, a, b):
    # Navier's double series (101 x 101 odd terms: converged to < 1e-9 at the centre)
    xs, ys = np.linspace(0, a, 9), np.linspace(0, b, 9)
    w = plate_fe.solve_plate(xs, ys, d, Q, dict(x_lo=SS, x_hi=SS, y_lo=SS, y_hi=SS))
    ref = plate_fe.navier_deflection(a / 2, b / 2, a, b, d, Q)
    assert _centre(w) == pytest.approx(ref, rel=1e-4)
    # off-centre too (quarter point)
    assert w[2, 2] == pytest.approx(plate_fe.navier_deflection(a / 4, b / 4, a, b, d, Q), rel=1e-3)


def test_levy_plate_two_edges_clamped():
    a = 0.1
    xs, ys = np.linspace(0, a, 9), np.linspace(-a / 2, a / 2, 9)
    w = plate_fe.solve_plate(xs, ys, D_ISO, Q, dict(x_lo=SS, x_hi=SS, y_lo=CL, y_hi=CL))
    ref = plate_fe.levy_ss_clamped_deflection(a / 2, 0.0, a, a, D_ISO[0, 0], Q)
    assert _centre(w) == pytest.approx(ref, rel=1e-4)
    # Timoshenko §29, Table 29 (b / a = 1): 0.00192 q a^4 / D, 3 digits
    assert ref / (Q * a ** 4 / D_ISO[0, 0]) == pytest.approx(0.00192, abs=5e-6)


def test_clamped_square_and_fourth_order_convergence():
    a = 0.1
    errs = []
    for n in (3, 5, 9):
        xs = np.linspace(0, a, n)
        w = plate_fe.solve_plate(xs, xs, D_ISO, Q, dict(x_lo=SS, x_hi=SS, y_lo=SS, y_hi=SS))
        errs.append(abs(_centre(w) / plate_fe.navier_deflection(a / 2, a / 2, a, a, D_ISO, Q) - 1))
    order = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(order > 3.5)          # bicubic conforming element: h^4
    xs = np.linspace(0, a, 17)
    w = plate_fe.solve_plate(xs, xs, D_ISO, Q, dict(x_lo=CL, x_hi=CL, y_lo=CL, y_hi=CL))
    # Timoshenko Table 35 gives 0.00126 (3 digits; the series value is 0.0012653)
    assert _centre(w) / float(plate.clamped_square_plate_deflection(Q, a, D_ISO[0, 0])) == pytest.approx(1.0042, abs=5e-4)


def test_graded_mesh_keeps_the_closed_form():
    # a strongly graded (non-uniform) mesh in both directions: the element is exact per element,
    # so the answer stays on Navier
    a = 0.1
    xs = a * np.concatenate([[0.0], np.cumsum(skin_fe.graded_segment(1.0, 8, 6.0))])
    ys = a * np.concatenate([[0.0], np.cumsum(skin_fe.graded_segment(1.0, 8, 0.2))])
    w = plate_fe.solve_plate(xs, ys, D_ISO, Q, dict(x_lo=SS, x_hi=SS, y_lo=SS, y_hi=SS))
    ws = plate_fe.navier_deflection(xs[None, :], ys[:, None], a, a, D_ISO, Q)
    assert np.max(np.abs(w - ws)) < 2e-3 * ws.max()


def test_operators_are_symmetric_and_the_load_sums_to_the_force():
    xs, ys = np.linspace(0, 0.2, 5), np.array([0.0, 0.01, 0.03, 0.07, 0.1])
    for k in (plate_fe.bending_stiffness(xs, ys, D_ORTHO), plate_fe.geometric_stiffness(xs, ys, 3.0, 1.0),
              plate_fe.row_rod_stiffness(xs, ys, 2, 0.5)):
        assert abs(k - k.T).max() < 1e-12 * abs(k).max()
    f = plate_fe.pressure_load(xs, ys, Q)
    assert f[plate_fe.W::4].sum() == pytest.approx(Q * 0.2 * 0.1, rel=1e-12)
    # rigid motions carry no bending energy: w = 1 + 2x + 3y
    x, y = np.meshgrid(xs, ys)
    a = np.zeros(4 * x.size)
    a[0::4], a[1::4], a[2::4] = (1 + 2 * x + 3 * y).ravel(), 2.0, 3.0
    k = plate_fe.bending_stiffness(xs, ys, D_ORTHO)
    assert abs(a @ (k @ a)) < 1e-12 * (a @ a) * abs(k).max()
    # a uniform slope w_y = 3: geometric energy 1/2 N_y 9 A
    assert 0.5 * a @ (plate_fe.geometric_stiffness(xs, ys, 1.0) @ a) == pytest.approx(0.5 * 9 * 0.02, rel=1e-12)


def test_bad_axes_are_refused():
    with pytest.raises(ParameterError, match="ys"):
        plate_fe.bending_stiffness([0, 1], [0, 0], D_ISO)
    with pytest.raises(ParameterError, match="chord_elements"):
        skin_fe.FEMeshParams(3, 2, 2, 3.0, 4, (1, 2, 4, 8))


def _strip(d_scale):
    """One membrane cell of span L between held grips: tension N(p) = N + N' (p - L), tiny bending."""
    L, width, n = 0.01, 0.02, 100.0
    mesh = skin_fe.FEMeshParams(2, 32, 2, 100.0, 1, (1, 2, 4, 8))
    d = D_ISO / D_ISO[0, 0] * (d_scale * L) ** 2 * n       # sqrt(D / N) = d_scale L

    def case(dn):
        asm = lambda p: skin_fe.assemble_plate(width, 2, p, 0.0, d, 0.0, 0.0, mesh, 1)  # noqa: E731
        df, sol = skin_fe.end_pull(asm, lambda p: skin_fe.Tensions(n + dn * (p - L), 0.0, 0.0), L, 1, Q)
        op = asm(L)
        w = (op.expand @ sol.u)[0::4].reshape(len(op.ys), len(op.xs))
        return df, w[op.mid_rows[0], len(op.xs) // 2]
    return L, width, n, case


@pytest.mark.parametrize("dn_over_n_per_l", [0.0, 10.0])
def test_end_pull_change_is_the_membrane_formula(dn_over_n_per_l):
    # (8/3) (delta / L)^2 (L N' - 3 N) per width; the bending edge layer sqrt(D/N) = L / 1000 adds
    # ~0.4 % (measured 0.40 % and -0.32 %; 4 % at L / 100: it vanishes with the bending)
    L, width, n, case = _strip(1e-3)
    dn = dn_over_n_per_l * n / L
    df, delta = case(dn)
    assert delta == pytest.approx(Q * L ** 2 / (8 * n), rel=0.01)      # the parabola's sag
    formula = width * 8 / 3 * (delta / L) ** 2 * (L * dn - 3 * n)
    assert df == pytest.approx(formula, rel=0.01)
    assert np.sign(df) == np.sign(L * dn - 3 * n)


def test_end_pull_change_vanishes_where_l_n_prime_is_three_n():
    L, width, n, case = _strip(1e-3)
    df, delta = case(3 * n / L)
    scale = width * 8 / 3 * (delta / L) ** 2 * 3 * n
    assert abs(df) < 0.01 * scale


@pytest.fixture(scope="module")
def cell_case():
    prm = cell.load_params()
    return prm, cell_skin.cell_layout(prm, 1.0)


def test_rib_tops_carry_the_fmc_not_the_rib(cell_case):
    # the stringers carry the ribs: bonding the FMC over the 1.5 mm rib tops changes the rib
    # deflection by < 0.1 % and shortens the FMC's free span (its sag falls)
    _, lay = cell_case
    rib_b, rel_b, _, _ = skin_fe.static_deflection(lay, 9580.0, 2)
    rib_0, rel_0, _, _ = skin_fe.static_deflection(lay, 9580.0, 2, rib_top_m=0.0)
    assert rib_b == pytest.approx(rib_0, rel=1e-3)
    assert rel_b < 0.9 * rel_0
    # and the grid operator of the MuJoCo skin (no rib tops) gives the same rib deflection
    w, ribs, _ = ss.static_deflection(lay, 9580.0)
    assert ss.measures(lay, w, ribs)[0] == pytest.approx(rib_0, rel=1e-3)


def test_symmetric_about_the_chord_centre(cell_case):
    _, lay = cell_case
    _, _, op, sol = skin_fe.static_deflection(lay, 9580.0, 1)
    w = (op.expand @ sol.u)[0::4].reshape(len(op.ys), len(op.xs))
    assert np.allclose(w, w[:, ::-1], rtol=0, atol=1e-9 * np.abs(w).max())


def test_nonlinear_membrane_tension_is_consistent(cell_case):
    _, lay = cell_case
    _, _, op, sol = skin_fe.static_deflection(lay, 9580.0, 1)
    t = skin_fe.tensions(lay.skin, lay.pitch)
    assert sol.tension_n_per_m == pytest.approx(t.fmc + t.stretch_c * sol.q_membrane, rel=1e-9)
    # the equilibrium's gradient vanishes
    g = (op.k_linear + t.honeycomb * op.k_chain_unit + sol.tension_n_per_m * op.g_fmc) @ sol.u - 9580.0 * op.f_unit
    assert np.max(np.abs(g)) < 1e-8 * np.max(np.abs(9580.0 * op.f_unit))


def test_mesh_converges_at_fourth_order(cell_case):
    # nested refinements of the default graded mesh (skin/mujoco.toml [fe_mesh]): the FMC's
    # relative sag converges at ~h^4 and the default mesh is within 2 % of Richardson's value
    _, lay = cell_case
    mesh = skin_fe.load_fe_mesh()
    vals = [skin_fe.static_deflection(lay, 9580.0, s)[1] for s in (2, 4, 8)]
    rich = skin_fe.richardson(vals)
    assert rich["observed_order"] > 3.0
    default = skin_fe.static_deflection(lay, 9580.0, mesh.default_subdivision)[1]
    assert abs(default / rich["extrapolated"] - 1) < 0.02


def test_sample_fmc_relative_sag_against_the_thesis_bound():
    # not tuned: the converged model's FMC relative sag at the top load (thesis: < 0.25 mm) -- the
    # numbers docs/thesis-comparison.md gives: Skin #1 0.54 mm at 0 %, 0.38 mm at 100 %
    data = ss.load_model_data()
    lay0 = ss.layout(load_skin("skin1"), 0.0, data.mesh)
    lay1 = ss.layout(load_skin("skin1"), 1.0, data.mesh)
    assert skin_fe.static_deflection(lay0, 9580.0)[1] == pytest.approx(0.540e-3, rel=0.01)
    assert skin_fe.static_deflection(lay1, 9580.0)[1] == pytest.approx(0.384e-3, rel=0.01)


def test_loaded_crossing_strain_with_bonded_rib_tops():
    # the converged model's loaded and unloaded curves cross at strain ~0.019 (below the cell's
    # rest strain 0.056), without the rib tops at ~0.18: the bonded tops shorten the FMC span and
    # the N' term ((8/3)(delta/L)^2 L N') shrinks with the sag
    prm = cell.load_params()
    at = lambda e: cell_skin.cell_layout(prm, e)   # noqa: E731
    cross, df = skin_fe.crossing_strain(at, 9580.0, (0.0, 0.1, 0.3), subdivision=2)
    assert df[0] > 0 > df[1] > df[2]
    assert cross == pytest.approx(0.0192, abs=0.0005)
    cross_0, _ = skin_fe.crossing_strain(at, 9580.0, (0.1, 0.3), subdivision=2, rib_top_m=0.0)
    assert cross_0 == pytest.approx(0.18, abs=0.02)


def test_export_rebuilds_the_operator(cell_case):
    # the arrays a native solve consumes give back the same matrices and solution
    import scipy.sparse as sp

    _, lay = cell_case
    _, _, op, sol = skin_fe.static_deflection(lay, 9580.0, 1)
    ex = op.export()

    def back(m):
        return sp.csr_matrix((m["data"], m["indices"], m["indptr"]), shape=m["shape"])
    t = skin_fe.tensions(lay.skin, lay.pitch)
    k = back(ex["k_linear"]) + t.honeycomb * back(ex["k_chain_unit"]) + sol.tension_n_per_m * back(ex["g_fmc"])
    assert np.max(np.abs(k @ sol.u - 9580.0 * ex["f_unit"])) < 1e-8 * np.max(np.abs(9580.0 * ex["f_unit"]))
    assert list(ex["rib_index"]) == list(range(1, lay.n_ribs - 1))
    w = back(ex["expand"]) @ sol.u
    assert np.allclose(w[4 * np.arange(len(ex["xs"]) * len(ex["ys"]))].reshape(len(ex["ys"]), -1)[0], 0.0)
