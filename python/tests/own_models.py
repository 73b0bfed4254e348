"""Models written in Python for the tests of `Model.from_function`.

Everything here is module-level (picklable by reference), so process pools and Dask
workers can rebuild the models; the workers import this module by name, which works
because the tests directory is on their `sys.path` (see `conftest.py`).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time

import numpy as np

from reference import N_STATES, STATE_NAMES, RefAerofoil


class RefResidual:
    """The reference aerofoil's R(W; u, W_g) (reference.py, initial state zero), one point."""

    def __init__(self, **params):
        self.params = params
        self.ref = RefAerofoil(**params)

    def __call__(self, w, u, wg):
        return self.ref.residual(w, u, wg)


class RefResidualBatch:
    """The same residual for a batch: W (n, k), u (k,), wg (k,) -> (n, k).

    The structural equations (13)-(14) of reference.py are affine in the accelerations, so
    the 2x2 system is read off by probing with unit accelerations (as RefAerofoil does),
    here for all k points at once, and solved as a stack of 2x2 systems."""

    def __init__(self, **params):
        self.params = params
        self.ref = RefAerofoil(**params)

    def __call__(self, W, u, wg):
        ref = self.ref
        W = np.asarray(W, dtype=float)
        k = W.shape[1]
        zero = np.zeros(N_STATES)
        r0 = ref._eom_defect(W, (0.0, 0.0), u, wg, 0.0, zero)
        m = np.stack(
            [
                ref._eom_defect(W, (1.0, 0.0), u, wg, 0.0, zero) - r0,
                ref._eom_defect(W, (0.0, 1.0), u, wg, 0.0, zero) - r0,
            ],
            axis=1,
        )  # (2, 2, k)
        acc = np.linalg.solve(m.transpose(2, 0, 1), -r0.T[:, :, None])[:, :, 0].T
        dW = np.empty((N_STATES, k))
        dW[0], dW[1] = W[2], W[3]
        dW[2], dW[3] = acc[0], acc[1]
        dW[4] = W[0] - ref.eps1 * W[4]
        dW[5] = W[0] - ref.eps2 * W[5]
        dW[6] = W[1] - ref.eps1 * W[6]
        dW[7] = W[1] - ref.eps2 * W[7]
        dW[8] = wg - ref.eps3 * W[8]
        dW[9] = wg - ref.eps4 * W[9]
        return dW


def reference_model(vectorized=False, **params):
    """The reference aerofoil as an lcorom model (states named as the built-in's)."""
    import lcorom

    f = RefResidualBatch(**params) if vectorized else RefResidual(**params)
    return lcorom.Model.from_function(f, N_STATES, state_names=list(STATE_NAMES), vectorized=vectorized)


# ----------------------------------------------------------------------------- faults
class ModelFailure(Exception):
    """The user's own exception type, raised by a residual."""


class KillOnce:
    """Kills the worker process that first calls it (os._exit), once: the marker file
    records that it happened. Never kills the process that created it."""

    def __init__(self, inner, marker):
        self.inner, self.marker, self.parent = inner, str(marker), os.getpid()

    def __call__(self, w, u, wg):
        if os.getpid() != self.parent and not os.path.exists(self.marker):
            try:
                fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                pass
            else:
                os.close(fd)
                os._exit(1)
        return self.inner(w, u, wg)


class RaiseAfter:
    """Raises ModelFailure on its `after`-th call and later ones; counts its calls (in this
    process)."""

    def __init__(self, inner, after):
        self.inner, self.after, self.calls = inner, after, 0
        self.lock = threading.Lock()

    def __getstate__(self):
        return {"inner": self.inner, "after": self.after, "calls": 0}

    def __setstate__(self, d):
        self.__dict__.update(d)
        self.lock = threading.Lock()

    def __call__(self, w, u, wg):
        with self.lock:
            self.calls += 1
            c = self.calls
        if c >= self.after:
            raise ModelFailure(f"the model failed at call {c}")
        return self.inner(w, u, wg)


