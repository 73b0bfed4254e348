"""Large models that can only be evaluated: sparse Jacobians from a pattern by coloured
finite differences, models in descriptor form E dW/dt = F(W, u), and the sparse paths
that every analysis takes for them.

The independent references are the native Goland wing (its analytic descriptor pair and
its own flutter and shift-invert paths), a greedy column colouring computed here in
Python, and scipy.sparse.linalg.eigs on the same matrices."""

import threading
import time

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import lcorom

U = 120.0  # m/s, below the wing's flutter speed of about 137 m/s


class Counting:
    """A function that counts its calls and the points it was asked for."""

    def __init__(self, f, vectorized=False):
        self.f, self.vectorized, self.calls, self.points = f, vectorized, 0, 0

    def __call__(self, w, u, wg):
        self.calls += 1
        if self.vectorized:
            self.points += w.shape[1]
            return np.stack([self.f(w[:, i], u[i], wg[i]) for i in range(w.shape[1])], axis=1)
        self.points += 1
        return self.f(w, u, wg)


def greedy_colours(pattern):
    """Colours of the columns of a sparse pattern, greedily in column order: each column
    takes the smallest colour not used by a column it shares a row with."""
    a = sp.csc_array(pattern, dtype=bool)
    r = sp.csr_array(a)
    colour = -np.ones(a.shape[1], dtype=int)
    for j in range(a.shape[1]):
        rows = a.indices[a.indptr[j]:a.indptr[j + 1]]
        taken = {colour[k] for i in rows for k in r.indices[r.indptr[i]:r.indptr[i + 1]] if colour[k] >= 0}
        c = 0
        while c in taken:
            c += 1
        colour[j] = c
    return colour.max() + 1


@pytest.fixture(scope="module")
def wing():
    return lcorom.Wing(n_elements=10)


def black_box(wing, vectorized=False):
    """The wing as a user would bring it: its descriptor residual, E, and Â's pattern."""
    e, a = wing.sparse_descriptor(U)
    f = Counting(wing.descriptor_residual, vectorized)
    m = lcorom.Model.from_function(
        f, wing.n, mass=e, jac_sparsity=(a != 0), vectorized=vectorized, u_range=(10.0, 400.0)
    )
    return m, f, a


@pytest.mark.parametrize("vectorized", [False, True])
def test_coloured_difference_equals_the_wings_analytic_descriptor(wing, vectorized):
    m, f, a = black_box(wing, vectorized)
    f.calls = f.points = 0
    e2, a2 = m.sparse_descriptor(U)
    # E is handed back as given; Â from 2 evaluations per colour of the Python colouring,
    # and one more for the equilibrium check (R(0) = 0 exactly, so no scale is needed).
    assert abs(e2 - wing.sparse_descriptor(U)[0]).max() == 0.0
    assert f.points == 2 * greedy_colours(a != 0) + 1
    assert f.calls == (2 if vectorized else f.points)
    # F is linear in W here (no root spring), so the central difference is exact up to
    # rounding of F's loads, O(ε·|Â|·|W|/h).
    err = abs(a2 - a).max() / abs(a).max()
    assert err < 1e-9, err


def test_the_wings_colours_do_not_grow_with_its_size():
    # Â is banded (element blocks), so the number of colours, and with it the cost of a
    # Jacobian in residual evaluations, is the same at every N.
    counts = {greedy_colours(lcorom.Wing(n_elements=n).sparse_descriptor(U)[1] != 0) for n in (10, 40)}
    assert len(counts) == 1 and counts.pop() < 40


def test_descriptor_residual_times_inverse_mass_is_the_residual(wing):
    rng = np.random.default_rng(1)
    w = 1e-3 * rng.standard_normal(wing.n)
    e, _ = wing.sparse_descriptor(U)
    r = wing.residual(w, U, 0.01)
    f = wing.descriptor_residual(w, U, 0.01)
    assert np.max(np.abs(e @ r - f)) < 1e-10 * np.max(np.abs(f))


def test_descriptor_residual_takes_many_states_at_once(wing):
    # Expected: the columns of the (n, k) call are the one-state calls, bit for bit, with
    # u and wg per column or shared; a wrong shape is refused naming the argument.
    rng = np.random.default_rng(2)
    w = 1e-3 * rng.standard_normal((wing.n, 3))
    us, wgs = np.array([100.0, 120.0, 140.0]), np.array([0.0, 0.01, -0.02])
    many = wing.descriptor_residual(w, us, wgs)
    assert many.shape == (wing.n, 3)
    for i in range(3):
        assert np.array_equal(many[:, i], wing.descriptor_residual(w[:, i], us[i], wgs[i]))
    shared = wing.descriptor_residual(w, U)
    assert np.array_equal(shared[:, 1], wing.descriptor_residual(w[:, 1], U))
    with pytest.raises(ValueError, match="w: must have shape"):
        wing.descriptor_residual(np.zeros((wing.n + 1, 2)), U)
    with pytest.raises(ValueError, match="u: must have length 3"):
        wing.descriptor_residual(w, us[:2])


