"""Every bad input gets a ValueError naming the argument; numerical failure is an
IntegrationError; long runs can be interrupted."""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lcorom

NAN, INF = float("nan"), float("inf")
AF = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
U_L = 6.285092


def rom():
    return lcorom.Rom.build(AF, U_L, ["critical", -0.0438 + 0.0759j])


CASES = [
    # (callable, argument name expected in the message)
    (lambda: lcorom.Aerofoil(mu=0.0), "mu"),
    (lambda: lcorom.Aerofoil(mu=NAN), "mu"),
    (lambda: lcorom.Aerofoil(r_alpha=-0.5), "r_alpha"),
    (lambda: lcorom.Aerofoil(omega_bar=0.0), "omega_bar"),
    (lambda: lcorom.Aerofoil(beta3=INF), "beta3"),
    (lambda: lcorom.Aerofoil(beta5=NAN), "beta5"),
    (lambda: lcorom.Aerofoil(x_alpha=NAN), "x_alpha"),
    (lambda: lcorom.Aerofoil(x_alpha=5.0), "x_alpha"),  # mass matrix not positive definite
    (lambda: lcorom.Aerofoil(zeta_alpha=-1.0), "zeta_alpha"),
    (lambda: AF.simulate(0.0, 10.0, alpha0=0.1), "u"),
    (lambda: AF.simulate(-6.0, 10.0, alpha0=0.1), "u"),
    (lambda: AF.simulate(6.0, -1.0, alpha0=0.1), "t_end"),
    (lambda: AF.simulate(6.0, NAN, alpha0=0.1), "t_end"),
    (lambda: AF.simulate(6.0, 10.0, alpha0=NAN), "alpha0"),
    (lambda: AF.simulate(6.0, 10.0, xi0=INF), "xi0"),
    (lambda: AF.simulate(6.0, 10.0, w0=np.zeros(3)), "w0"),
    (lambda: AF.simulate(6.0, 10.0, w0=np.full(10, NAN)), "w0"),
    (lambda: AF.simulate(6.0, 10.0, w0=np.zeros((10, 2))), "w0"),
    (lambda: AF.simulate(6.0, 10.0, alpha0=0.1, rtol=0.0), "rtol"),
    (lambda: AF.simulate(6.0, 10.0, alpha0=0.1, atol=-1e-9), "atol"),
    (lambda: AF.simulate(6.0, 10.0, alpha0=0.1, t_eval=[0.0, 5.0, 2.0]), "t_eval"),
    (lambda: AF.simulate(6.0, 10.0, alpha0=0.1, t_eval=[-1.0, 5.0]), "t_eval"),
    (lambda: AF.simulate(6.0, 10.0, alpha0=0.1, t_eval=[5.0, 11.0]), "t_eval"),
    (lambda: AF.simulate(6.0, 10.0, alpha0=0.1, max_step=-1.0), "max_step"),
    (lambda: AF.residual(np.zeros(9), 6.0), "w"),
    (lambda: AF.jacobian(0.0), "u"),
    (lambda: lcorom.OneMinusCosine(0.1, 0.0, 10.0), "length"),
    (lambda: lcorom.OneMinusCosine(0.1, -20.0, 10.0), "length"),
    (lambda: lcorom.OneMinusCosine(NAN, 20.0, 10.0), "w0"),
    (lambda: lcorom.OneMinusCosine(0.1, 20.0, INF), "t0"),
    (lambda: lcorom.SharpEdgedGust(INF, 0.0), "w0"),
    (lambda: lcorom.TabulatedGust([0.0, 1.0], [0.0]), "w"),
    (lambda: lcorom.TabulatedGust([1.0, 0.0], [0.0, 1.0]), "t"),
    (lambda: lcorom.Rom.build(AF, U_L, "critical", order=0), "order"),
    (lambda: lcorom.Rom.build(AF, U_L, "critical", order=6), "order"),
    (lambda: lcorom.Rom.build(AF, U_L, "critical", param_order=4), "param_order"),
    (lambda: lcorom.Rom.build(AF, U_L, "critical", param_order=-1), "param_order"),
    (lambda: lcorom.Rom.build(AF, U_L, []), "modes"),
    (lambda: lcorom.Rom.build(AF, U_L, ["critical", "critical"]), "modes"),
    (lambda: lcorom.Rom.build(AF, U_L, ["slowest"]), "modes"),
    (lambda: lcorom.Rom.build(AF, U_L, [3.0 + 1.0j]), "modes"),
    (lambda: lcorom.Rom.build(AF, U_L, [NAN]), "modes"),
    (lambda: lcorom.Rom.build(AF, 0.0, "critical"), "u0"),
    (lambda: lcorom.Rom.build(AF, U_L, "critical", method="symbolic"), "method"),
    (lambda: rom().simulate(0.0, 10.0, alpha0=0.1), "u"),
    (lambda: rom().simulate(6.0, 10.0, w0=np.zeros(4)), "w0"),
    (lambda: rom().reconstruct(np.zeros(3)), "z"),
    (lambda: rom().project(np.zeros(11)), "w"),
    (lambda: lcorom.stable_branch(AF, [6.0], alpha0=0.1, t_end=0.0), "t_end"),
    (lambda: lcorom.stable_branch(AF, [6.0], alpha0=0.1, rtol=-1.0), "rtol"),
    (lambda: lcorom.critical_alpha0(AF, 6.0, tol=0.0), "tol"),
    (lambda: AF.flutter(u_min=5.0, u_max=4.0), "u_max"),
    # Sizes that used to abort, hang, overflow or leak a conversion error.
    (lambda: rom().check(AF, 6.4, samples=5000), "samples"),  # cost grows as samples²
    (lambda: rom().check(AF, 6.4, samples=-1), "samples"),
    (lambda: lcorom.continue_orbits(lcorom.HopfNormalForm(), 0.5, 1.5, samples=2**40),
     "samples"),
    (lambda: lcorom.continue_orbits(lcorom.HopfNormalForm(), 0.5, 1.5, max_points=-1),
     "max_points"),
    (lambda: lcorom.continue_orbits(lcorom.HopfNormalForm(), 0.5, 1.5, max_iter=-1),
     "max_iter"),
    (lambda: lcorom.Model.from_function(lambda w, u, wg: -w, 2**63), "n"),
    (lambda: lcorom.taylor_forms(AF, U_L, np.ones((10, 200))), "basis"),  # 2.9e9 monomials
    (lambda: AF.trace_eigenvalues([6.0, 6.1], k=-1), "k"),
    # An amplitude read from too few samples (0, or aliased to a false period) is refused.
    (lambda: lcorom.stable_branch(lcorom.Aerofoil(beta3=3.0), [6.6], alpha0=0.05,
                                  t_end=3000.0, dt=1e9), "dt"),
    (lambda: lcorom.stable_branch(lcorom.Aerofoil(beta3=3.0), [6.6], alpha0=0.05,
                                  t_end=3000.0, dt=50.0), "dt"),
    (lambda: lcorom.lco_amplitude((np.arange(0.0, 3000.0, 25.0),
                                   np.sin(np.arange(0.0, 3000.0, 25.0) * 2 * np.pi / 75.0))),
     "t"),
    # Settings that would fail every trial set are the caller's, not the sets'.
    (lambda: lcorom.rank_modes(AF, U_L, order=0), "order"),
    (lambda: lcorom.rank_modes(AF, U_L, state="bogus"), "state"),
    (lambda: lcorom.Rom.build(lcorom.Model.from_function(
        lambda w, u, wg: np.array([(u - 1) * w[0] - w[1] - w[0] ** 3, w[0] + (u - 1) * w[1]]),
        2), 1.0, "auto", n_modes=5), "n_modes"),
    (lambda: lcorom.simulate_many(AF, [{"u": 6.0}], 10.0, executor=_Serial(), chunks=NAN),
     "chunks"),
    (lambda: lcorom.Model.from_function(lambda w, u, wg: -w, 2, gust_input=[1.0]), "gust_input"),
    (lambda: lcorom.Model.from_function(lambda w, u, wg: -w, 2, gust_input=[NAN, 1.0]),
     "gust_input"),
    (lambda: lcorom.flutter_boundary(lcorom.Aerofoil(), "pitch_damping", (0.0, 1.0)), "p"),
    (lambda: lcorom.OneMinusCosine(0.1, 20.0, 10.0)(NAN), "t"),
    (lambda: AF.simulate(6.0, 10.0, alpha0=0.1, events=_event(direction=NAN)), "direction"),
]


