"""Models written in Python (`Model.from_function`): agreement with the built-in aerofoil,
FD builds on executors (bit-identical), faults during builds, ROM files, and the FD path
on a non-polynomial residual.

The reference model is python/tests/reference.py, an independent numpy transcription of
the aerofoil's equations (13)-(25) that does not use the paper's coefficient tables; the
built-in `lcorom.Aerofoil` is coded from those tables (Appendix 1). Agreement between the
two therefore checks both the Python-model machinery and the equations.
"""

import concurrent.futures as cf
import json
import math
import multiprocessing
import os
import pickle
import subprocess
import sys
import threading
import zipfile

import numpy as np
import pytest

import lcorom
import own_models as om
from reference import N_STATES

SUB = dict(beta3=-3.0, beta5=20.0)
STRUCT2 = -0.0438 + 0.0759j
TESTS = os.path.dirname(os.path.abspath(__file__))
# The small build that the executor tests distribute: two modes (q = 4), K = 3, p = 1:
# 3 ū points × (1 + C(6, 3)·4) + 2 gust points + C(6, 3)·2 for the step check = 285
# evaluations. At the step 0.025 the check passes at once (the quintic terms leak into
# the cubic ones as O(h²): 2.7e-4 of them here, 1.75 % at the default 0.2, where the
# build halves the step three times; `test_a_build_that_halves_its_step_on_an_executor`).
SMALL = dict(order=3, param_order=1, method="fd", batch_size=16, fd=lcorom.FdOptions(step=0.025))
TIMEOUT = 120.0  # seconds: a build that takes longer than this has hung


def spawn_pool(workers=2):
    """A process pool whose workers start fresh (no fork of this threaded process)."""
    return cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))


