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


def test_simulate_in_a_process_forked_after_a_simulation():
    # The parent has used lcorom's worker threads; a forked child has none of them and
    # must build its own. Before, the child's first simulate never returned.
    out = run(
        """
        serial = peak(6.0)
        ctx = multiprocessing.get_context("fork")
        with cf.ProcessPoolExecutor(2, mp_context=ctx) as ex:
            forked = list(ex.map(peak, [6.0, 6.0]))
        print(serial == forked[0] == forked[1])
        """
    )
    assert out.strip() == "True"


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
