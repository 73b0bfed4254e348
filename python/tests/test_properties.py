"""Property-based tests of the public functions' arguments: hostile values (NaN, inf,
extreme magnitudes, booleans, wrong shapes and dtypes, empty and duplicate names) give a
clear exception of a documented type, or a finite result — never a crash, a hang or a
PanicException (which derives from BaseException, so it escapes the `except` below and
fails the test).

The examples are derandomised, so that CI runs the same ones every time; the counts are
kept small (EXAMPLES below, about 300 in all)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lcorom

# A clear failure: a ValueError naming the argument (or a TypeError for a value of the
# wrong Python type), IntegrationError for a numerical failure, a RuntimeError saying what
# a search did not find, MemoryError for a size that cannot be allocated.
CLEAR = (ValueError, TypeError, RuntimeError, MemoryError)

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])

EXAMPLES = {
    "simulate": 60,
    "eigen": 40,
    "build": 40,
    "aerofoil": 40,
    "gust": 40,
    "from_function": 40,
    "amplitude": 40,
}

# Floats a user might pass by mistake, beside ordinary ones.
hostile_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324]),
    st.floats(-10.0, 10.0),
)
hostile_ints = st.one_of(
    st.integers(-3, 12), st.sampled_from([True, False, 2**63, -(2**63), 10**30])
)


def arrays(n):
    """Array-likes around length `n`: wrong lengths, dtypes and shapes among them."""
    lengths = st.sampled_from([0, 1, n - 1, n, n + 1])
    floats = st.lists(hostile_floats, min_size=0, max_size=n + 1).map(np.array)
    shaped = lengths.map(lambda k: np.zeros((k, 2)))
    typed = st.sampled_from([np.float32, np.int64, np.complex128, bool, object]).map(
        lambda t: np.ones(n, dtype=t)
    )
    return st.one_of(floats, shaped, typed, st.just([]), st.just("abc"), st.none())


def finite_solution(sol):
    assert np.all(np.isfinite(sol.t)) and np.all(np.isfinite(sol.y))


AF = lcorom.Aerofoil(beta3=3.0)


@settings(max_examples=EXAMPLES["simulate"], **SETTINGS)
@given(
    u=hostile_floats,
    # Short runs (a long one is a legitimate wait, not a hang), and the hostile values.
    t_end=st.one_of(st.floats(-1.0, 50.0), st.sampled_from([math.nan, math.inf, 0.0, 1e-300])),
    w0=arrays(10),
    t_eval=arrays(5),
    rtol=hostile_floats,
    max_step=st.one_of(st.none(), hostile_floats),
    max_steps=st.one_of(st.none(), st.integers(-3, 10**4), st.booleans(),
                        st.just(10**30)),
)
def test_simulate_gives_a_finite_run_or_a_clear_error(u, t_end, w0, t_eval, rtol, max_step,
                                                      max_steps):
    try:
        sol = AF.simulate(u, t_end, w0=w0, t_eval=t_eval, rtol=rtol, max_step=max_step,
                          max_steps=max_steps)
    except CLEAR:
        return
    finite_solution(sol)


@settings(max_examples=EXAMPLES["eigen"], **SETTINGS)
@given(
    u=hostile_floats,
    k=st.one_of(st.none(), hostile_ints),
    sigma=st.one_of(st.none(), st.complex_numbers(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0j, 1e300j, -0.05 + 0.2j])),
)
def test_eigen_gives_finite_pairs_or_a_clear_error(u, k, sigma):
    try:
        e = AF.eigen(u, k=k, sigma=sigma)
    except CLEAR:
        return
    assert np.all(np.isfinite(e.values))
    assert np.all(np.isfinite(e.right)) and np.all(np.isfinite(e.left))


modes = st.one_of(
    st.none(),
    st.just("critical"),
    st.lists(
        st.one_of(st.sampled_from(["critical", "nope", ""]),
                  st.complex_numbers(max_magnitude=1e6),
                  st.sampled_from([complex(math.nan, 0.0), complex(math.inf, 1.0)])),
        min_size=0, max_size=4,
    ),
    st.just(["critical", "critical"]),
    st.just(3),
)


@settings(max_examples=EXAMPLES["build"], **SETTINGS)
@given(
    u0=st.one_of(hostile_floats, st.floats(5.0, 7.0)),
    modes=modes,
    order=hostile_ints,
    param_order=hostile_ints,
    method=st.sampled_from(["auto", "analytic", "fd", "FD", "bogus"]),
)
def test_rom_build_gives_a_finite_rom_or_a_clear_error(u0, modes, order, param_order, method):
    try:
        rom = lcorom.Rom.build(AF, u0, modes, order=order, param_order=param_order,
                               method=method)
    except CLEAR:
        return
    assert np.all(np.isfinite(rom.eigenvalues))
    for _, c in rom.terms:
        assert np.all(np.isfinite(c))


@settings(max_examples=EXAMPLES["aerofoil"], **SETTINGS)
@given(
    field=st.sampled_from(["omega_bar", "mu", "a_h", "x_alpha", "r_alpha", "zeta_xi",
                           "zeta_alpha", "beta3", "beta5"]),
    value=st.one_of(hostile_floats, st.booleans(), st.just("1.0")),
)
def test_aerofoil_parameters_give_a_usable_model_or_a_clear_error(field, value):
    try:
        af = lcorom.Aerofoil(**{field: value})
        e = af.eigen(6.0)
    except CLEAR:
        return
    assert np.all(np.isfinite(e.values))


@settings(max_examples=EXAMPLES["gust"], **SETTINGS)
@given(kind=st.sampled_from(["cosine", "sharp", "tabulated"]), a=hostile_floats,
       b=hostile_floats, c=hostile_floats, t=arrays(4), w=arrays(4))
def test_gusts_are_finite_where_evaluated_or_refused(kind, a, b, c, t, w):
    try:
        if kind == "cosine":
            g = lcorom.OneMinusCosine(w0=a, length=b, t0=c)
        elif kind == "sharp":
            g = lcorom.SharpEdgedGust(w0=a, t0=b)
        else:
            g = lcorom.TabulatedGust(t, w)
    except CLEAR:
        return
    values = g(np.linspace(-1.0, 50.0, 11))
    assert np.all(np.isfinite(values))
    assert all(math.isfinite(b) for b in g.breakpoints())


@settings(max_examples=EXAMPLES["from_function"], **SETTINGS)
@given(
    n=hostile_ints,
    names=st.one_of(st.none(), st.lists(st.sampled_from(["x", "y", "", "x"]), max_size=3),
                    st.just([1, 2])),
    returns=st.sampled_from(["ok", "nan", "int", "short", "none", "raise"]),
)
def test_a_users_model_runs_or_fails_clearly(n, names, returns):
    def residual(w, u, wg):
        if returns == "nan":
            return np.full_like(w, np.nan)
        if returns == "int":
            return np.zeros(len(w), dtype=int)
        if returns == "short":
            return -w[:-1]
        if returns == "none":
            return None
        if returns == "raise":
            raise ArithmeticError("a user's failure")
        return np.array([-w[1] + (u - 1.0) * w[0], w[0] + (u - 1.0) * w[1]][: len(w)]
                        + [-x for x in w[2:]])

    try:
        m = lcorom.Model.from_function(residual, n, state_names=names)
        e = m.eigen(0.5)
        sol = m.simulate(0.5, 2.0, w0=np.full(m.n, 0.1))
    except (*CLEAR, ArithmeticError):
        return
    assert np.all(np.isfinite(e.values))
    finite_solution(sol)


@settings(max_examples=EXAMPLES["amplitude"], **SETTINGS)
@given(t=arrays(6), y=arrays(6))
def test_lco_amplitude_of_any_arrays_is_finite_or_refused(t, y):
    try:
        a = lcorom.lco_amplitude((t, y))
    except CLEAR:
        return
    assert all(math.isfinite(v) for v in a.values)
    assert math.isfinite(a.period) or math.isnan(a.period)


# What the properties above found, each as a test of its own.


def test_a_shift_far_from_the_spectrum_is_refused_not_answered_with_wrong_pairs():
    # Shift-invert with |σ| ≫ ‖A‖ converged Ritz values relative to the largest one only:
    # at σ = 1e12 i the "eigenvalues" returned had backward errors up to 2e-2, at 1e16 i
    # they were not eigenvalues at all (4.02 + 2i for the aerofoil, whose eigenvalues lie
    # within |λ| < 2). Expected: numpy's eigenvalues of the same Jacobian.
    a = AF.jacobian(1.0)
    exact = np.linalg.eigvals(a)
    for sigma in (1e12j, 1e16j):
        with pytest.raises(ValueError, match="sigma: the eigenpairs found nearest"):
            AF.eigen(1.0, k=3, sigma=sigma)
    with pytest.raises(ValueError, match="^sigma: "):
        AF.eigen(1.0, k=3, sigma=1e300j)
    # A shift a few thousand times the spectrum's size gives the eigenvalues (measured
    # within 1e-11), and far ones (1e10 i is refined at each pair's own eigenvalue) pairs
    # whose backward error is at most the documented 1e-6 of (‖A‖₁ + |λ|)‖φ‖.
    for lam in AF.eigen(1.0, k=3, sigma=1e4j).values:
        assert np.min(np.abs(exact - lam)) < 1e-9
    norm_a = np.abs(a).sum(axis=0).max()
    for sigma in (1e8j, 1e10j):
        e = AF.eigen(1.0, k=3, sigma=sigma)
        for lam, phi in zip(e.values, e.right.T):
            r = np.linalg.norm(a @ phi - lam * phi)
            assert r <= 1e-6 * (norm_a + abs(lam)) * np.linalg.norm(phi)
            assert np.min(np.abs(exact - lam)) < 1e-6


def test_complex_states_and_signals_are_refused_not_cast():
    with pytest.raises(ValueError, match="w0: must be real"):
        AF.simulate(6.0, 1.0, w0=np.full(10, 0.01 + 0.01j))
    t = np.linspace(0.0, 10.0, 11)
    with pytest.raises(ValueError, match="sol: must be real"):
        lcorom.lco_amplitude((t, np.sin(t) + 1j))


def test_booleans_are_not_orders_and_huge_orders_are_out_of_range():
    for kw, error, match in (
        ({"order": True}, TypeError, "not a bool .*\\n.*'order'"),
        ({"param_order": False}, TypeError, "not a bool .*\\n.*'param_order'"),
        ({"order": 2**70}, ValueError, "order: must be an integer in"),
    ):
        with pytest.raises(error, match=match):
            lcorom.Rom.build(AF, 6.2851, ["critical"], **kw)


def test_the_examples_run_in_ci_are_a_few_hundred():
    assert 200 <= sum(EXAMPLES.values()) <= 400


@pytest.fixture(autouse=True)
def _quiet_warnings():
    with np.errstate(all="ignore"):
        yield