def within(timeout, fn, *args, **kwargs):
    """fn(*args, **kwargs) run on a daemon thread (which cannot keep the test process alive);
    fails the test if it takes longer than `timeout` (a hang), else returns its result or
    raises its exception."""
    box = {}

    def run():
        try:
            box["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # handed to the caller
            box["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        pytest.fail(f"no result after {timeout} s: the build hung")
    if "error" in box:
        raise box["error"]
    return box["value"]


def same_rom(a, b):
    """Bit-identical reduced models: the same monomials, coefficients and eigenvalues."""
    ta, tb = a.terms, b.terms
    return (
        np.array_equal(a.eigenvalues, b.eigenvalues)
        and len(ta) == len(tb)
        and all(np.array_equal(ea, eb) and np.array_equal(ca, cb) for (ea, ca), (eb, cb) in zip(ta, tb))
    )


def dict_terms(rom):
    return {tuple(int(x) for x in e): c for e, c in rom.terms}


@pytest.fixture(scope="module")
def af():
    return lcorom.Aerofoil(**SUB)


@pytest.fixture(scope="module")
def uf(af):
    return af.flutter_speed()


@pytest.fixture(scope="module")
def pym():
    return om.reference_model(**SUB)


@pytest.fixture(scope="module")
def pyv():
    return om.reference_model(vectorized=True, **SUB)


@pytest.fixture(scope="module")
def modes(af, uf):
    """The critical and second structural modes of the built-in model at flutter."""
    e = af.eigen(uf)
    vals = e.values
    crit = int(np.argmax(np.where(vals.imag > 0, vals.real, -np.inf)))
    struct = int(np.argmin(np.abs(vals - STRUCT2)))
    idx = [crit, struct]
    return vals[idx], e.right[:, idx], e.left[:, idx]


@pytest.fixture(scope="module")
def small_serial(pym, uf, modes):
    return lcorom.Rom.from_modes(pym, uf, *modes, **SMALL)


@pytest.fixture(scope="module")
def dask_client():
    from distributed import Client, LocalCluster

    # Spawned workers get this process's sys.path (multiprocessing passes it on), so
    # they import `own_models` and `reference` from the tests directory like we do.
    cluster = LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    )
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


# --------------------------------------------------------------- the reference aerofoil
def test_scalar_and_vectorized_forms_agree_with_the_builtin_residual(af, pym, pyv):
    rng = np.random.default_rng(1)
    W = rng.normal(scale=0.3, size=(N_STATES, 7))
    u = rng.uniform(3.0, 8.0, size=7)
    wg = rng.normal(scale=0.1, size=7)
    batch = om.RefResidualBatch(**SUB)(W, u, wg)
    for p in range(7):
        scalar = pym.residual(W[:, p], u[p], wg[p])
        # The vectorised function solves the same 2x2 systems as a stack: round-off only.
        np.testing.assert_allclose(pyv.residual(W[:, p], u[p], wg[p]), scalar, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(batch[:, p], scalar, rtol=1e-13, atol=1e-15)
        # Independent transcription vs the coefficient tables of the built-in model.
        np.testing.assert_allclose(af.residual(W[:, p], u[p], wg[p]), scalar, rtol=1e-11, atol=1e-13)
    assert pym.state_names == af.state_names and pym.n == N_STATES and pym.parameter == "u"


def test_python_models_pickle_and_refuse_subclassing(pym):
    back = pickle.loads(pickle.dumps(pym))
    w = np.linspace(-0.1, 0.1, N_STATES)
    np.testing.assert_array_equal(back.residual(w, 5.0, 0.01), pym.residual(w, 5.0, 0.01))
    with pytest.raises(TypeError, match="from_function"):

        class Mine(lcorom.Model):  # noqa: F841
            pass

    # A lambda is not picklable, so neither is a model made from it (pickle's own error).
    with pytest.raises((AttributeError, pickle.PicklingError)):
        pickle.dumps(lcorom.Model.from_function(lambda w, u, wg: -w, 2))


def test_flutter_point_and_eigenpairs_match_the_builtin_model(af, uf, pym, pyv):
    # Expected: the built-in model's analytic Jacobian; the Python model's Jacobian is a
    # central difference of the residual (linear part exact, cubic leaks h² ≈ 1e-12).
    for m in (pym, pyv):
        f = m.flutter()
        assert f.u == pytest.approx(uf, rel=1e-9)
        assert f.frequency == pytest.approx(af.flutter().frequency, rel=1e-9)
    e, ep = af.eigen(uf), pym.eigen(uf)
    np.testing.assert_allclose(ep.values, e.values, rtol=1e-8, atol=1e-10)
    # Eigenvectors are defined up to a factor: compare the spectral projectors φ ψᴴ.
    for j in range(N_STATES):
        P = np.outer(e.right[:, j], e.left[:, j].conj())
        Pp = np.outer(ep.right[:, j], ep.left[:, j].conj())
        np.testing.assert_allclose(Pp, P, atol=1e-6 * np.abs(P).max())


def test_fd_rom_on_the_same_modes_reproduces_the_builtin_fd_rom(af, uf, pym, modes):
    # Same modes, same evaluation points: the two ROMs differ only by the round-off of the
    # two residual implementations, amplified by the stencil weights ~ 1/(h^k h_u^j).
    opts = dict(order=5, param_order=3, method="fd", fd_drop_tolerance=0.0)
    r_b = lcorom.Rom.from_modes(af, uf, *modes, **opts)
    r_p = lcorom.Rom.from_modes(pym, uf, *modes, **opts)
    assert r_p.residual_evals == r_b.residual_evals
    np.testing.assert_array_equal(r_p.eigenvalues, r_b.eigenvalues)
    # Terms that are exactly zero are not stored even with fd_drop_tolerance=0: the
    # built-in residual's even differences cancel exactly, the reference's (a numerical
    # 2x2 solve) to round-off. A missing term counts as zero.
    tb, tp = dict_terms(r_b), dict_terms(r_p)
    assert set(tb) <= set(tp)
    h, hu = 0.2 / 5, 0.003 * uf  # the stencil's smallest state step h/K and the ū step
    for e, cp in tp.items():
        cb = tb.get(e, np.zeros_like(cp))
        k = sum(e)
        for j in range(4):
            # Round-off scale ε ‖R‖ / (h^k h_u^j) with ‖R‖ ≈ 1 (the largest difference
            # measured is 0.06 of it).
            tol = np.finfo(float).eps / (h**k * hu**j)
            np.testing.assert_allclose(cp[j], cb[j], rtol=0, atol=tol)
    assert r_p.provenance["model"].startswith("Model.from_function(")
    assert r_b.provenance["method"] == r_p.provenance["method"] == "fd"


def test_lco_amplitude_of_a_simulation_matches_the_builtin_model():
    # Supercritical aerofoil above flutter: the response grows to a stable LCO (about
    # 11.5° at ū = 6.599, test_full_order.py). Started from a pitch rate only, so that
    # the built-in model's initial-condition forcing (weights ξ(0), α(0)) is zero and both
    # integrate the same ODE.
    af, pym = lcorom.Aerofoil(beta3=3.0), om.reference_model(beta3=3.0)
    u, t_end = 6.599, 1500.0
    w0 = np.zeros(N_STATES)
    w0[3] = 0.02
    t = np.linspace(0.0, t_end, 15001)
    s_b = af.simulate(u, t_end, w0=w0, t_eval=t)
    s_p = pym.simulate(u, t_end, w0=w0, t_eval=t)
    np.testing.assert_allclose(s_p.alpha, s_b.alpha, atol=1e-6)
    a_b, a_p = (lcorom.lco_amplitude(s) for s in (s_b, s_p))
    assert a_b.settled and a_p.settled
    assert a_p.pitch == pytest.approx(a_b.pitch, rel=1e-5)
    assert a_p.plunge == pytest.approx(a_b.plunge, rel=1e-5)
    assert 11.0 < np.degrees(a_b.pitch) < 12.0


# ------------------------------------------------------------------- executors: identical
def test_thread_process_and_dask_builds_are_bit_identical(pym, pyv, uf, modes, small_serial, dask_client):
    # Expected: the serial (in-process, rayon) build. Each evaluation is computed alone
    # and assembled in plan order, so nothing depends on where it ran.
    assert small_serial.residual_evals == 285
    with cf.ThreadPoolExecutor(2) as ex:
        threads = within(TIMEOUT, lcorom.Rom.from_modes, pym, uf, *modes, executor=ex, **SMALL)
    with spawn_pool() as ex:
        procs = within(TIMEOUT, lcorom.Rom.from_modes, pym, uf, *modes, executor=ex, **SMALL)
    dask = within(TIMEOUT, lcorom.Rom.from_modes, pym, uf, *modes, executor=dask_client, **SMALL)
    dask_ex = within(
        TIMEOUT, lcorom.Rom.from_modes, pym, uf, *modes, executor=dask_client.get_executor(), **SMALL
    )
    for rom in (threads, procs, dask, dask_ex):
        assert same_rom(rom, small_serial)
    # The vectorised form, on one worker process and serially, gives the same ROM as itself.
    vs = lcorom.Rom.from_modes(pyv, uf, *modes, **SMALL)
    vd = within(TIMEOUT, lcorom.Rom.from_modes, pyv, uf, *modes, executor=dask_client, **SMALL)
    assert same_rom(vs, vd)


def test_executor_builds_split_into_many_batches_by_default(pym, uf, modes, small_serial):
    # Without batch_size an executor build is cut into ⌈285/64⌉ = 5-point batches (57 of
    # them), so that two workers share an expensive model's work evenly; the size of the
    # batches does not change the result (each evaluation is computed alone).
    opts = {k: v for k, v in SMALL.items() if k != "batch_size"}
    with cf.ThreadPoolExecutor(2) as pool:
        ex = Recording(pool)
        rom = within(TIMEOUT, lcorom.Rom.from_modes, pym, uf, *modes, executor=ex, **opts)
    assert len(ex.futures) == 57
    assert same_rom(rom, small_serial)


def test_a_build_that_halves_its_step_on_an_executor(pym, uf, modes):
    # At the default step 0.2 the step check finds the quintic terms' leak into the cubic
    # ones, d = 1.75 % of them. It falls as h², so the step that meets the tolerance is
    # 0.2·0.8·√(1e-3/d) = 0.038: three halvings, to 0.025 (where d = 2.7e-4). On a process
    # pool as in-process, bit for bit, the evaluations of both passes counted; the terms
    # are those of the build asked for at 0.025.
    opts = dict(SMALL, fd=lcorom.FdOptions())
    serial = lcorom.Rom.from_modes(pym, uf, *modes, **opts)
    with spawn_pool() as ex:
        procs = within(TIMEOUT, lcorom.Rom.from_modes, pym, uf, *modes, executor=ex, **opts)
    assert same_rom(serial, procs)
    assert serial.provenance["fd_step"] == procs.provenance["fd_step"] == 0.025
    assert serial.residual_evals == procs.residual_evals == 2 * 285
    at_last_step = lcorom.Rom.from_modes(pym, uf, *modes, **SMALL)
    assert same_rom(serial, at_last_step)


# ------------------------------------------------------------------------------- faults
def test_dask_worker_killed_during_a_build(pym, uf, modes, small_serial, dask_client, tmp_path):
    # The first residual evaluation on a worker kills it, typically the worker that holds
    # the build's constants (model, basis, projection). They are task results, so Dask
    # computes them again on the surviving worker and reruns the lost batch: the build
    # survives and gives the serial ROM bit for bit (before, the constants were scattered
    # data that the scheduler could not recover: "FutureCancelledError ... already
    # forgotten" in about one build in ten).
    for executor in (dask_client, dask_client.get_executor()):
        marker = tmp_path / f"killed-{type(executor).__name__}"
        killer = lcorom.Model.from_function(om.KillOnce(om.RefResidual(**SUB), marker), N_STATES)
        rom = within(TIMEOUT, lcorom.Rom.from_modes, killer, uf, *modes, executor=executor, **SMALL)
        assert marker.exists()  # a worker really died
        assert same_rom(rom, small_serial)


def test_process_pool_worker_death_is_a_broken_pool(uf, modes, tmp_path):
    marker = tmp_path / "killed"
    killer = lcorom.Model.from_function(om.KillOnce(om.RefResidual(**SUB), marker), N_STATES)
    with spawn_pool() as ex:
        with pytest.raises(cf.process.BrokenProcessPool) as info:
            within(TIMEOUT, lcorom.Rom.from_modes, killer, uf, *modes, executor=ex, **SMALL)
    assert marker.exists()
    assert any("no model was assembled" in n for n in info.value.__notes__)


# Rom.from_modes first checks that W = 0 is the equilibrium (R(0) = 0 exactly: one
# evaluation) and that the two modes are eigenpairs of the model (4 evaluations per
# mode for the right vectors, 4 along two probe states for the left ones), in the
# calling process, before any batch of the build.
CHECK = 1 + 8 + 4


@pytest.mark.parametrize("where", ["serial", "threads", "processes"])
def test_a_raising_residual_raises_the_users_exception(uf, modes, where):
    # A worker process receives a fresh copy of the model with each batch (call count 0),
    # so there the residual fails at its (CHECK + 1)-th call, in its first batch;
    # in-process at the 20th evaluation of the build.
    f = om.RaiseAfter(om.RefResidual(**SUB), after=CHECK + 1 if where == "processes" else CHECK + 20)
    m = lcorom.Model.from_function(f, N_STATES)
    if where == "serial":
        with pytest.raises(om.ModelFailure) as info:
            lcorom.Rom.from_modes(m, uf, *modes, **SMALL)
    else:
        pool = cf.ThreadPoolExecutor(1) if where == "threads" else spawn_pool(1)
        with pool as ex:
            with pytest.raises(om.ModelFailure) as info:
                within(TIMEOUT, lcorom.Rom.from_modes, m, uf, *modes, executor=ex, **SMALL)
    notes = info.value.__notes__
    assert any("residual evaluation" in n for n in notes), notes
    if where != "serial":
        assert any("batch of residual evaluations" in n for n in notes), notes
    if where == "threads":
        # One worker thread: the batches after the failing one were cancelled, not run
        # (285 evaluations in 18 batches; it failed in the second).
        assert f.calls < CHECK + 3 * 16 + 1


def _bad(value, vectorized=False):
    return lcorom.Model.from_function(om.Returns(value), 3, vectorized=vectorized)


@pytest.mark.parametrize(
    "value, match",
    [
        (np.zeros(4), r"residual: returned an array of shape \[4\], expected \[3\]"),
        (np.zeros((3, 1)), r"residual: returned an array of shape \[3, 1\]"),
        (np.zeros(3, dtype=complex), r"residual: returned an array of dtype complex128"),
        (np.array([0.0, "a", None], dtype=object), r"residual: returned an array of dtype object"),
        ("abc", r"residual: returned an array of dtype <U3"),
        (np.array([0.0, np.nan, 0.0]), r"(?i)residual returned nan in entry 1"),
        (np.array([0.0, 0.0, np.inf]), r"(?i)residual returned inf in entry 2"),
    ],
)
def test_bad_residual_values_are_value_errors(value, match):
    m = _bad(value)
    if np.asarray(value).dtype.kind == "f" and np.asarray(value).shape == (3,):
        # Non-finite values are the residual's failure, in `Model.residual` itself as in
        # a build, a Jacobian or an eigen-analysis. (The Jacobian checks its difference
        # quotients: inf − inf is reported as NaN.)
        with pytest.raises(ValueError, match=match):
            m.residual(np.zeros(3), 1.0)
        with pytest.raises(ValueError, match=match.replace("inf", "(inf|nan)")):
            m.jacobian(1.0)
    else:
        with pytest.raises(ValueError, match=match):
            within(30, m.residual, np.zeros(3), 1.0)
    # A build on given modes reaches the FD evaluations directly (no Jacobian first).
    phi = np.array([[1.0], [-1.0j], [0.0]]) / np.sqrt(2.0)  # ψᴴφ = 1, ψᴴφ̄ = 0 with ψ = φ
    with pytest.raises(ValueError, match=match):
        within(30, lcorom.Rom.from_modes, m, 1.0, [1.0j], phi, phi, method="fd", order=3, param_order=0)


def test_bad_values_of_a_vectorized_residual_are_value_errors():
    with pytest.raises(ValueError, match=r"residual: returned an array of shape \[3\], expected \[3, 1\]"):
        _bad(np.zeros(3), vectorized=True).residual(np.zeros(3), 1.0)
    m = lcorom.Model.from_function(om.NanAt(om.TanhSin(), 1), 2)
    with pytest.raises(ValueError, match=r"(?i)residual.*nan in entry 1"):
        within(30, lcorom.Rom.build, m, 1.0, "critical", method="fd")


class Recording:
    """An executor that remembers the futures it handed out."""

    def __init__(self, inner):
        self.inner, self.futures = inner, []

    def submit(self, fn, *args, **kwargs):
        f = self.inner.submit(fn, *args, **kwargs)
        self.futures.append(f)
        return f


def test_keyboard_interrupt_from_a_worker_cancels_the_build(uf, modes):
    # A residual on a worker thread sends SIGINT to this process, as Ctrl-C would, and is
    # held until lcorom has raised, so the build cannot finish first.
    release = threading.Event()
    f = om.Interrupt(om.RefResidual(**SUB), after=CHECK + 20, release=release, pid=os.getpid())
    m = lcorom.Model.from_function(f, N_STATES)
    with om.python_sigint(), cf.ThreadPoolExecutor(1) as pool:
        ex = Recording(pool)
        try:
            with pytest.raises(KeyboardInterrupt):
                lcorom.Rom.from_modes(m, uf, *modes, executor=ex, **SMALL)
        finally:
            release.set()
    assert len(ex.futures) == 18
    # The batch of call 20 (the second) was running; the 16 queued after it never ran.
    assert sum(fu.cancelled() for fu in ex.futures) == 16
    assert f.calls == CHECK + 32


def test_keyboard_interrupt_from_progress_cancels_the_build(uf, modes):
    # The third batch is held until lcorom has raised, so the build is still running when
    # the callback raises after the second.
    release = threading.Event()
    m = lcorom.Model.from_function(om.Interrupt(om.RefResidual(**SUB), CHECK + 33, release), N_STATES)

    def progress(done, total):
        assert total == 285
        if done >= 32:
            raise KeyboardInterrupt

    with cf.ThreadPoolExecutor(1) as pool:
        ex = Recording(pool)
        try:
            with pytest.raises(KeyboardInterrupt):
                lcorom.Rom.from_modes(m, uf, *modes, executor=ex, progress=progress, **SMALL)
        finally:
            release.set()
    assert all(fu.done() for fu in ex.futures)
    # 18 batches: two done, the third held, the 15 after it never run.
    assert sum(fu.cancelled() for fu in ex.futures) == 15


# ---------------------------------------------------------------------------- ROM files
@pytest.fixture(scope="module")
def saved(small_serial, tmp_path_factory):
    path = tmp_path_factory.mktemp("roms") / "rom.npz"
    small_serial.save(path)
    return path


def test_save_and_load_round_trip_is_bit_identical(small_serial, saved, uf, tmp_path):
    back = lcorom.Rom.load(saved)
    assert same_rom(back, small_serial)
    assert back.provenance == small_serial.provenance
    # Below flutter: the cubic ROM of the subcritical model has no quintic terms to bound
    # its cycles above it.
    args = (0.98 * uf, 300.0)
    kw = dict(alpha0=0.05, t_eval=np.linspace(0.0, 300.0, 301))
    expect = small_serial.simulate(*args, **kw)
    np.testing.assert_array_equal(back.simulate(*args, **kw).y, expect.y)
    # In a fresh interpreter, without the full-order model.
    out = tmp_path / "y.npy"
    code = (
        "import sys, numpy as np, lcorom\n"
        "rom = lcorom.Rom.load(sys.argv[1])\n"
        f"s = rom.simulate({args[0]!r}, {args[1]!r}, alpha0=0.05, t_eval=np.linspace(0.0, 300.0, 301))\n"
        "np.save(sys.argv[2], s.y)\n"
    )
    subprocess.run([sys.executable, "-c", code, str(saved), str(out)], check=True, timeout=60)
    np.testing.assert_array_equal(np.load(out), expect.y)


def test_saved_file_is_an_npz_with_json_metadata(small_serial, saved):
    with np.load(saved) as z:
        meta = json.loads(str(z["metadata"]))
        assert meta["format"] == "lcorom-rom" and meta["format_version"] == 1
        assert meta["u0"] == small_serial.u0 and meta["order"] == 3
        np.testing.assert_array_equal(z["eigenvalues"], small_serial.eigenvalues)
        np.testing.assert_array_equal(z["right"].T, small_serial.phi)


def _arrays(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _meta(arrays, **changes):
    d = json.loads(str(arrays["metadata"]))
    d.update(changes)
    return dict(arrays, metadata=np.array(json.dumps(d)))


def _damaged(saved):
    """(name, writer) pairs, each writing a damaged or foreign file to a path."""
    good = _arrays(saved)
    raw = saved.read_bytes()

    def save(arrays):
        return lambda p: np.savez(p, **arrays)

    def drop(name):
        return save({k: v for k, v in good.items() if k != name})

    def change(name, fn):
        return save(dict(good, **{name: fn(good[name])}))

    def nan_coefficient(c):
        c = c.copy()
        c.flat[3] = complex(np.nan, 0.0)
        return c

    def flip_byte(p):
        # A byte of the coefficient data flipped: the zip's CRC-32 no longer matches.
        with zipfile.ZipFile(saved) as z:
            info = z.getinfo("coefficients.npy")
        b = bytearray(raw)
        b[info.header_offset + 30 + len(info.filename) + info.extra.__len__() + 200] ^= 0xFF
        p.write_bytes(bytes(b))

    return [
        ("truncated", lambda p: p.write_bytes(raw[: len(raw) // 2])),
        ("empty", lambda p: p.write_bytes(b"")),
        ("random bytes", lambda p: p.write_bytes(np.random.default_rng(0).bytes(4096))),
        ("foreign npz", lambda p: np.savez(p, a=np.arange(3), b=np.eye(2))),
        ("flipped byte", flip_byte),
        ("format name", save(_meta(good, format="other-rom"))),
        ("newer version", save(_meta(good, format_version=99))),
        ("metadata not JSON", save(dict(good, metadata=np.array("{not json")))),
        ("missing coefficients", drop("coefficients")),
        ("missing left", drop("left")),
        ("coefficients float64", change("coefficients", lambda c: c.real.copy())),
        ("eigenvalues wrong shape", change("eigenvalues", lambda e: np.append(e, 0.1j))),
        ("monomials wrong shape", change("monomials", lambda m: m[:, :3].copy())),
        ("non-finite coefficient", change("coefficients", nan_coefficient)),
        ("left scaled wrongly", change("left", lambda l: 1.5 * l)),
    ]


def test_damaged_and_foreign_files_are_value_errors_naming_the_file(saved, tmp_path):
    # Control: re-writing the same arrays with numpy gives a file that loads.
    ok = tmp_path / "same.npz"
    np.savez(ok, **_arrays(saved))
    lcorom.Rom.load(ok)
    cases = _damaged(saved)
    assert len(cases) >= 10
    for i, (name, write) in enumerate(cases):
        p = tmp_path / f"bad{i}.npz"
        write(p)
        with pytest.raises(ValueError) as info:
            lcorom.Rom.load(p)
        assert str(p) in str(info.value), (name, str(info.value))
    with pytest.raises(FileNotFoundError, match="nowhere.npz"):
        lcorom.Rom.load(tmp_path / "nowhere.npz")


# ------------------------------------------------------------------- modes given by hand
def test_from_modes_checks_its_modes(pym, uf, modes):
    lam, right, left = modes
    cases = [
        ((lam, right, 1.01 * left), "left"),  # ψᴴφ = 1.01, not 1
        ((lam, right, left[:, ::-1]), "left"),  # ψ paired with the wrong φ
        ((lam, right, left.conj()), "left"),  # ψ̄ᴴφ̄ ≠ 0 pattern broken
        ((lam.conj(), right, left), "eigenvalues"),  # Im λ < 0
        ((lam, right[:5], left), "right"),  # (5, 2), not (10, 2)
        ((lam, right, left[:, :1]), "left"),  # one left vector for two modes
        ((lam[:1], right, left), "right"),  # two vectors for one eigenvalue
        ((np.array([np.nan + 1j, lam[1]]), right, left), "eigenvalues"),
    ]
    for args, name in cases:
        with pytest.raises(ValueError, match=rf"^{name}: "):
            lcorom.Rom.from_modes(pym, uf, *args, method="fd", order=3, param_order=0)


# ------------------------------------------------- FD on a non-polynomial residual (tanh)
def tanh_rom(model, h, order=5, fd_error=False):
    """The stencil's own result at step `h`: the step check off."""
    fd = lcorom.FdOptions(step=h, error=fd_error, drop_tolerance=0.0, step_tolerance=math.inf)
    return lcorom.Rom.build(model, 1.0, "critical", order=order, param_order=1, method="fd", fd=fd)


def tanh_errors(model, rom):
    """max |FD − exact| over the θ⁰ coefficients of each state order k (Re and Im parts),
    the exact ones from the closed-form Taylor series projected on the ROM's own modes."""
    phi, psi = rom.phi[:, 0], rom.psi[:, 0]
    # The ROM's real basis (rom.rs `real_basis`): e1 = Re φ/‖Re φ‖∞, e2 = Im φ/‖Im φ‖∞.
    e1, e2 = phi.real / np.abs(phi.real).max(), phi.imag / np.abs(phi.imag).max()
    exact = om.tanh_sin_exact_terms(model, phi, psi, e1, e2)
    err = {}
    for e, c in rom.terms:
        k = int(e.sum())
        if k < 2:
            continue
        d = c[0, 0] - exact[(int(e[0]), int(e[1]))]
        err[k] = max(err.get(k, 0.0), abs(d.real), abs(d.imag))
    return err


def test_fd_coefficients_of_a_non_polynomial_residual_converge_at_second_order():
    tm = om.TanhSin()
    model = lcorom.Model.from_function(tm, 2, jacobian=tm.jacobian)
    hs = [0.1, 0.05, 0.025, 0.0125]
    # K = 5 (half-width L = 3): exact for degree ≤ 6, so the x⁷ terms leak into the
    # quintic coefficients as O(h²) and into the cubic ones as O(h⁴). (Measured ratios per
    # halving: 3.78, 3.94, 3.99 and 15.2, 15.8, 15.9; pre-asymptotic above h = 0.1.)
    e5 = [tanh_errors(tm, tanh_rom(model, h)) for h in hs]
    for a, b in zip(e5, e5[1:]):
        assert 3.6 < a[5] / b[5] < 4.4, (a, b)  # 2²
        assert 14.0 < a[3] / b[3] < 17.0, (a, b)  # 2⁴
    # K = 3 (L = 2): the quintic terms leak into the cubic ones as O(h²).
    e3 = [tanh_errors(tm, tanh_rom(model, h, order=3)) for h in hs]
    for a, b in zip(e3, e3[1:]):
        assert 3.6 < a[3] / b[3] < 4.4, (a, b)
    # Odd residual: the even orders vanish exactly (the ± differences cancel bit for bit).
    assert all(set(e) == {3, 5} for e in e5)
    # The default step h = 0.2 (sized for the aerofoil's states) is coarse for this unit-
    # scale tanh: unchecked, cubic terms within 5e-3 (2 % of the largest, 0.236), quintic
    # within 3e-2 (30 % of the largest, 0.094). The step check (tolerance 1e-3 of each
    # term) sees it and builds again at 0.0125: cubic within 1e-7, quintic within 2e-4
    # (O(h²) from the measured 3e-2 at 0.2: 3e-2/256 ≈ 1.2e-4).
    unchecked = tanh_errors(tm, tanh_rom(model, 0.2))
    assert 4e-3 < unchecked[3] < 6e-3 and 2.5e-2 < unchecked[5] < 3.5e-2, unchecked
    rom = lcorom.Rom.build(model, 1.0, "critical", order=5, param_order=1, method="fd")
    assert rom.provenance["fd_step"] == 0.0125 and rom.provenance["fd_step_tolerance"] == 1e-3
    checked = tanh_errors(tm, rom)
    assert checked[3] < 1e-6 and checked[5] < 2e-4, checked


def soft_spring(w, u, wg=0.0):
    """x'' + x + 3x³/(1 + 10x²) = (u − x²)x': Hopf at u = 0, a stiffness whose Taylor series
    converges only for |x| < 1/√10 ≈ 0.32 (inside the default stencil's reach 3·0.2)."""
    x, y = w
    return np.array([y, -x - 3 * x**3 / (1 + 10 * x**2) + (u - x**2) * y])


def test_the_step_check_finds_a_step_beyond_the_nonlinearity_s_range():
    # Reference: the full model's own normal form (l₁ = −1/4 from the −x²x' damping; the
    # conservative stiffness does not enter l₁). Unchecked, the default step gives the
    # ROM's l₁ the wrong sign; checked (the default), the build halves its step until the
    # terms agree and l₁ is right to 1e-6.
    m = lcorom.Model.from_function(soft_spring, 2, state_names=["x", "y"], positive=False)
    exact = lcorom.hopf_normal_form(m, 0.0).l1
    assert exact == pytest.approx(-0.25, rel=1e-6)
    off = lcorom.FdOptions(step_tolerance=math.inf)
    unchecked = lcorom.Rom.build(m, 0.0, "critical", order=5, param_order=1, fd=off)
    assert lcorom.hopf_normal_form(unchecked, 0.0).l1 > 0.0
    rom = lcorom.Rom.build(m, 0.0, "critical", order=5, param_order=1, method="fd")
    assert rom.provenance["fd_step"] < 0.01
    assert lcorom.hopf_normal_form(rom, 0.0).l1 == pytest.approx(exact, rel=1e-6)
    # The Taylor forms check their step the same way.
    basis = np.eye(2)
    forms = lcorom.taylor_forms(m, 0.0, basis, order=5, param_order=0, method="fd")
    assert forms.fd_step < 0.01
    # The cubic coefficient of x in ẏ is −3 (of 3x³/(1 + 10x²) = 3x³ − 30x⁵ + …).
    idx = [tuple(int(v) for v in i) for i in forms.indices(3)]
    assert forms.coef(0, 3)[idx.index((0, 0, 0)), 1] == pytest.approx(-3.0, rel=1e-6)
    # A stiffness that is not smooth at the equilibrium (x|x|, C¹ only) has no Taylor
    # polynomial: its terms scale with the step, and after eight halvings the build is
    # refused, naming the step.
    def kink(w, u, wg=0.0):
        x, y = w
        return np.array([y, -x - x * abs(x) + (u - x**2) * y])

    k = lcorom.Model.from_function(kink, 2, positive=False)
    with pytest.raises(ValueError, match="fd_step: the order-.*after 8 halvings"):
        lcorom.Rom.build(k, 0.0, "critical", order=3, param_order=1, method="fd")
    # The same refusal from the Taylor forms and from the mode ranking, in Python's names.
    with pytest.raises(ValueError, match="fd_step: the order-") as info:
        lcorom.taylor_forms(k, 0.0, np.eye(2), order=3, param_order=1, method="fd")
    assert "::" not in str(info.value)
    ranked = lcorom.rank_modes(k, 0.0, u=0.05, order=3, param_order=1)
    assert ranked[0].failure.startswith("fd_step: the order-"), ranked[0].failure
    assert all("::" not in (r.failure or "") for r in ranked)
    # With the check off the forms are those of the step asked for.
    off = lcorom.taylor_forms(k, 0.0, np.eye(2), order=3, param_order=1, method="fd",
                              fd_step_tolerance=math.inf)
    assert off.fd_step == 0.2


def test_a_large_state_that_the_modes_project_out_does_not_hide_terms_as_round_off():
    # x'' + x + x³/3 = (u − x²)x' with an output-like state z' = −z + D x, D = 1e4: z
    # dominates the critical mode and the residual's largest entries, but the left
    # eigenvector has no z component. Round-off levels taken from ‖R‖∞ ‖ψ‖₁ (before)
    # made the cubic terms look like noise at K = 4, 5, which dropped a real one and
    # halved l₁; per projected value, ε |ψ| |R|, they are kept. Reference: with
    # q = (1, i, D/(1 + i))/‖·‖₂ the −x²x' damping gives l₁ = −(1/4)·2/(2 + D²/2).
    D = 1e4

    def f(w, u, wg=0.0):
        x, v, z = w
        return np.array([v, -x - x**3 / 3 + (u - x**2) * v, -z + D * x])

    m = lcorom.Model.from_function(f, 3, state_names=["x", "v", "z"], positive=False)
    exact = -0.5 / (2 + D * D / 2)
    for order in (3, 4, 5):
        rom = lcorom.Rom.build(m, 0.0, "critical", order=order, param_order=1, method="fd")
        assert lcorom.hopf_normal_form(rom, 0.0).l1 == pytest.approx(exact, rel=1e-3), order


def test_fd_error_estimate_bounds_the_actual_error():
    tm = om.TanhSin()
    model = lcorom.Model.from_function(tm, 2, jacobian=tm.jacobian)
    for h, order in [(0.2, 5), (0.1, 5), (0.05, 5), (0.2, 3), (0.05, 3)]:
        rom = tanh_rom(model, h, order=order, fd_error=True)
        est = rom.fd_error  # (p+1, K+1): max |a(h) − a(2h)| per block
        assert est.shape == (2, order + 1)
        err = tanh_errors(tm, rom)
        for k in err:
            # |a(h) − a(2h)| ≈ 3 × the error at h for O(h²) truncation, 15× for O(h⁴).
            assert err[k] <= est[0, k] <= 20 * err[k], (h, order, k, err[k], est[0, k])


# ------------------------------------------------------------------------------ example
def test_own_model_example_runs(tmp_path):
    # examples/own_model.py --quick: flutter point, K = 3 build on a process pool, save,
    # branch in a fresh process, PNG. Its full-order LCO at the last ū (printed by the
    # example from a direct simulation) is the expected value for the ROM's.
    script = os.path.join(TESTS, "..", "..", "examples", "own_model.py")
    out = subprocess.run(
        [sys.executable, script, "--quick", "--out", str(tmp_path)],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout
    png = tmp_path / "own_model_branch.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = out.splitlines()
    full = next(line for line in lines if line.startswith("full-order model"))
    last = [line for line in lines if line.strip().startswith("ū =")][-1]

    def pitch(line):
        return float(line.split("LCO pitch ")[1].split("°")[0])

    assert full.split("ū = ")[1][:6] == last.split("ū = ")[1][:6]  # the same ū
    assert pitch(last) == pytest.approx(pitch(full), rel=0.06)  # K = 3, p = 1: a few %
    assert "(settled)" in last and "(settled)" in full


def test_process_pool_batches_do_not_carry_the_basis(pym, uf, modes, small_serial):
    # A local process pool reads the basis and projection from one temporary file per build
    # (memory-mapped once per worker); the batches carry only their points. Expected: the
    # serial build, bit for bit, with no (·, n) array among any batch's arguments and the
    # temporary file removed afterwards.
    submitted = []

    class Recording(cf.ProcessPoolExecutor):
        def submit(self, fn, *args, **kwargs):
            submitted.append(args)
            return super().submit(fn, *args, **kwargs)

    with Recording(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        rom = within(TIMEOUT, lcorom.Rom.from_modes, pym, uf, *modes, executor=ex, **SMALL)
    for a, b in zip(rom.terms, small_serial.terms):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert len(submitted) > 1
    n = pym.n
    for args in submitted:
        assert not any(isinstance(x, np.ndarray) and x.ndim == 2 and x.shape[1] == n for x in args)
        path = next(x for x in args if isinstance(x, str))
        assert not os.path.exists(path)


def test_fd_settings_as_one_value_build_the_same_rom():
    # fd=FdOptions(...) is the same build as the flat fd_* keywords (terms bit for bit);
    # both at once are refused, naming fd, and bad settings name the field.
    af = lcorom.Aerofoil(beta3=3.0)
    u0 = af.flutter_speed()
    flat = lcorom.Rom.build(af, u0, ["critical"], order=3, param_order=1, method="fd",
                            fd_step=0.02, fd_error=True)
    one = lcorom.Rom.build(af, u0, ["critical"], order=3, param_order=1, method="fd",
                           fd=lcorom.FdOptions(step=0.02, error=True))
    for (xa, ca), (xb, cb) in zip(flat.terms, one.terms):
        assert np.array_equal(xa, xb) and np.array_equal(ca, cb)
    assert one.residual_evals == flat.residual_evals
    e = af.eigen(u0)
    k = int(np.argmax(np.where(e.values.imag > 0, e.values.real, -np.inf)))
    modes = (e.values[[k]], e.right[:, [k]], e.left[:, [k]])
    by_modes = lcorom.Rom.from_modes(af, u0, *modes, order=3, param_order=1, method="fd",
                                     fd=lcorom.FdOptions(step=0.02, error=True))
    for (xa, ca), (xb, cb) in zip(by_modes.terms, one.terms):
        assert np.array_equal(xa, xb) and np.allclose(ca, cb, rtol=1e-12, atol=1e-14)
    # method="auto" builds the aerofoil's analytic forms: settings it would ignore are
    # refused, naming method.
    for kw in (dict(fd_step=0.02), dict(fd=lcorom.FdOptions(step_tolerance=1e-4))):
        with pytest.raises(ValueError, match="method: \"auto\" builds this model's analytic"):
            lcorom.Rom.build(af, u0, ["critical"], order=3, param_order=1, **kw)
    with pytest.raises(ValueError, match="fd: give the settings either"):
        lcorom.Rom.build(af, u0, ["critical"], method="fd", fd_step=0.02,
                         fd=lcorom.FdOptions(step=0.02))
    with pytest.raises(ValueError, match="step: must be positive"):
        lcorom.FdOptions(step=-1.0)
    assert repr(lcorom.FdOptions(error=True)) == (
        "FdOptions(step=None, param_step=None, error=True, drop_tolerance=None, step_tolerance=None)")
    assert repr(lcorom.FdOptions(step_tolerance=math.inf)).endswith("step_tolerance=math.inf)")
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="step_tolerance: must be positive"):
            lcorom.FdOptions(step_tolerance=bad)
