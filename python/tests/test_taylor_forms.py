"""taylor_forms: the multilinear Taylor forms of a residual on a real subspace."""

import itertools

import numpy as np
import pytest

import lcorom

AF = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
U0 = 6.2851


def basis(q=2, seed=1):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((AF.n, q))


def test_linear_form_is_the_jacobian():
    # T_1(Bx) = A(ū₀) B x, the Jacobian from af.jacobian (its own analytic matrix).
    b = basis(3)
    tf = lcorom.taylor_forms(AF, U0, b, order=3, param_order=1)
    x = np.array([0.3, -1.2, 0.7])
    np.testing.assert_allclose(tf.form(1, 0, x), AF.jacobian(U0) @ (b @ x), rtol=1e-12, atol=1e-12)
    # With one ū-derivative: a central difference of the Jacobian in ū (its O(h²) error
    # is far below the tolerance for h = 1e-4).
    h = 1e-4
    dj = (AF.jacobian(U0 + h) - AF.jacobian(U0 - h)) / (2 * h)
    np.testing.assert_allclose(tf.form(1, 1, x).real, dj @ (b @ x), rtol=1e-7, atol=1e-9)
    assert tf.residual_evals == 0 and tf.error is None


def test_cubic_form_against_the_residual_along_a_line():
    # R(εv) for v = Bx is a polynomial of degree 5 in ε (the aerofoil's residual, Eq. 31,
    # is linear plus the pitch spring's α³ and α⁵ terms), so a degree-5 fit through 11
    # residual evaluations recovers its ε³ coefficient c₃ to round-off, and
    # T_3(v, v, v) = d³R(εv)/dε³ at 0 = 3! c₃.
    b = basis(2)
    tf = lcorom.taylor_forms(AF, U0, b, order=5, param_order=0)
    x = np.array([0.4, -0.9])
    v = b @ x
    eps = np.linspace(-0.5, 0.5, 11)
    r = np.array([AF.residual(e * v, U0) for e in eps])
    c = np.polynomial.polynomial.polyfit(eps, r, 5)
    np.testing.assert_allclose(tf.form(3, 0, x, x, x).real, 6 * c[3], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(tf.form(5, 0, *[x] * 5).real, 120 * c[5], rtol=1e-7, atol=1e-9)
    # The diagonal is k! Σ_β a_β x^β over the sorted indices.
    idx, a = tf.indices(3), tf.coef(0, 3)
    mono = np.prod(x[idx], axis=1)
    np.testing.assert_allclose(6 * mono @ a, tf.form(3, 0, x, x, x).real, rtol=1e-12, atol=1e-14)


def test_indices_are_sorted_multi_indices():
    tf = lcorom.taylor_forms(AF, U0, basis(3), order=3, param_order=0)
    idx = tf.indices(3)
    expected = list(itertools.combinations_with_replacement(range(3), 3))
    assert [tuple(r) for r in idx] == expected
    assert tf.coef(0, 3).shape == (len(expected), AF.n)


def test_analytic_and_fd_agree():
    # The state stencil at K = 5 is exact for the quintic residual: the ū-free terms agree
    # to round-off. The ū-derivatives carry the O(h_ū²) truncation of the ū stencil, which
    # the doubled-step estimate (about 3x the error at h) bounds.
    b = basis(2)
    an = lcorom.taylor_forms(AF, U0, b, order=5, param_order=2)
    fd = lcorom.taylor_forms(AF, U0, b, order=5, param_order=2, method="fd", fd_error=True)
    assert fd.residual_evals > 0
    assert fd.error.shape == (3, 6)
    for j in range(3):
        for k in range(1, 6):
            ref = an.coef(j, k)
            scale = max(np.abs(ref).max(), 1e-3)
            diff = np.abs(fd.coef(j, k) - ref).max()
            if j == 0:
                assert diff <= 1e-10 * scale, (j, k, diff)
            else:
                assert diff <= fd.error[j, k] + 1e-12 * scale, (j, k, diff, fd.error[j, k])
                assert diff <= 1e-4 * scale, (j, k, diff)


def test_forms_are_symmetric():
    b = basis(3)
    tf = lcorom.taylor_forms(AF, U0, b, order=5, param_order=1)
    rng = np.random.default_rng(7)
    xs = [rng.standard_normal(3) for _ in range(3)]
    ref = tf.form(3, 1, *xs)
    for perm in itertools.permutations(xs):
        np.testing.assert_allclose(tf.form(3, 1, *perm), ref, rtol=1e-12, atol=1e-14)


def test_bad_arguments():
    with pytest.raises(ValueError, match="basis"):
        lcorom.taylor_forms(AF, U0, np.ones((AF.n + 1, 2)))
    with pytest.raises(ValueError, match="basis"):
        lcorom.taylor_forms(AF, U0, np.ones(AF.n))
    with pytest.raises(ValueError, match="basis"):
        lcorom.taylor_forms(AF, U0, np.ones((AF.n, 0)))
    with pytest.raises(ValueError, match="order"):
        lcorom.taylor_forms(AF, U0, basis(), order=6)
    with pytest.raises(ValueError, match="method"):
        lcorom.taylor_forms(AF, U0, basis(), method="spline")
    tf = lcorom.taylor_forms(AF, U0, basis(), order=3, param_order=0)
    with pytest.raises(ValueError, match="x"):
        tf.form(3, 0, np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match="x"):
        tf.form(1, 0, np.ones(3))
    with pytest.raises(ValueError, match="k"):
        tf.indices(4)
    with pytest.raises(ValueError, match="j"):
        tf.coef(1, 1)
