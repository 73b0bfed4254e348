//! Gust profiles W_g(τ) (fraction of the free-stream speed versus nondimensional time).

use crate::error::{finite, positive, Error, Result};

/// A vertical gust velocity profile W_g(τ).
#[derive(Debug, Clone, PartialEq)]
pub enum Gust {
    /// The 1-cosine gust of Eq. (34): W_g = ½ W₀ (1 − cos(2π (τ − τ₀)/L_g)) for
    /// τ₀ ≤ τ ≤ τ₀ + L_g, zero elsewhere.
    OneMinusCosine { w0: f64, length: f64, t0: f64 },
    /// A sharp-edged gust: W_g = W₀ for τ ≥ τ₀, zero before.
    SharpEdged { w0: f64, t0: f64 },
    /// Samples (tᵢ, W_g,ᵢ) joined linearly; held at the end values outside the samples
    /// (as `numpy.interp`).
    Tabulated { t: Vec<f64>, w: Vec<f64> },
}

impl Gust {
    /// The 1-cosine gust of Eq. (34) with intensity `w0`, wavelength `length` and start `t0`.
    pub fn one_minus_cosine(w0: f64, length: f64, t0: f64) -> Result<Self> {
        Ok(Gust::OneMinusCosine {
            w0: finite("w0", w0)?,
            length: positive("length", length)?,
            t0: finite("t0", t0)?,
        })
    }

    /// A sharp-edged gust of intensity `w0` starting at `t0`.
    pub fn sharp_edged(w0: f64, t0: f64) -> Result<Self> {
        Ok(Gust::SharpEdged {
            w0: finite("w0", w0)?,
            t0: finite("t0", t0)?,
        })
    }

    /// A tabulated gust; `t` must be strictly increasing and both arrays finite and of equal,
    /// non-zero length.
    pub fn tabulated(t: Vec<f64>, w: Vec<f64>) -> Result<Self> {
        if t.is_empty() {
            return Err(Error::invalid("t", "must hold at least one sample"));
        }
        if t.len() != w.len() {
            return Err(Error::invalid(
                "w",
                format!("must have the length of t ({}), got {}", t.len(), w.len()),
            ));
        }
        for (name, v) in [("t", &t), ("w", &w)] {
            crate::error::finite_vector(name, v, v.len())?;
        }
        if t.windows(2).any(|p| p[1] <= p[0]) {
            return Err(Error::invalid("t", "must be strictly increasing"));
        }
        Ok(Gust::Tabulated { t, w })
    }

    /// W_g(τ). A profile built from the variants directly rather than through the checked
    /// constructors still evaluates without panicking: a 1-cosine gust of non-positive
    /// length is zero everywhere, and a table uses its first min(len t, len w) samples
    /// (an empty table is no gust).
    pub fn value(&self, tau: f64) -> f64 {
        match self {
            Gust::OneMinusCosine { w0, length, t0 } => {
                let s = tau - t0;
                if *length > 0.0 && (0.0..=*length).contains(&s) {
                    0.5 * w0 * (1.0 - (2.0 * std::f64::consts::PI * s / length).cos())
                } else {
                    0.0
                }
            }
            Gust::SharpEdged { w0, t0 } => {
                if tau >= *t0 {
                    *w0
                } else {
                    0.0
                }
            }
            Gust::Tabulated { t, w } => {
                let n = t.len().min(w.len());
                if n == 0 {
                    return 0.0;
                }
                let t = &t[..n];
                if tau <= t[0] {
                    return w[0];
                }
                if tau >= t[n - 1] {
                    return w[n - 1];
                }
                // n ≥ 2 here; the clamp keeps an unsorted table (unchecked) in bounds.
                let i = t.partition_point(|&x| x <= tau).clamp(1, n - 1) - 1;
                let f = (tau - t[i]) / (t[i + 1] - t[i]);
                w[i] + f * (w[i + 1] - w[i])
            }
        }
    }

    /// Times where W_g or its derivatives jump: integration steps end exactly there.
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            Gust::OneMinusCosine { length, t0, .. } => vec![*t0, t0 + length],
            Gust::SharpEdged { t0, .. } => vec![*t0],
            Gust::Tabulated { t, .. } => t.clone(),
        }
    }
}

impl crate::model::Input for Gust {
    fn value(&self, tau: f64) -> f64 {
        Gust::value(self, tau)
    }
    fn breakpoints(&self) -> Vec<f64> {
        Gust::breakpoints(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_minus_cosine_peaks_at_mid_gust() {
        let g = Gust::one_minus_cosine(0.1, 20.0, 10.0).unwrap();
        assert_eq!(g.value(9.9), 0.0);
        assert!((g.value(20.0) - 0.1).abs() < 1e-15);
        assert_eq!(g.value(30.1), 0.0);
    }

    #[test]
    fn tabulated_interpolates_like_numpy_interp() {
        let g = Gust::tabulated(vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 1.0]).unwrap();
        assert_eq!(g.value(-1.0), 0.0);
        assert_eq!(g.value(0.5), 1.0);
        assert_eq!(g.value(2.0), 1.5);
        assert_eq!(g.value(9.0), 1.0);
        assert!(Gust::tabulated(vec![0.0, 0.0], vec![1.0, 1.0]).is_err());
    }
}