class _Serial:
    """An executor that runs each task at once, in this process."""

    def submit(self, fn, *args):
        from concurrent.futures import Future
        f = Future()
        f.set_result(fn(*args))
        return f


def _event(**attributes):
    def g(t, w):
        return w[1]
    for k, v in attributes.items():
        setattr(g, k, v)
    return g


@pytest.mark.parametrize("call, name", CASES, ids=[f"{i}-{n}" for i, (_, n) in enumerate(CASES)])
def test_invalid_input_raises_value_error_naming_the_argument(call, name):
    with pytest.raises(ValueError) as info:
        call()
    assert name in str(info.value), str(info.value)


@pytest.mark.parametrize("make", [lambda: lcorom.Aerofoil(beta3=-3.0), None])
def test_divergence_raises_integration_error_quickly(make):
    """Cubic softening without quintic hardening above flutter diverges (paper Sect. 4.2,
    Fig. 9): the full-order model and a ROM report it within seconds."""
    af = lcorom.Aerofoil(beta3=-3.0)
    model = af if make is not None else lcorom.Rom.build(af, U_L, ["critical", -0.0438 + 0.0759j])
    start = time.perf_counter()
    with pytest.raises(lcorom.IntegrationError) as info:
        model.simulate(1.1 * U_L, 1e5, alpha0=np.radians(5.0))
    assert time.perf_counter() - start < 5.0
    assert "diverged" in str(info.value) and "t = " in str(info.value)