def test_black_box_wing_gives_the_native_flutter_point_and_eigenpairs(wing):
    m, f, _ = black_box(wing)
    native = wing.flutter()
    bb = m.flutter()
    assert abs(bb.u - native.u) < 1e-8 * native.u
    assert abs(bb.frequency - native.frequency) < 1e-8 * native.frequency
    # Six pairs nearest 70i rad/s by shift-invert, against the native pencil's.
    en, eb = wing.eigen(U, k=6, sigma=70j), m.eigen(U, k=6, sigma=70j)
    assert np.max(np.abs(eb.values - en.values)) < 1e-10 * np.max(np.abs(en.values))
    # The vectors of the structural (complex) modes; the Wagner-lag eigenvalues are a
    # near-repeated cluster whose vectors are not individually determined.
    complex_modes = [j for j in range(6) if en.values[j].imag > 1.0]
    assert len(complex_modes) >= 2
    for j in complex_modes:
        phi_n, phi_b = en.right[:, j], eb.right[:, j]
        c = np.vdot(phi_b, phi_n) / np.vdot(phi_b, phi_b)
        assert np.linalg.norm(c * phi_b - phi_n) < 1e-9 * np.linalg.norm(phi_n)
    # And scipy's ARPACK on the native pair (Â − σE)⁻¹E agrees on the eigenvalues.
    e, a = wing.sparse_descriptor(U)
    ref = spla.eigs(a.astype(complex), k=6, M=e.astype(complex), sigma=70j, return_eigenvectors=False)
    ref = np.sort_complex(ref)
    got = np.sort_complex(eb.values)
    assert np.max(np.abs(got - ref)) < 1e-8 * np.max(np.abs(ref))


def test_sparse_jacobian_of_a_pattern_model_equals_its_matrix():
    # R(W) = A W − (W·W) W with A tridiagonal: the coloured difference at 0 recovers A.
    n = 500
    rng = np.random.default_rng(3)
    a = sp.diags([rng.standard_normal(n - 1), -1.0 - rng.random(n), rng.standard_normal(n - 1)],
                 [-1, 0, 1], format="csc")

    def residual(w, u, wg):
        return u * (a @ w) - np.dot(w, w) * w

    m = lcorom.Model.from_function(residual, n, jac_sparsity=(a != 0))
    j = m.sparse_jacobian(2.0)
    assert isinstance(j, sp.csc_array)
    # The cubic couples every state: its central difference over a colour of m ≈ n/3
    # columns with step h = √ε leaves m·h² ≈ 4e-14 on the diagonal, beside rounding
    # O(ε|A|).
    assert abs(j - 2.0 * a).max() < 1e-12


def test_jacobian_may_be_any_scipy_sparse_matrix():
    # The same tridiagonal model with its Jacobian as CSR, COO and dense: one answer.
    n = 120
    rng = np.random.default_rng(4)
    base = sp.diags([0.3 * rng.standard_normal(n - 1), -0.2 - rng.random(n),
                     0.3 * rng.standard_normal(n - 1)], [-1, 0, 1], format="csr")

    def residual(w, u, wg):
        return base @ w + u * w

    vals = []
    for kind in (lambda u: sp.csr_array(base + u * sp.eye(n)), lambda u: sp.coo_matrix(base + u * sp.eye(n)),
                 lambda u: (base + u * sp.eye(n)).toarray()):
        m = lcorom.Model.from_function(residual, n, jacobian=kind, positive=False)
        vals.append(np.sort_complex(m.eigen(0.1, k=3, sigma=0.5).values))
    assert np.max(np.abs(vals[0] - vals[1])) < 1e-12
    assert np.max(np.abs(vals[0] - vals[2])) < 1e-12
    ref = np.sort_complex(spla.eigs(sp.csc_array(base + 0.1 * sp.eye(n)), k=3, sigma=0.5,
                                    return_eigenvectors=False))
    assert np.max(np.abs(vals[0] - ref)) < 1e-10


def test_a_large_model_without_a_sparse_linear_part_is_refused_at_once():
    calls = []

    def residual(w, u, wg):
        calls.append(1)
        return -w

    m = lcorom.Model.from_function(residual, 100_000)
    for call in (lambda: m.flutter(u_min=1.0, u_max=2.0), lambda: m.eigen(1.0),
                 lambda: m.jacobian(1.0), lambda: lcorom.Rom.build(m, 1.0, ["critical"], method="fd")):
        start = time.perf_counter()
        with pytest.raises(ValueError, match="jac_sparsity"):
            call()
        assert time.perf_counter() - start < 1.0
    assert not calls


