"""Residual evaluations of a finite-difference build, spread over an executor.

The build's evaluation points are sent in batches: each task runs the evaluation kernel
``lcorom._core._fd_evaluate`` (residuals at the batch's states, projected onto the left
eigenvectors) on a worker and returns O(m) numbers per point. The driver only collects
them in order, so the result does not depend on where or in which order batches ran.

An executor is anything with ``submit(fn, *args)`` returning a future with ``result()``
and ``done()``: ``concurrent.futures`` pools, ``mpi4py.futures.MPIPoolExecutor``, a Dask
``Client`` or ``client.get_executor()``. The basis and the projection (2·q·n numbers) are
not sent with every batch where that can be avoided: on Dask they (and the model) are the
results of tasks of their own, computed once and fetched by each worker that needs them, so
that Dask can compute them again when the worker that held them dies (scattered data could
not be recovered); a local ``ProcessPoolExecutor`` reads them from one temporary ``.npy``
file that each worker process memory-maps once; other executors (an MPI pool, say) receive
them with each batch.
"""

from __future__ import annotations

import functools
import os
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from . import _core


def _dask_client(executor):
    """The Dask client behind `executor`, if any (for shipping constant data once)."""
    for obj in (executor, getattr(executor, "_client", None)):
        if obj is not None and callable(getattr(obj, "scatter", None)):
            return obj
    return None


class _Progress:
    """Evaluations done / total on stderr (with an ETA), or through a callback."""

    def __init__(self, progress, total, what="FD build"):
        self.total, self.what, self.start = total, what, time.monotonic()
        self.callback = progress if callable(progress) else None
        if progress is None:
            isatty = getattr(sys.stderr, "isatty", lambda: False)
            self.show = bool(isatty()) or "ipykernel" in sys.modules
        else:
            self.show = bool(progress) and self.callback is None

    def __call__(self, done):
        if self.callback is not None:
            self.callback(done, self.total)
        elif self.show:
            elapsed = time.monotonic() - self.start
            eta = elapsed / done * (self.total - done) if done else float("nan")
            end = "\n" if done == self.total else ""
            sys.stderr.write(
                f"\r{self.what}: {done}/{self.total} evaluations, ETA {eta:5.1f} s{end}"
            )
            sys.stderr.flush()


@functools.lru_cache(maxsize=4)
def _constants(path, q):
    """The basis (first q rows) and projection of a build, read once per worker process."""
    data = np.load(path, mmap_mode="r")
    return np.ascontiguousarray(data[:q]), np.ascontiguousarray(data[q:])


def _fd_evaluate_shared(model, path, q, coords, u, wg, offset):
    """`_core._fd_evaluate` with the basis and projection read from the build's file."""
    basis, rows = _constants(path, q)
    return _core._fd_evaluate(model, basis, rows, coords, u, wg, offset)


def _note(exc, text):
    if hasattr(exc, "add_note"):
        exc.add_note(text)


def _same(value):
    return value


def _on_dask(client, values):
    """Futures of `values` held as task results, not scattered data: the scheduler keeps
    each task, so a value lost with its worker is computed again. Fresh keys (pure=False):
    a key repeated from an earlier build could still be being released, and a task
    waiting on a released key never runs."""
    return [client.submit(_same, v, pure=False) for v in values]


def _check_executor(executor):
    if not callable(getattr(executor, "submit", None)):
        raise ValueError(
            "executor: must have a submit(fn, *args) method (a concurrent.futures "
            f"executor or a Dask Client), got {type(executor).__name__}"
        )


def _unpack(part, count, what):
    """The `count` items of a batch's result, which should be a tuple `what`."""
    if not isinstance(part, (tuple, list)) or len(part) != count:
        raise ValueError(f"executor: a batch's result should be {what}, got {type(part).__name__}"
                         f" {_short(part)}")
    return part