@pytest.mark.parametrize("method", ["RK45", "BDF"])
@pytest.mark.parametrize("alpha0", [1e30, 1e200])
def test_a_start_beyond_the_divergence_guard_is_an_integration_error(alpha0, method):
    """A start above the guard (1e4) fails as a diverged run at t = 0, also where the
    quintic spring's terms would overflow to inf − inf = NaN at the first evaluation
    (α⁵ of 1e200), which was reported as the residual's failure."""
    af = lcorom.Aerofoil(beta3=3.0, beta5=20.0)
    with pytest.raises(lcorom.IntegrationError, match="diverged") as info:
        af.simulate(6.6, 10.0, alpha0=alpha0, method=method)
    assert "t = 0" in str(info.value)


@pytest.mark.parametrize(
    "call",
    [
        "af.simulate(6.599, 1e8, alpha0=0.1, t_eval=[])",
        "lcorom.stable_branch(af, [6.6, 6.7, 6.8, 6.9], alpha0=0.1, t_end=1e8, dt=1e4)",
    ],
)
def test_keyboard_interrupt_stops_a_long_run(call):
    """SIGINT during a long simulate or sweep (GIL released) raises KeyboardInterrupt
    promptly."""
    # A shell may start background jobs with SIGINT ignored, and Python then keeps it
    # ignored; install the interactive handler explicitly.
    code = (
        "import signal\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "import lcorom, time, sys\n"
        "af = lcorom.Aerofoil(beta3=3.0)\n"
        "try:\n"
        "    print('ready', flush=True)\n"
        f"    {call}\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    # Early enough to land inside the call: its 2·10⁶-step limit takes about 0.5 s here.
    time.sleep(0.1)
    start = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=20)
    assert "interrupted" in out
    assert time.perf_counter() - start < 5.0