def chain(k_pairs):
    """A supercritical Hopf oscillator at u = 1 (frequency 1) driving a chain of damped
    oscillators, each coupled to the one before: banded, with 2·k_pairs states."""
    n = 2 * k_pairs
    k = np.arange(k_pairs)
    d = 0.1 + 0.01 * k
    om = 2.0 + 0.05 * k

    def residual(w, u, wg):
        x, y = w[0::2], w[1::2]
        dx = -d * x - om * y
        dy = om * x - d * y
        dx[1:] += 0.1 * x[:-1] + 0.05 * x[:-1] ** 2
        r2 = x[0] ** 2 + y[0] ** 2
        dx[0] = (u - 1.0) * x[0] - y[0] - r2 * x[0]
        dy[0] = x[0] + (u - 1.0) * y[0] - r2 * y[0]
        out = np.empty_like(w)
        out[0::2], out[1::2] = dx, dy
        return out

    rows, cols = [], []
    for i in range(n):
        for j in range(max(0, i - 3), min(n, i + 2)):
            rows.append(i)
            cols.append(j)
    pattern = sp.coo_array((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    return residual, n, pattern


def within(seconds, f, *args, **kwargs):
    """f(*args, **kwargs), failing the test if it has not returned after `seconds`."""
    out = {}

    def run():
        try:
            out["value"] = f(*args, **kwargs)
        except BaseException as e:  # noqa: BLE001 - re-raised below
            out["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"no answer after {seconds} s"
    if "error" in out:
        raise out["error"]
    return out["value"]


def test_rom_build_on_a_large_model_selects_modes_by_shift_invert():
    # 3002 states: above the dense-difference limit, so a dense path would be refused
    # (and a dense eigen-decomposition would take minutes).
    residual, n, pattern = chain(1501)
    m = lcorom.Model.from_function(residual, n, jac_sparsity=pattern, positive=False)
    rom = within(60, lcorom.Rom.build, m, 1.0, ["critical"], order=3, param_order=1, method="fd")
    assert abs(rom.eigenvalues[0] - 1j) < 1e-10
    e = m.eigen(1.0, k=1, sigma=1j)
    ref = lcorom.Rom.from_modes(m, 1.0, e.values, e.right, e.left, order=3, param_order=1, method="fd")
    got = {tuple(x): c for x, c in rom.terms}
    want = {tuple(x): c for x, c in ref.terms}
    assert got.keys() == want.keys()
    scale = max(np.max(np.abs(c)) for c in want.values())
    assert max(np.max(np.abs(got[k] - want[k])) for k in want) < 1e-8 * scale


def test_orbits_of_a_large_model_are_refused_and_taken_on_its_rom():
    # 600 states, above the shooting limit: orbit shooting would integrate 360,000
    # variational states. Refused before any evaluation, naming the argument and the way
    # out; the ROM of the same model has its orbits, and harmonic balance from them the
    # full model's. Expected amplitude: the driving Hopf
    # oscillator's r = √(u − 1) (r' = (u − 1)r − r³), which the chain does not feed back.
    residual, n, pattern = chain(300)
    calls = []

    def counted(w, u, wg):
        calls.append(1)
        return residual(w, u, wg)

    m = lcorom.Model.from_function(counted, n, jac_sparsity=pattern, positive=False)
    calls.clear()  # from_function's own check of the output's shape
    y0 = np.zeros(n)
    y0[0] = 0.3
    for call in (lambda: lcorom.continue_orbits(m, 0.9, 1.2),
                 lambda: lcorom.cycle_fold(m, 1.09, y0, 2 * np.pi)):
        with pytest.raises(ValueError, match="model_or_rom: .*600 states.*reduced model"):
            call()
    assert not calls
    rom = lcorom.Rom.build(m, 1.0, ["critical"], order=3, param_order=1, method="fd")
    branch = lcorom.continue_orbits(rom, 0.95, 1.1)
    name = branch.names[0]
    r = branch.amplitude(name)
    assert len(branch) > 3
    assert np.max(np.abs(r - np.sqrt(branch.u - 1.0))) < 1e-6
    # The full model's own cycle at one speed, by harmonic balance from the ROM's: the
    # driving oscillator's r = √(u − 1) and period 2π exactly (its frequency does not
    # depend on the amplitude), on the sparse path (600 states, one sparse LU per
    # harmonic), where shooting is refused.
    hb = lcorom.harmonic_balance(m, 1.05, rom)
    assert abs(hb["amplitude"][name] - np.sqrt(0.05)) < 1e-8
    assert abs(hb["period"] - 2.0 * np.pi) < 1e-8


def test_hopf_normal_form_on_the_sparse_path_equals_the_dense_one():
    # 80 states: with the pattern the normal form takes the sparse path (shift-invert and
    # sparse LUs), without it the dense one. The chain is driven by, and does not act on,
    # the Hopf pair x' = (u − 1)x − y − r²x, y' = x + (u − 1)y − r²y: ω = 1, dλ/du = 1,
    # and its cycles x² + y² = u − 1 exactly, so that the amplitude of x is √(u − 1).
    residual, n, pattern = chain(40)
    dense = lcorom.Model.from_function(residual, n, positive=False, u_range=(0.5, 1.5))
    sparse = lcorom.Model.from_function(residual, n, jac_sparsity=pattern, positive=False,
                                        u_range=(0.5, 1.5))
    a, b = lcorom.hopf_normal_form(dense), lcorom.hopf_normal_form(sparse)
    assert abs(a.u - 1.0) < 1e-10 and abs(b.u - 1.0) < 1e-10
    assert abs(a.omega - 1.0) < 1e-10 and abs(b.omega - 1.0) < 1e-10
    assert a.l1 < 0
    assert abs(b.l1 - a.l1) < 1e-9 * abs(a.l1)
    for nf in (a, b):
        (amp,) = nf.amplitude(1.01, state="w0", order=3)
        assert abs(amp - 0.1) < 1e-6
    assert abs(b.l2 - a.l2) < 1e-7 * max(1.0, abs(a.l2))
    assert abs(a.dlambda_du - 1.0) < 1e-7 and abs(b.dlambda_du - 1.0) < 1e-7
    assert a.criticality == b.criticality == "supercritical"


def test_a_model_with_a_dense_jacobian_needs_no_scipy():
    # scipy is needed only for the sparse arguments and results; hide it in a fresh
    # interpreter and run a dense model with its own Jacobian.
    import subprocess
    import sys

    code = (
        "import sys\n"
        "sys.modules['scipy'] = None\n"
        "sys.modules['scipy.sparse'] = None\n"
        "import numpy as np, lcorom\n"
        "f = lambda w, u, wg: np.array([(u - 1) * w[0] - w[1], w[0] + (u - 1) * w[1]])\n"
        "j = lambda u: np.array([[u - 1.0, -1.0], [1.0, u - 1.0]])\n"
        "m = lcorom.Model.from_function(f, 2, jacobian=j, positive=False, u_range=(0.5, 1.5))\n"
        "print(round(m.flutter().u, 12))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "1.0"


def test_tracing_a_few_modes_of_a_sparse_model_follows_the_dense_branches(wing):
    # The black-box wing (n = 122, the sparse path: shift-invert from the slowest modes'
    # frequencies, then inverse iteration from each prediction) against the native wing's
    # full trace (dense decompositions, branches matched by overlap) over 60–160 m/s,
    # through the flutter speed: each mode followed stays on one dense branch.
    us = np.linspace(60.0, 160.0, 11)
    full = wing.trace_eigenvalues(us)
    m, _, _ = black_box(wing)
    # The native wing starts from its in-vacuo frequencies, the black box from those of
    # its slowest modes: different candidates, each followed on its own dense branch.
    for model in (m, wing):
        few = model.trace_eigenvalues(us, k=3)
        assert few.shape == (11, 3)
        columns = [int(np.argmin(np.abs(full[0] - l))) for l in few[0]]
        assert len(set(columns)) == 3
        np.testing.assert_allclose(few, full[:, columns], rtol=1e-8)
    # The black box's critical mode crosses: Re λ changes sign between 130 and 140 m/s.
    few = m.trace_eigenvalues(us, k=3)
    crit = few[:, np.argmax(few[-1].real)]
    assert crit[7].real < 0 < crit[8].real


def test_tracing_every_mode_of_a_large_sparse_model_is_refused():
    residual, n, pattern = chain(1501)
    counted = Counting(residual)
    m = lcorom.Model.from_function(counted, n, jac_sparsity=pattern, positive=False)
    with pytest.raises(ValueError, match="give k"):
        m.trace_eigenvalues([0.9, 1.0])
    assert counted.calls == 0  # refused before any work
    tr = m.trace_eigenvalues(np.linspace(0.95, 1.15, 5), k=1)
    # The rightmost complex mode is the chain's head, λ = (u − 1) + i exactly: its block
    # depends on no other state (the chain feeds forward only), and every other mode has
    # Re λ = −d_k ≤ −0.1.
    np.testing.assert_allclose(tr[:, 0], np.linspace(-0.05, 0.15, 5) + 1j, atol=1e-9)
