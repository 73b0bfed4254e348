//! Python event functions of `simulate(events=...)`: g(t, w) of the full-order state, with
//! scipy's `solve_ivp` attributes `terminal` (default False) and `direction` (> 0 rising,
//! < 0 falling, 0 either; default 0).

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rom_core::integrate::ode::{Direction, Event, EventHit};
use std::sync::Mutex;

/// The event functions of one run and the first exception one of them raised.
pub struct PyEvents {
    funcs: Vec<(Py<PyAny>, Direction, bool)>,
    error: Mutex<Option<PyErr>>,
}

/// The located zeros in scipy's layout: `t_events` and `y_events`, one array per event.
pub type Found = (Py<PyAny>, Py<PyAny>);

/// A boxed event function, as the run's events borrow it.
type Boxed<'a> = Box<dyn Fn(f64, &[f64]) -> f64 + Sync + 'a>;

impl PyEvents {
    /// `events`: a callable or a sequence of callables; `None` for none.
    fn parse(events: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Self>> {
        let Some(ev) = events else { return Ok(None) };
        let list: Vec<Bound<'_, PyAny>> = if ev.is_callable() {
            vec![ev.clone()]
        } else {
            ev.try_iter()
                .and_then(|it| it.collect::<PyResult<Vec<_>>>())
                .map_err(|_| {
                    PyValueError::new_err("events: must be a callable or a sequence of callables")
                })?
        };
        let mut funcs = Vec::with_capacity(list.len());
        for (i, f) in list.into_iter().enumerate() {
            if !f.is_callable() {
                return Err(PyValueError::new_err(format!(
                    "events[{i}]: must be callable, g(t, w) -> float"
                )));
            }
            let terminal = match f.getattr("terminal") {
                Ok(v) => v.is_truthy()?,
                Err(_) => false,
            };
            let direction = match f.getattr("direction") {
                Ok(v) => {
                    let d: f64 = v.extract().map_err(|_| {
                        PyValueError::new_err(format!("events[{i}].direction: must be a number"))
                    })?;
                    if d.is_nan() {
                        return Err(PyValueError::new_err(format!(
                            "events[{i}].direction: must be a number, got nan"
                        )));
                    }
                    if d > 0.0 {
                        Direction::Rising
                    } else if d < 0.0 {
                        Direction::Falling
                    } else {
                        Direction::Either
                    }
                }
                Err(_) => Direction::Either,
            };
            funcs.push((f.unbind(), direction, terminal));
        }
        Ok(Some(PyEvents {
            funcs,
            error: Mutex::new(None),
        }))
    }

    /// The functions as the run calls them (with the GIL taken for each call). An exception,
    /// or a value that is not a finite number, is kept and the function reads NaN, which
    /// ends the run (an event's value must be finite); [`PyEvents::run`] raises it in place
    /// of the run's error.
    fn boxed(&self) -> Vec<Boxed<'_>> {
        (0..self.funcs.len())
            .map(|i| Box::new(move |t: f64, w: &[f64]| self.call(i, t, w)) as Boxed<'_>)
            .collect()
    }

    fn call(&self, i: usize, t: f64, w: &[f64]) -> f64 {
        if self.error.lock().map_or(true, |e| e.is_some()) {
            return f64::NAN;
        }
        let result = Python::attach(|py| -> PyResult<f64> {
            let value = self.funcs[i]
                .0
                .call1(py, (t, PyArray1::from_slice(py, w)))?;
            let g: f64 = value.extract(py).map_err(|_| {
                PyValueError::new_err(format!("events[{i}]: must return a float, at t = {t}"))
            })?;
            if g.is_finite() {
                Ok(g)
            } else {
                Err(PyValueError::new_err(format!(
                    "events[{i}]: returned {g} at t = {t}; it must be finite"
                )))
            }
        });
        result.unwrap_or_else(|e| {
            if let Ok(mut slot) = self.error.lock() {
                slot.get_or_insert(e);
            }
            f64::NAN
        })
    }

    /// The run's events from the boxed functions.
    fn events<'a>(&self, boxed: &'a [Boxed<'a>]) -> Vec<Event<'a>> {
        boxed
            .iter()
            .zip(&self.funcs)
            .map(|(g, &(_, direction, terminal))| Event {
                g: &**g,
                direction,
                terminal,
            })
            .collect()
    }

    /// Runs `run` with the events of `events` (none for `None`) and returns its result
    /// with the located zeros (`hits` reads them from the result); an exception an event
    /// function raised comes first, then the run's own error.
    pub fn run<T>(
        py: Python<'_>,
        events: Option<&Bound<'_, PyAny>>,
        n: usize,
        run: impl FnOnce(&[Event<'_>]) -> PyResult<T>,
        hits: impl Fn(&T) -> &[EventHit],
    ) -> PyResult<(T, Option<Found>)> {
        let Some(events) = Self::parse(events)? else {
            return Ok((run(&[])?, None));
        };
        let boxed = events.boxed();
        let result = run(&events.events(&boxed));
        let found = events.finish(py, result.as_ref().map_or(&[][..], &hits), n)?;
        Ok((result?, Some(found)))
    }

    /// After the run: the exception an event function raised, or the located zeros as
    /// scipy gives them, per event `t_events[i]` (k,) and `y_events[i]` (k, n).
    fn finish(&self, py: Python<'_>, hits: &[EventHit], n: usize) -> PyResult<Found> {
        if let Some(e) = self.error.lock().ok().and_then(|mut e| e.take()) {
            return Err(e);
        }
        let (mut ts, mut ys) = (Vec::new(), Vec::new());
        for i in 0..self.funcs.len() {
            let mine: Vec<&EventHit> = hits.iter().filter(|h| h.event == i).collect();
            let t: Vec<f64> = mine.iter().map(|h| h.t).collect();
            let y: Vec<f64> = mine.iter().flat_map(|h| h.y.iter().copied()).collect();
            ts.push(PyArray1::from_vec(py, t).into_any());
            ys.push(
                PyArray1::from_vec(py, y)
                    .reshape([mine.len(), n])?
                    .into_any(),
            );
        }
        Ok((
            pyo3::types::PyList::new(py, ts)?.into_any().unbind(),
            pyo3::types::PyList::new(py, ys)?.into_any().unbind(),
        ))
    }
}
