"""lcorom in forked processes and in several threads at once.

Each scenario runs in a fresh interpreter under a timeout, so that a hang fails the test
instead of stopping the suite. The references are the same calls made serially in the
parent."""

import subprocess
import sys
import textwrap

TIMEOUT = 120

PRELUDE = textwrap.dedent(
    """
    import concurrent.futures as cf, multiprocessing, threading, sys
    import numpy as np
    import lcorom

    af = lcorom.Aerofoil(beta3=3.0)

    def peak(u):
        sol = af.simulate(u, 200.0, alpha0=0.05, t_eval=np.linspace(0.0, 200.0, 201))
        return float(np.max(np.abs(sol.alpha)))
    """
)


def run(code):
    """Runs `code` after PRELUDE in a fresh interpreter; returns its stdout."""
    p = subprocess.run([sys.executable, "-c", PRELUDE + textwrap.dedent(code)],
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_simulate_in_a_process_forked_after_simulations():
    # An RK45 run works on the calling thread, polled by lcorom's ticker thread; a BDF run
    # works on lcorom's worker threads. After the parent has used both, a forked child has
    # neither thread and must start its own of each. (Before the pool was per process,
    # the child's first simulate never returned.)
    out = run(
        """
        def both(u):
            bdf = af.simulate(u, 50.0, alpha0=0.05, method="BDF", t_eval=[50.0])
            return peak(u), float(bdf.alpha[-1])

        serial = both(6.0)
        ctx = multiprocessing.get_context("fork")
        with cf.ProcessPoolExecutor(2, mp_context=ctx) as ex:
            forked = list(ex.map(both, [6.0, 6.0]))
        print(serial == forked[0] == forked[1])
        """
    )
    assert out.strip() == "True"


def test_a_run_on_the_callers_thread_starts_no_threads_but_the_ticker():
    # Runs on the calling thread must keep their work there: nothing may start rayon's
    # global pool, whose threads a forked child would not have. After one run on the pool
    # (its workers started), RK45 runs of every built-in kind of model and of Python models
    # (one with a mass matrix, solved by sparse LU) add exactly one thread: the ticker.
    out = run(
        """
        import os
        threads = lambda: len(os.listdir("/proc/self/task"))
        af.simulate(6.0, 1.0, alpha0=0.05, method="BDF")
        before = threads()
        te = np.linspace(0.0, 20.0, 201)
        af.simulate(6.0, 20.0, alpha0=0.05, t_eval=te, progress=lambda d, t: None)
        af.simulate(6.0, 20.0, alpha0=0.05, progress=lambda d, t: None)
        rom = lcorom.Rom.build(af, af.flutter_speed())
        rom.simulate(6.0, 20.0, alpha0=0.05, t_eval=te)
        wing = lcorom.Wing(n_elements=4)
        wing.simulate(100.0, 1e-3, w0=np.full(wing.n, 1e-6), t_eval=[0.0, 1e-3])
        e = np.diag([2.0, 1.0])
        m = lcorom.Model.from_function(lambda w, u, wg: np.array([w[1], -w[0]]), 2, mass=e)
        m.simulate(1.0, 20.0, w0=[1.0, 0.0], t_eval=te)
        print(threads() - before)
        """
    )
    assert out.strip() == "1"


def test_simulate_many_on_a_fork_pool_after_a_serial_run():
    out = run(
        """
        cases = [{"u": u, "alpha0": 0.05} for u in (5.0, 6.0, 7.0)]
        serial = lcorom.simulate_many(af, cases, 100.0)
        ctx = multiprocessing.get_context("fork")
        with cf.ProcessPoolExecutor(2, mp_context=ctx) as ex:
            pooled = lcorom.simulate_many(af, cases, 100.0, executor=ex)
        print(np.array_equal(serial.peak("alpha"), pooled.peak("alpha")), pooled.status)
        """
    )
    assert out.split()[0] == "True", out


def test_threads_mixing_python_and_built_in_models_do_not_deadlock():
    # One thread runs analyses of a Python model (its residual needs the GIL on lcorom's
    # worker threads), others FD builds and simulations of a built-in model; each thread's
    # results must equal the serial ones.
    out = run(
        """
        def hopf(w, u, wg):
            x, y = w
            r2 = x * x + y * y
            return np.array([(u - 1.0) * x - y - r2 * x, x + (u - 1.0) * y - r2 * y])

        py = lcorom.Model.from_function(hopf, 2, positive=False, u_range=(0.5, 1.5))
        uf = af.flutter_speed()

        def python_work():
            return (py.flutter().u, float(lcorom.Rom.build(py, 1.0, ["critical"], order=3,
                                          param_order=1, method="fd").eigenvalues[0].imag))

        def builtin_work():
            rom = lcorom.Rom.build(af, uf, ["critical"], order=3, param_order=1, method="fd")
            return (float(rom.eigenvalues[0].imag), peak(6.0))

        want = {"py": python_work(), "builtin": builtin_work()}
        results, errors = [], []

        def worker(kind, f):
            try:
                for _ in range(3):
                    results.append((kind, f()))
            except BaseException as e:
                errors.append(repr(e))

        threads = [threading.Thread(target=worker, args=a, daemon=True) for a in
                   [("py", python_work), ("builtin", builtin_work),
                    ("py", python_work), ("builtin", builtin_work)]]
        for t in threads:
            t.start()
        for t in threads:
            t.join(90)
        alive = sum(t.is_alive() for t in threads)
        print(alive, len(errors), all(r == want[k] for k, r in results), len(results))
        sys.stdout.flush()
        import os
        os._exit(0)
        """
    )
    alive, errors, same, count = out.split()
    assert (alive, errors, same, count) == ("0", "0", "True", "12"), out


def test_an_lcorom_call_inside_a_residual_of_a_case_grid_does_not_deadlock():
    # Every worker of the pool runs a case whose residual simulates another model. The
    # inner call runs on the worker that made it; before, it was handed to the pool, whose
    # workers were all waiting in such calls, and the grid never returned. The inner run
    # does not change the outer one: the grid equals the one with a plain residual.
    out = run(
        """
        def decay(w, u, wg):
            return -u * w

        def simulating(w, u, wg):
            af.simulate(6.0, 1.0, alpha0=0.01)
            return decay(w, u, wg)

        cases = [{"u": 1.0 + 0.1 * i, "w0": [0.1, 0.2]} for i in range(4)]
        plain, nested = (lcorom.simulate_many(lcorom.Model.from_function(f, 2), cases, 0.5)
                         for f in (decay, simulating))
        print(nested.status == ["ok"] * 4, np.array_equal(plain.peak("w0"), nested.peak("w0")))
        """
    )
    assert out.split() == ["True", "True"], out


def test_an_executor_that_returns_something_else_is_an_error_naming_it():
    # A future whose result is None used to be taken for one not yet collected, and the
    # build polled it forever; a result of the wrong shape failed in numpy's concatenate.
    out = run(
        """
        m = lcorom.Model.from_function(lambda w, u, wg: np.array(
            [(u - 1) * w[0] - w[1] - w[0] ** 3, w[0] + (u - 1) * w[1]]), 2)

        class Done:
            def __init__(self, r): self.r = r
            def done(self): return True
            def result(self, timeout=None): return self.r
            def cancel(self): return False

        class Returning:
            def __init__(self, r): self.r = r
            def submit(self, fn, *args): return Done(self.r)

        for r in (None, 3.0, (np.zeros((1, 2)), np.zeros(1))):
            try:
                lcorom.Rom.build(m, 1.0, "critical", method="fd", executor=Returning(r))
            except ValueError as e:
                print(str(e).startswith("executor: "), "batch of residual evaluations" in
                      " ".join(getattr(e, "__notes__", [])))
        """
    )
    assert out.split() == ["True"] * 6, out