@contextlib.contextmanager
def python_sigint():
    """Python's own SIGINT handler (KeyboardInterrupt) for the duration, whatever the
    process started with: a shell starts background jobs with SIGINT ignored, and Python
    then keeps it ignored, so an interrupt sent to the process would be lost."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        # None: the previous handler was not installed from Python and cannot be put back;
        # Python's own then stays.
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


class Interrupt:
    """The inner residual, held at its `after`-th call: that call sends SIGINT to the
    process `pid` (the driver) as Ctrl-C would, unless `pid` is None, and it and every
    later call wait for `release` (up to a minute), which the test sets once lcorom has
    raised. The work therefore cannot finish before the interrupt is handled. Counts its
    calls."""

    def __init__(self, inner, after, release, pid=None):
        self.inner, self.after, self.release, self.pid = inner, after, release, pid
        self.calls = 0
        self.lock = threading.Lock()

    def __call__(self, w, u, wg):
        with self.lock:
            self.calls += 1
            c = self.calls
        if c == self.after and self.pid is not None:
            os.kill(self.pid, signal.SIGINT)
        if c >= self.after:
            self.release.wait(60.0)
        return self.inner(w, u, wg)


class Returns:
    """Returns a fixed bad value (wrong shape, dtype, or non-finite) at every call."""

    def __init__(self, value):
        self.value = value

    def __call__(self, w, u, wg):
        return self.value


class NanAt:
    """The inner residual, with entry `i` replaced by NaN away from the equilibrium."""

    def __init__(self, inner, i):
        self.inner, self.i = inner, i

    def __call__(self, w, u, wg):
        r = np.array(self.inner(w, u, wg), dtype=float)
        if np.any(w != 0.0):
            r[self.i] = np.nan
        return r


class Sleepy:
    """The inner residual after sleeping `seconds`: a stand-in for an expensive model."""

    def __init__(self, inner, seconds):
        self.inner, self.seconds = inner, seconds

    def __call__(self, w, u, wg):
        time.sleep(self.seconds)
        return self.inner(w, u, wg)


# ----------------------------------------------------------------- a non-polynomial model
class TanhSin:
    """A two-state Hopf model with non-polynomial nonlinearities,

        x' = (u - u_c) x - omega y + a (tanh x - x),
        y' = omega x + (u - u_c) y + b (sin y - y),

    whose Taylor series are known: tanh x - x = -x^3/3 + 2x^5/15 - 17x^7/315 + ...,
    sin y - y = -y^3/6 + y^5/120 - ...  Vectorised form when `vectorized`."""

    def __init__(self, a=1.0, b=0.5, omega=1.0, u_c=1.0):
        self.a, self.b, self.omega, self.u_c = a, b, omega, u_c

    def __call__(self, w, u, wg):
        x, y = w[0], w[1]
        mu = u - self.u_c
        return np.array(
            [
                mu * x - self.omega * y + self.a * (np.tanh(x) - x) + wg,
                self.omega * x + mu * y + self.b * (np.sin(y) - y),
            ]
        )

    def jacobian(self, u):
        mu = u - self.u_c
        return np.array([[mu, -self.omega], [self.omega, mu]])

    def taylor(self):
        """{degree k: (c_x, c_y)}: the coefficients of x^k in the first and of y^k in the
        second component of the nonlinear part, for k = 2..5."""
        return {
            2: (0.0, 0.0),
            3: (-self.a / 3.0, -self.b / 6.0),
            4: (0.0, 0.0),
            5: (2.0 * self.a / 15.0, self.b / 120.0),
        }


def tanh_sin_exact_terms(model, phi, psi, e1, e2):
    """Exact reduced coefficients ψᴴ a_β of the monomials x1^i x2^j (i + j = 2..5) of the
    TanhSin nonlinearity on the real basis w = x1 e1 + x2 e2: componentwise, c (w_s)^k with
    w_s = x1 e1_s + x2 e2_s has the coefficient c C(k, i) e1_s^i e2_s^j at x1^i x2^j."""
    out = {}
    for k, coef in model.taylor().items():
        for i in range(k + 1):
            j = k - i
            a = np.array([coef[s] * math.comb(k, i) * e1[s] ** i * e2[s] ** j for s in range(2)])
            out[(i, j)] = complex(np.vdot(psi, a))
    return out
