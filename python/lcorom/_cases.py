"""Grids of independent responses (cases), run in parallel: ``simulate_many``."""

from __future__ import annotations

import numpy as np

from . import _core


class CaseResults:
    """The outcome of ``simulate_many``, one entry per case in the order given.

    ``status[i]`` is ``"ok"`` or the failure of case i (divergence, step limit, a failing
    residual, ...); ``peak(name)`` and ``amplitude(name)`` read a state or output;
    ``lco_status[i]`` is the amplitude's "settled", "decayed" or "unsettled" (None when
    not available); ``solutions`` holds the ``Solution`` of each case (None for a failed
    one) when run with ``keep="histories"``, else None.
    """

    def __init__(self, names, status, peak, amplitude, lco_status, solutions):
        self.names = list(names)
        self.status = list(status)
        self._peak = np.asarray(peak, dtype=float).reshape(len(self.status), len(self.names))
        self._amplitude = np.asarray(amplitude, dtype=float).reshape(self._peak.shape)
        self.lco_status = list(lco_status)
        self.solutions = None if solutions is None else list(solutions)

    def _column(self, table, name):
        try:
            j = self.names.index(name)
        except ValueError:
            raise ValueError(
                f"state: the cases measured {self.names}, not `{name}`"
            ) from None
        return table[:, j].copy()

    def peak(self, state):
        """max |y| per case of the state or output `state` over the initial state and every
        integration step (NaN for a failed case)."""
        return self._column(self._peak, state)

    def amplitude(self, state):
        """The LCO amplitude (half peak-to-peak over the last quarter, `lco_amplitude`'s
        reading) per case of the state or output `state`; 0 for a decayed response, NaN for
        a failed case or when too few samples fall in the window."""
        return self._column(self._amplitude, state)

    @property
    def ok(self):
        """Boolean array: which cases reached their end time."""
        return np.array([s == "ok" for s in self.status], dtype=bool)

    def __len__(self):
        return len(self.status)

    def __repr__(self):
        failed = sum(s != "ok" for s in self.status)
        return f"CaseResults(cases={len(self)}, failed={failed}, names={self.names})"

    @classmethod
    def concatenate(cls, parts):
        """The results of consecutive chunks of one grid, as one."""
        parts = list(parts)
        if not parts:
            raise ValueError("parts: nothing to concatenate")
        names = parts[0].names
        sols = None
        if all(p.solutions is not None for p in parts):
            sols = [s for p in parts for s in p.solutions]
        return cls(
            names,
            [s for p in parts for s in p.status],
            np.concatenate([p._peak for p in parts]),
            np.concatenate([p._amplitude for p in parts]),
            [s for p in parts for s in p.lco_status],
            sols,
        )


def _chunk_task(model_or_rom, cases, t_end, t_eval, keep, rtol, atol, dt, max_steps):
    return simulate_many(
        model_or_rom, cases, t_end, t_eval=t_eval, keep=keep, rtol=rtol, atol=atol,
        progress=False, dt=dt, max_steps=max_steps,
    )


def simulate_many(model_or_rom, cases, t_end, *, t_eval=None, keep="summary", rtol=1e-8,
                  atol=1e-10, executor=None, progress=None, chunks=None, dt=0.1,
                  max_steps=None):
    """Responses of `model_or_rom` (a model or a Rom) for every case of `cases`, in parallel.

    A case is a dict with keys among ``u`` (required), ``alpha0``, ``xi0``, ``w0``,
    ``initial`` (the initial state as in ``simulate``), ``gust`` (an lcorom gust) and ``t_end`` (overrides
    the default `t_end`). Cases run in parallel in Rust with the GIL released; a case that
    fails numerically gets its failure as its status instead of failing the batch, while
    invalid input raises ValueError naming the case (``cases[i]``). Per case, the peak of
    every state and output and the LCO amplitude over the last quarter are computed while
    integrating; `keep="histories"` also keeps each ``Solution`` (output at `t_eval`, or
    every step). The amplitude is read from the samples at `t_eval` when given, else from
    samples every `dt` over the window (summary) or every step (histories). `max_steps`
    bounds the steps of each case's run (a case that reaches it gets that failure as its
    status).

    `executor` (anything with ``submit``: concurrent.futures pools, Dask's
    ``client.get_executor()``) receives the grid in `chunks` pieces (default: 4 per worker,
    or 8), each run by ``simulate_many`` on a worker; the model or ROM is pickled with each
    chunk, and with `keep="histories"` each ``Solution`` comes back pickled. Returns a
    ``CaseResults``.
    """
    cases = list(cases)
    if executor is None:
        out = _core._simulate_many(model_or_rom, cases, t_end, t_eval=t_eval, keep=keep,
                                   rtol=rtol, atol=atol, progress=progress, dt=dt,
                                   max_steps=max_steps)
        return CaseResults(*out)
    if not callable(getattr(executor, "submit", None)):
        raise ValueError("executor: must have a submit(fn, *args) method")
    if chunks is None:
        workers = getattr(executor, "_max_workers", None) or 2
        chunks = 4 * workers
    if isinstance(chunks, bool) or not isinstance(chunks, (int, np.integer)) or chunks < 1:
        raise ValueError(f"chunks: must be a positive integer, got {chunks!r}")
    chunks = min(int(chunks), len(cases)) if cases else 1
    bounds = np.linspace(0, len(cases), chunks + 1).round().astype(int)
    futures = [
        executor.submit(_chunk_task, model_or_rom, cases[a:b], t_end, t_eval, keep, rtol, atol,
                        dt, max_steps)
        for a, b in zip(bounds[:-1], bounds[1:])
    ]
    parts = []
    for k, (f, a) in enumerate(zip(futures, bounds[:-1])):
        try:
            parts.append(f.result())
        except ValueError as e:
            msg = str(e)
            # Indices inside a chunk are relative to it: restore the grid's.
            import re
            msg = re.sub(r"cases\[(\d+)\]", lambda m: f"cases[{int(m.group(1)) + a}]", msg)
            raise ValueError(msg) from e
        if progress:
            import sys
            sys.stderr.write(f"\rcases: {k + 1}/{len(futures)} chunks")
            sys.stderr.flush()
    if progress:
        import sys
        sys.stderr.write("\n")
    return CaseResults.concatenate(parts)