def _array(part, shape, what):
    """A batch's result as a float array of `shape`, or ValueError naming the executor."""
    try:
        a = np.asarray(part, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != shape:
        got = "shape " + str(a.shape) if a is not None else type(part).__name__
        raise ValueError(f"executor: a batch's {what} should have shape {shape}, got {got} "
                         f"{_short(part)}")
    return a


def _short(x):
    """A short description of a value for an error message."""
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "..."


def _run(executor, client, task, consts, batches, total, report, what, check):
    """Submits `task(*consts, *batch)` for every batch (its points given by `(start, stop)`
    and its arguments), collects the results in batch order, and on any failure or
    interrupt cancels what is outstanding and re-raises, noting the failing batch.
    `check(result, k)` returns the result of a batch of k points, or raises ValueError
    naming the executor when the executor handed back something else."""
    submit = client.submit if client is not None else executor.submit
    futures, spans = [], []
    failed = None
    try:
        for (start, stop), args in batches:
            spans.append((start, stop))
            if client is not None:
                futures.append(submit(task, *consts, *args, pure=False))
            else:
                futures.append(submit(task, *consts, *args))
        parts = [None] * len(futures)
        waiting = set(range(len(futures)))
        count = 0
        while waiting:
            progressed = False
            for i in sorted(waiting):
                f = futures[i]
                if f.done():
                    failed = i
                    k = spans[i][1] - spans[i][0]
                    parts[i] = check(f.result(), k)  # raises the batch's exception here
                    failed = None
                    waiting.discard(i)
                    progressed = True
                    count += k
            if progressed:
                report(count)
            else:
                time.sleep(0.005)
    except BaseException as exc:
        for f in futures:
            f.cancel()
        if failed is not None:
            s, e = spans[failed]
            _note(exc, f"lcorom: in the batch of residual evaluations {s}..{e - 1}; {what}")
        raise
    return parts


def evaluate(executor, model, basis, rows, coords, u, wg, batch_size, progress=None):
    """Evaluates every point on `executor`; returns (values (N, L), scales (N, L)).

    Raises the first failing batch's exception (with a note naming its evaluations) after
    cancelling the outstanding batches; KeyboardInterrupt cancels them too. No partial
    result is ever returned.
    """
    _check_executor(executor)
    total = len(u)
    client = _dask_client(executor)
    if client is not None:
        consts = _on_dask(client, [model, basis, rows])
    shared = None
    if client is None and isinstance(executor, ProcessPoolExecutor):
        shared = tempfile.mkdtemp(prefix="lcorom-fd-")
        path = os.path.join(shared, "constants.npy")
        np.save(path, np.vstack([basis, rows]))
        task, consts = _fd_evaluate_shared, [model, path, len(basis)]
    elif client is None:
        task, consts = _core._fd_evaluate, [model, basis, rows]
    else:
        task = _core._fd_evaluate
    batches = [
        ((s, min(s + batch_size, total)),
         (coords[s:s + batch_size], u[s:s + batch_size], wg[s:s + batch_size], s))
        for s in range(0, total, batch_size)
    ]
    width = len(rows)

    def check(part, k):
        values, scales = _unpack(part, 2, "(values, scales)")
        return (_array(values, (k, width), "values"), _array(scales, (k, width), "scales"))

    try:
        parts = _run(executor, client, task, consts, batches, total, _Progress(progress, total),
                     "the build was cancelled and no model was assembled", check)
    finally:
        if shared is not None:
            shutil.rmtree(shared, ignore_errors=True)
    values = np.concatenate([p[0] for p in parts], axis=0)
    scales = np.concatenate([p[1] for p in parts], axis=0)
    return values, scales


def residuals(executor, model, w, u, wg, offset, batches=8):
    """The residuals R(w_i, u_i, wg_i) of the k states `w` (k, n) on `executor`, in at most
    `batches` tasks; returns (k, n). `offset` numbers the evaluations in error notes."""
    _check_executor(executor)
    total = len(u)
    size = max(1, -(-total // batches))
    client = _dask_client(executor)
    consts = _on_dask(client, [model]) if client is not None else [model]
    work = [
        ((offset + s, offset + min(s + size, total)),
         (w[s:s + size], u[s:s + size], wg[s:s + size], offset + s))
        for s in range(0, total, size)
    ]
    n = w.shape[1]
    parts = _run(executor, client, _core._residuals, consts, work, total, lambda done: None,
                 "the check was cancelled", lambda part, k: _array(part, (k, n), "residuals"))
    return np.concatenate(parts, axis=0)