def test_importing_lcorom_loads_numpys_api_before_any_call():
    """numpy's C API and rust-numpy's borrow-checking capsule are loaded once per process,
    at their first use; a Ctrl-C pending at that moment (a signal during the first long
    call, before it returns its first array) made the load fail as a PanicException. After
    the import alone, before any call, the capsule is there (numpy sets no such attribute
    of its own)."""
    code = (
        "import numpy\n"
        "import lcorom\n"
        "print(hasattr(numpy._core.multiarray, '_RUST_NUMPY_BORROW_CHECKING_API'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True"


@pytest.mark.parametrize(
    "call",
    ["m.flutter()", "lcorom.hopf_normal_form(m)", "m.trace_eigenvalues(np.linspace(0.5, 2.0, 400))"],
)
def test_keyboard_interrupt_stops_a_flutter_search_at_the_next_evaluation(call):
    """SIGINT during an eigenvalue analysis of a slow Python model (2 ms a residual) ends it
    at the model's next evaluation. Uninterrupted, the flutter search takes 1276
    evaluations (about 2.6 s; the normal form begins with it, the trace takes more); the
    signal comes 0.3 s in, so an analysis that finished first would report at least that
    many."""
    code = (
        "import signal\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "import time, numpy as np, lcorom\n"
        "calls = [0]\n"
        "def r(w, u, wg):\n"
        "    calls[0] += 1\n"
        "    time.sleep(0.002)\n"
        "    a, b, x, y = w\n"
        "    return np.array([(u - 1) * a - b, a + (u - 1) * b, -0.1 * x - y, x - 0.1 * y])\n"
        "m = lcorom.Model.from_function(r, 4, positive=False, u_range=(0.5, 2.0))\n"
        "try:\n"
        "    print('ready', flush=True)\n"
        f"    {call}\n"
        "    print('finished', calls[0], flush=True)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', calls[0], flush=True)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.3)
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    word, calls = out.split()
    assert word == "interrupted"
    assert int(calls) < 638


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(
    omega_bar=st.floats(0.05, 2.0),
    mu=st.floats(5.0, 500.0),
    a_h=st.floats(-0.8, 0.8),
    x_alpha=st.floats(-0.3, 0.3),
    r_alpha=st.floats(0.35, 1.0),
    zeta_xi=st.floats(0.0, 0.2),
    zeta_alpha=st.floats(0.0, 0.2),
    pitch_damping=st.sampled_from(["derived", "as-printed"]),
    u=st.floats(0.5, 15.0),
)
def test_random_aerofoils_have_the_reference_jacobian_and_a_sorted_spectrum(
    omega_bar, mu, a_h, x_alpha, r_alpha, zeta_xi, zeta_alpha, pitch_damping, u
):
    # Expected: central differences of the independent transcription of Eqs. (13)-(25)
    # (reference.py), which solves the 2x2 structural system at every call.
    from reference import RefAerofoil

    kw = dict(omega_bar=omega_bar, mu=mu, a_h=a_h, x_alpha=x_alpha, r_alpha=r_alpha,
              zeta_xi=zeta_xi, zeta_alpha=zeta_alpha, pitch_damping=pitch_damping)
    af = lcorom.Aerofoil(**kw)
    a = af.jacobian(u)
    assert np.all(np.isfinite(a))
    ref = RefAerofoil(**kw).jacobian_fd(u)
    np.testing.assert_allclose(a, ref, rtol=1e-6, atol=1e-8 * (1.0 + np.abs(ref).max()))
    v = af.eigen(u).values
    assert np.all(np.isfinite(v)) and np.all(np.diff(v.real) <= 0)


@settings(max_examples=40, deadline=None)
@given(
    field=st.sampled_from(["omega_bar", "mu", "r_alpha"]),
    value=st.one_of(st.floats(max_value=0.0), st.just(NAN), st.just(INF)),
)
def test_random_invalid_parameters_raise_value_error(field, value):
    with pytest.raises(ValueError, match=field):
        lcorom.Aerofoil(**{field: value})


@settings(max_examples=25, deadline=None)
@given(w=st.lists(st.floats(-10, 10), min_size=10, max_size=10), u=st.floats(3.0, 9.0))
def test_project_then_reconstruct_with_all_modes_is_the_identity(w, u):
    values = AF.eigen(u).values
    modes = [complex(x) for x in values if x.imag >= 0]
    r = lcorom.Rom.build(AF, u, modes, order=1, param_order=0)
    w = np.array(w)
    np.testing.assert_allclose(r.reconstruct(r.project(w)), w, atol=1e-9 * (1 + np.abs(w).max()))


def test_no_flutter_crossing_in_the_range_is_an_error():
    # Below ~6.29 every eigenvalue of the paper's aerofoil is damped: no crossing in [1, 5].
    with pytest.raises(RuntimeError, match="no flutter point"):
        AF.flutter(u_min=1.0, u_max=5.0)


def test_eigen_overlap_is_the_scale_free_cosine_of_each_pair():
    # overlap_k = |psi_k^H phi_k| / (|psi_k| |phi_k|) does not depend on the scaling, so it
    # can be recomputed from the scaled vectors; far from zero for the aerofoil's simple
    # eigenvalues, and 1 for a normal matrix (the Hopf form, psi = phi).
    e = AF.eigen(5.0)
    r, l = e.right, e.left
    cos = np.abs(np.sum(l.conj() * r, axis=0)) / (np.linalg.norm(l, axis=0) * np.linalg.norm(r, axis=0))
    np.testing.assert_allclose(e.overlap, cos, rtol=1e-10)
    assert np.all(e.overlap > 1e-3)
    np.testing.assert_allclose(lcorom.HopfNormalForm().eigen(1.2).overlap, 1.0, rtol=1e-12)


def _decay(w, u, wg):
    return -np.asarray(w, dtype=float)


@pytest.mark.parametrize("names, message", [(["a", "a"], "appears more than once"),
                                            (["", "b"], "entry 0 is empty")])
def test_state_names_must_be_distinct_and_non_empty(names, message):
    with pytest.raises(ValueError, match=f"state_names: .*{message}"):
        lcorom.Model.from_function(_decay, 2, state_names=names)


def test_an_integer_residual_is_refused_where_a_matrix_may_be_integer():
    # An integer residual cannot change under the steps lcorom differences with (its FD
    # Jacobian would be zero); an integer Jacobian is a matrix like any other.
    m = lcorom.Model.from_function(lambda w, u, wg: np.array([1, 2]) * 0, 2)
    with pytest.raises(ValueError, match="residual: .*int64.*floating-point"):
        m.eigen(1.0)
    with pytest.raises(ValueError, match="residual: .*bool"):
        lcorom.Model.from_function(lambda w, u, wg: np.zeros(2, dtype=bool), 2).eigen(1.0)
    rot = lcorom.Model.from_function(lambda w, u, wg: np.array([w[1], -w[0]]), 2,
                                     jacobian=lambda u: np.array([[0, 1], [-1, 0]]))
    np.testing.assert_allclose(np.sort(rot.eigen(1.0).values.imag), [-1.0, 1.0], atol=1e-14)


def test_a_users_exception_in_a_run_says_when_it_was_raised():
    def residual(w, u, wg):
        if abs(w[0]) < 0.5:  # reached at t = ln 2 from w = 1 under ẇ = −w
            raise KeyError("the table ends")
        return -np.asarray(w)

    m = lcorom.Model.from_function(residual, 1)
    with pytest.raises(KeyError, match="the table ends") as info:
        m.simulate(1.0, 2.0, w0=[1.0])
    (note,) = [n for n in info.value.__notes__ if "at t =" in n]
    t = float(note.rsplit("=", 1)[1])
    assert 0.5 < t < 0.75  # the step that crossed ln 2 ≈ 0.693


@pytest.mark.parametrize("exc", [KeyboardInterrupt, SystemExit])
def test_an_interrupt_or_exit_from_the_residual_ends_a_batch_of_cases(exc):
    # The residual of the second case raises on the state w[0] = 2 that only that case
    # starts from. An Exception there is that case's status and the others run; a
    # KeyboardInterrupt or SystemExit (not Exceptions) must reach the caller instead.
    def residual(w, u, wg, err):
        if w[0] == 2.0:
            raise err("stop")
        return -np.asarray(w)

    cases = [dict(u=1.0, w0=[1.0]), dict(u=1.0, w0=[2.0]), dict(u=1.0, w0=[3.0])]
    soft = lcorom.Model.from_function(lambda w, u, wg: residual(w, u, wg, LookupError), 1)
    res = lcorom.simulate_many(soft, cases, 1.0)
    assert res.status[0] == res.status[2] == "ok" and "stop" in res.status[1]
    hard = lcorom.Model.from_function(lambda w, u, wg: residual(w, u, wg, exc), 1)
    with pytest.raises(exc):
        lcorom.simulate_many(hard, cases, 1.0)


@pytest.mark.parametrize("make, name", [
    (lambda: lcorom.Aerofoil().eigen(1e-300), "u"),
    (lambda: lcorom.Aerofoil().simulate(1e-300, 1.0, alpha0=0.1), "u"),
    (lambda: lcorom.Aerofoil(mu=1e-300), "mu"),
])
def test_vanishing_speeds_and_mass_ratios_are_refused_naming_them(make, name):
    # ū enters as 1/ū² and μ as 1/μ: below about 1e-154 they overflow, which used to
    # surface as a NaN residual or as a non-positive-definite mass matrix blamed on x_alpha.
    with pytest.raises(ValueError, match=f"^{name}: "):
        make()


def test_a_model_of_any_size_is_declared_without_allocating_for_its_states():
    # Nothing of size n is made before the model is used: the default names w0 … w{n−1}
    # are generated when asked for (a 10¹²-state model used to abort the interpreter).
    m = lcorom.Model.from_function(_decay, 10**12)  # 10¹² names would abort the process
    assert m.n == 10**12
    small = lcorom.Model.from_function(_decay, 3)
    assert small.state_names == ["w0", "w1", "w2"]
    # The defaults still clash with an output of the same name, and only they do.
    with pytest.raises(ValueError, match="`w1` is already a state name"):
        lcorom.Model.from_function(_decay, 3, outputs={"w1": [0.0, 1.0, 0.0]})
    ok = lcorom.Model.from_function(_decay, 3, outputs={"w3": [1.0, 0.0, 0.0], "w01": [0, 0, 1]})
    assert ok.outputs == ["w3", "w01"]


def test_sizes_beyond_the_address_space_are_memory_errors_not_aborts():
    # Each asks for more than a 64-bit address space holds (2^47 bytes), so the allocation
    # fails whatever the operating system's overcommit policy; before, each aborted the
    # interpreter ("memory allocation of ... bytes failed") or panicked.
    huge = lcorom.Model.from_function(_decay, 2**44)
    for call in (
        lambda: huge.state_names,                         # 2^44 default names
        lambda: huge.simulate(1.0, 1.0),
        lambda: lcorom.Rom.build(huge, 1.0, "critical"),  # two states of 2^44 values
        lambda: lcorom.stable_branch(AF, [6.0], alpha0=0.05, t_end=1e15, max_steps=10),
        lambda: lcorom.simulate_many(AF, [{"u": 6.0, "alpha0": 0.05, "t_end": 1e19}], 100.0),
    ):
        with pytest.raises(MemoryError):
            call()


def test_a_rom_too_far_from_its_model_for_the_estimate_is_told_and_ranked_last():
    # x, y: a Hopf pair whose cubic term -x s comes from the slow state s (ṡ = -s/2 + x²);
    # the critical pair alone misses it. With -0.3x³ too the critical ROM has a limit cycle
    # of amplitude 0.667 against the model's 0.2825 (solve_ivp): a first-order correction
    # took the amplitude below zero (−177 %), and corrected towards the model's orbit its
    # defect grows, so the check refuses.
    # Without -0.3x³ the critical ROM is linear (no limit cycle): rank_modes ranks it last,
    # with its failure, and the set with the slow mode first (exact: error ~1e-12).
    def model(cubic):
        def f(w, u, wg):
            x, y, s = w
            return np.array([(u - 1) * x - y - x * s - cubic * x**3, x + (u - 1) * y,
                             -0.5 * s + x * x])
        return lcorom.Model.from_function(f, 3, state_names=["x", "y", "s"],
                                          u_range=(0.5, 2.0))

    m = model(0.3)
    with pytest.raises(RuntimeError, match="too far from the full one.*does not settle"):
        lcorom.Rom.build(m, 1.0, "critical").check(m, 1.05, state="x")
    ranked = lcorom.rank_modes(model(0.0), 1.0, u=[1.05], state="x")
    assert len(ranked[0].modes) == 2 and ranked[0].failure is None
    assert abs(ranked[0].amplitude_error) < 1e-8
    assert len(ranked[-1].modes) == 1 and "diverged" in ranked[-1].failure


def test_histories_come_back_from_worker_processes_as_the_serial_ones():
    # A Solution pickles (its arrays, names, counters and events): before, a process pool
    # computed every case and then failed to send the histories back.
    import pickle
    from concurrent.futures import ProcessPoolExecutor
    cases = [{"u": u, "alpha0": 0.05} for u in (6.0, 6.2)]
    serial = lcorom.simulate_many(AF, cases, 50.0, keep="histories")
    with ProcessPoolExecutor(2) as ex:
        pooled = lcorom.simulate_many(AF, cases, 50.0, executor=ex, keep="histories")
    for a, b in zip(serial.solutions, pooled.solutions):
        np.testing.assert_array_equal(a.t, b.t)
        np.testing.assert_array_equal(a.y, b.y)
        assert a.state_names == b.state_names and a.stats == b.stats
    sol = rom().simulate(6.0, 100.0, alpha0=0.05, events=_event())
    back = pickle.loads(pickle.dumps(sol))
    np.testing.assert_array_equal(back.z, sol.z)
    np.testing.assert_array_equal(back.t_events[0], sol.t_events[0])
    np.testing.assert_array_equal(back.y_events[0], sol.y_events[0])
