"""The k eigenpairs nearest a shift (shift-invert Krylov–Schur) against the dense result."""

import numpy as np
import pytest

import lcorom


def _match(values, dense):
    """Index of the dense eigenvalue nearest each of ``values``."""
    return np.array([np.argmin(np.abs(dense - v)) for v in values])


@pytest.mark.parametrize("sigma, k", [(0.1j, 4), (-0.05, 6), (None, 3)])
def test_nearest_pairs_equal_the_dense_ones(sigma, k):
    af = lcorom.Aerofoil(beta3=3.0)
    u = 5.0
    # Expected: the dense decomposition of the same Jacobian.
    dv, dr, dl = af.eigen(u)
    e = af.eigen(u, k=k, sigma=sigma)
    values, right, left = e
    assert values.shape == (k,) and right.shape == (10, k) and left.shape == (10, k)
    idx = _match(values, dv)
    np.testing.assert_allclose(values, dv[idx], atol=1e-10)
    if sigma is None:
        # Without a shift: the k eigenvalues with Im >= 0 of largest real part (DESIGN.md),
        # from the dense decomposition for a model this small.
        np.testing.assert_allclose(values, dv[dv.imag >= 0][:k], atol=1e-12)
    else:
        # The k nearest the shift.
        assert np.max(np.abs(values - sigma)) <= np.sort(np.abs(dv - sigma))[k - 1] * (1 + 1e-12)
    # Same scaling convention, so the same vectors.
    np.testing.assert_allclose(right, dr[:, idx], atol=1e-8)
    np.testing.assert_allclose(left, dl[:, idx], atol=1e-8 * max(1.0, np.abs(dl).max()))
    real = values.imag == 0
    np.testing.assert_allclose(left.conj().T @ right, np.diag(np.where(real, 0.5, 1.0)), atol=1e-10)
    a = af.jacobian(u)
    np.testing.assert_allclose(a @ right, right * values, atol=1e-10)
    np.testing.assert_allclose(a.T @ left, left * values.conj(), atol=1e-9)


def test_bad_arguments_raise_value_error():
    af = lcorom.Aerofoil()
    with pytest.raises(ValueError, match="sigma"):
        af.eigen(5.0, sigma=0.1j)
    with pytest.raises(ValueError, match="k"):
        af.eigen(5.0, k=0)
    with pytest.raises(ValueError, match="k"):
        af.eigen(5.0, k=11)
    with pytest.raises(ValueError, match="sigma"):
        af.eigen(5.0, k=2, sigma=complex("nan"))


def test_a_repeated_eigenvalue_is_found_as_often_as_asked():
    # A = diag(−0.1, …) with a rotation block [[u − 1, −1], [1, u − 1]] at the top: −0.1 has
    # multiplicity n − 2, which one Krylov start vector cannot resolve (its Krylov space
    # becomes invariant after three vectors). The eigensolver goes on from new directions,
    # so the six eigenvalues nearest 0.5i are i and five times −0.1, exactly, with
    # eigenvectors; and a ROM on the critical pair builds.
    sp = pytest.importorskip("scipy.sparse")
    n = 200

    def residual(w, u, wg):
        r = -0.1 * np.asarray(w, dtype=float)
        r[0], r[1] = (u - 1.0) * w[0] - w[1], w[0] + (u - 1.0) * w[1]
        return r

    pattern = sp.identity(n, format="csc") + sp.eye(n, k=1) + sp.eye(n, k=-1)
    m = lcorom.Model.from_function(residual, n, jac_sparsity=pattern)
    e = m.eigen(1.0, k=6, sigma=0.5j)
    values = np.sort_complex(e.values)
    np.testing.assert_allclose(values, [-0.1] * 5 + [1j], atol=1e-12)
    a = m.jacobian(1.0)
    for lam, phi in zip(e.values, e.right.T):
        assert np.linalg.norm(a @ phi - lam * phi) < 1e-10 * np.linalg.norm(phi)
    rom = lcorom.Rom.build(m, 1.0, order=3, method="fd")
    np.testing.assert_allclose(rom.eigenvalues, [1j], atol=1e-12)
