//! Reduced-order models in files: everything a [`Rom`] needs, and where it came from, in an
//! open format that numpy reads without lcorom.
//!
//! The file is an `.npz` archive (a zip of `.npy` arrays, stored uncompressed, each with its
//! CRC-32), so `numpy.load(path)` opens it:
//!
//! | array | dtype, shape | content |
//! |---|---|---|
//! | `metadata` | unicode, () | JSON record: `format` = "lcorom-rom", `format_version`, `lcorom_version`, `u0`, `order`, `param_order`, `method` (kind, FD steps, drop tolerance, error estimation), `residual_evals`, `model` (description), `parameter`, `positive_u`, `state_names`, `outputs`, `real`, `coord_modes`, `forcing_rates` |
//! | `eigenvalues` | complex128, (m,) | λ_j at ū₀ |
//! | `right`, `left` | complex128, (m, n) | φ_j, ψ_j (Ψᴴ Φ = I) |
//! | `coord_scales` | complex128, (q,) | κ_r of the real coordinates x_r = Re(κ_r z_{j_r}) |
//! | `monomials` | int64, (T, 5) | variables of each term of the reduced polynomial, −1 padded |
//! | `coefficients` | complex128, (p+1, T, m) | θʲ-derivative coefficients of each term |
//! | `gust_input` | complex128, (m,) | Ψᴴ b_e |
//! | `forcing_weights`, `forcing_projected` | float64 (F, n), complex128 (F, m) | initial-condition forcing |
//! | `output_weights` | float64, (O, n) | c of each named output y = c·w |
//! | `fd_error` | float64, (p+1, K+1) | FD error estimate (present only if estimated) |
//!
//! Coefficients are stored in binary, so a loaded model reproduces the original's
//! trajectories bit for bit. Writes go to a temporary file in the same directory that is
//! renamed into place, so a failed or interrupted write leaves no partial file. Reading
//! checks the zip CRCs, the format name and version, every dtype and shape, finiteness and
//! the biorthonormality of the modes; anything else is an [`Error::File`] naming the file
//! and what is wrong.

use crate::error::{Error, Result};
use crate::model::Output;
use crate::poly::ReducedPoly;
use crate::rom::{gram_matrix, term_counts, Method, Modes, Provenance, Rom};
use crate::tensor::FdOptions;
use num_complex::Complex64 as C64;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::Path;

/// The format name recorded in every file.
pub const FORMAT: &str = "lcorom-rom";
/// The format version written; files of a higher version are refused.
pub const FORMAT_VERSION: u64 = 1;

/// One array of a file: its dtype, shape and little-endian data.
enum Array {
    F64(Vec<usize>, Vec<f64>),
    C64(Vec<usize>, Vec<C64>),
    I64(Vec<usize>, Vec<i64>),
    Str(String),
}

impl Array {
    fn npy(&self) -> Vec<u8> {
        let (descr, shape, data): (String, &[usize], Vec<u8>) = match self {
            Array::F64(s, d) => (
                "<f8".into(),
                s,
                d.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Array::C64(s, d) => (
                "<c16".into(),
                s,
                d.iter()
                    .flat_map(|x| x.re.to_le_bytes().into_iter().chain(x.im.to_le_bytes()))
                    .collect(),
            ),
            Array::I64(s, d) => (
                "<i8".into(),
                s,
                d.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Array::Str(t) => {
                let chars: Vec<u32> = t.chars().map(|c| c as u32).collect();
                (
                    format!("<U{}", chars.len().max(1)),
                    &[],
                    if chars.is_empty() {
                        vec![0; 4]
                    } else {
                        chars.iter().flat_map(|c| c.to_le_bytes()).collect()
                    },
                )
            }
        };
        let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
        let shape = match dims.len() {
            1 => format!("({},)", dims[0]),
            _ => format!("({})", dims.join(", ")),
        };
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        // Magic (6) + version (2) + length (2) + header + '\n', padded to a multiple of 64.
        let total = 10 + header.len() + 1;
        header.push_str(&" ".repeat((64 - total % 64) % 64));
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend((header.len() as u16).to_le_bytes());
        out.extend(header.as_bytes());
        out.extend(data);
        out
    }
}

/// Saves `rom` to `path` (conventionally ending in `.npz`), atomically.
pub fn save(rom: &Rom, path: &Path) -> Result<()> {
    let shown = path.display().to_string();
    let io = |e: std::io::Error| Error::Io {
        path: shown.clone(),
        message: e.to_string(),
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| Error::invalid("path", format!("{shown} names no file")))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let file = std::fs::File::create(&tmp).map_err(io)?;
        let mut zip = zip::ZipWriter::new(file);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        for (name, array) in arrays(rom)? {
            zip.start_file(format!("{name}.npy"), opts)
                .map_err(|e| io(std::io::Error::other(e)))?;
            zip.write_all(&array.npy()).map_err(io)?;
        }
        let file = zip.finish().map_err(|e| io(std::io::Error::other(e)))?;
        file.sync_all().map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn method_json(method: &Method) -> Value {
    match method {
        Method::Analytic => json!({ "kind": "analytic" }),
        Method::FiniteDifference(fd) => json!({
            "kind": "fd",
            "state_step": fd.state,
            "param_step": fd.param,
            "estimate_error": fd.estimate_error,
            "drop_tolerance": fd.drop_tolerance,
        }),
    }
}

fn arrays(rom: &Rom) -> Result<Vec<(&'static str, Array)>> {
    let (m, n) = (rom.m(), rom.n());
    let p = rom.poly.param_order;
    let t = rom.poly.len();
    let meta = json!({
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "lcorom_version": rom.provenance.version,
        "u0": rom.u0,
        "order": rom.order,
        "param_order": rom.param_order,
        "method": method_json(&rom.method),
        "residual_evals": rom.residual_evals,
        "model": rom.provenance.model,
        "parameter": rom.provenance.parameter,
        "positive_u": rom.positive_u,
        "state_names": rom.state_names,
        "outputs": rom.outputs.iter().map(|o| o.name.clone()).collect::<Vec<_>>(),
        "real": rom.real,
        "coord_modes": rom.coords.iter().map(|c| c.0).collect::<Vec<_>>(),
        "forcing_rates": rom.forcing.iter().map(|f| f.0).collect::<Vec<_>>(),
    });
    let flat = |v: &[Vec<C64>]| v.iter().flatten().copied().collect::<Vec<_>>();
    let mut monomials = Vec::with_capacity(5 * t);
    for k in 0..t {
        let mono = rom.poly.monomial(k)?;
        monomials.extend((0..5).map(|i| mono.get(i).map_or(-1, |&v| v as i64)));
    }
    let mut coefs = Vec::with_capacity((p + 1) * t * m);
    for j in 0..=p {
        for k in 0..t {
            coefs.extend_from_slice(rom.poly.coefficient(j, k)?);
        }
    }
    let nf = rom.forcing.len();
    let mut out = vec![
        ("metadata", Array::Str(meta.to_string())),
        ("eigenvalues", Array::C64(vec![m], rom.eigenvalues.clone())),
        ("right", Array::C64(vec![m, n], flat(&rom.phi))),
        ("left", Array::C64(vec![m, n], flat(&rom.psi))),
        (
            "coord_scales",
            Array::C64(
                vec![rom.coords.len()],
                rom.coords.iter().map(|c| c.1).collect(),
            ),
        ),
        ("monomials", Array::I64(vec![t, 5], monomials)),
        ("coefficients", Array::C64(vec![p + 1, t, m], coefs)),
        ("gust_input", Array::C64(vec![m], rom.gust_input.clone())),
        (
            "forcing_weights",
            Array::F64(
                vec![nf, n],
                rom.forcing.iter().flat_map(|f| f.1.clone()).collect(),
            ),
        ),
        (
            "forcing_projected",
            Array::C64(
                vec![nf, m],
                rom.forcing.iter().flat_map(|f| f.2.clone()).collect(),
            ),
        ),
        (
            "output_weights",
            Array::F64(
                vec![rom.outputs.len(), n],
                rom.outputs
                    .iter()
                    .flat_map(|o| {
                        let mut c = vec![0.0; n];
                        o.weights.iter().for_each(|&(i, w)| c[i] += w);
                        c
                    })
                    .collect(),
            ),
        ),
    ];
    if let Some(e) = &rom.fd_error {
        let cols = e.first().map_or(0, |r| r.len());
        out.push((
            "fd_error",
            Array::F64(vec![e.len(), cols], e.iter().flatten().copied().collect()),
        ));
    }
    Ok(out)
}

/// An array read back: dtype code, shape and raw little-endian data.
struct Raw {
    descr: String,
    shape: Vec<usize>,
    data: Vec<u8>,
}

/// Parses one `.npy` member as written by numpy or by [`save`] (format 1.0–3.0, C order).
fn parse_npy(bytes: &[u8]) -> std::result::Result<Raw, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy array".into());
    }
    let (len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = bytes
        .get(start..start + len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or("truncated .npy header")?;
    let field = |key: &str| -> std::result::Result<&str, String> {
        let i = header
            .find(&format!("'{key}':"))
            .ok_or(format!("the .npy header has no '{key}'"))?;
        Ok(header[i + key.len() + 3..].trim_start())
    };
    let descr = field("descr")?;
    let descr = descr
        .strip_prefix('\'')
        .and_then(|d| d.split('\'').next())
        .ok_or("malformed dtype")?
        .to_string();
    if !field("fortran_order")?.starts_with("False") {
        return Err("Fortran-ordered arrays are not supported".into());
    }
    let shape = field("shape")?;
    let shape = shape
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or("malformed shape")?;
    let shape = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("malformed shape entry {s:?}"))
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    Ok(Raw {
        descr,
        shape,
        data: bytes[start + len..].to_vec(),
    })
}

/// The arrays of an archive, by name (without `.npy`).
struct Archive {
    path: String,
    arrays: BTreeMap<String, Raw>,
}

impl Archive {
    fn bad(&self, reason: impl Into<String>) -> Error {
        Error::File {
            path: self.path.clone(),
            reason: reason.into(),
        }
    }

    fn get(&self, name: &str, descr: &str, shape: &[Option<usize>]) -> Result<&Raw> {
        let raw = self
            .arrays
            .get(name)
            .ok_or_else(|| self.bad(format!("array `{name}` is missing")))?;
        if raw.descr != descr {
            return Err(self.bad(format!(
                "array `{name}` has dtype {}, expected {descr}",
                raw.descr
            )));
        }
        let fits = raw.shape.len() == shape.len()
            && raw
                .shape
                .iter()
                .zip(shape)
                .all(|(a, b)| b.is_none_or(|b| *a == b));
        if !fits {
            return Err(self.bad(format!(
                "array `{name}` has shape {:?}, expected {:?}",
                raw.shape,
                shape
                    .iter()
                    .map(|s| s.map_or("any".into(), |v| v.to_string()))
                    .collect::<Vec<String>>()
            )));
        }
        let count: usize = raw.shape.iter().product();
        let width = match descr {
            "<c16" => 16,
            _ => 8,
        };
        if raw.data.len() != count * width {
            return Err(self.bad(format!(
                "array `{name}` holds {} bytes, expected {}",
                raw.data.len(),
                count * width
            )));
        }
        Ok(raw)
    }

    fn f64s(&self, name: &str, shape: &[Option<usize>]) -> Result<(Vec<usize>, Vec<f64>)> {
        let raw = self.get(name, "<f8", shape)?;
        let v: Vec<f64> = raw
            .data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(self.bad(format!("array `{name}` has non-finite entries")));
        }
        Ok((raw.shape.clone(), v))
    }

    fn c64s(&self, name: &str, shape: &[Option<usize>]) -> Result<(Vec<usize>, Vec<C64>)> {
        let raw = self.get(name, "<c16", shape)?;
        let v: Vec<C64> = raw
            .data
            .chunks_exact(16)
            .map(|c| {
                C64::new(
                    f64::from_le_bytes(c[..8].try_into().expect("8 bytes")),
                    f64::from_le_bytes(c[8..].try_into().expect("8 bytes")),
                )
            })
            .collect();
        if v.iter().any(|x| !(x.re.is_finite() && x.im.is_finite())) {
            return Err(self.bad(format!("array `{name}` has non-finite entries")));
        }
        Ok((raw.shape.clone(), v))
    }

    fn i64s(&self, name: &str, shape: &[Option<usize>]) -> Result<(Vec<usize>, Vec<i64>)> {
        let raw = self.get(name, "<i8", shape)?;
        let v = raw
            .data
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        Ok((raw.shape.clone(), v))
    }

    fn text(&self, name: &str) -> Result<String> {
        let raw = self
            .arrays
            .get(name)
            .ok_or_else(|| self.bad(format!("array `{name}` is missing")))?;
        if !raw.descr.starts_with("<U") || !raw.shape.is_empty() || raw.data.len() % 4 != 0 {
            return Err(self.bad(format!("array `{name}` is not a unicode scalar")));
        }
        raw.data
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
            .take_while(|&c| c != 0)
            .map(|c| {
                char::from_u32(c).ok_or_else(|| self.bad(format!("array `{name}` is not text")))
            })
            .collect()
    }
}

fn read_archive(path: &Path) -> Result<Archive> {
    let shown = path.display().to_string();
    let bad = |reason: String| Error::File {
        path: shown.clone(),
        reason,
    };
    let mut file = std::fs::File::open(path).map_err(|e| Error::Io {
        path: shown.clone(),
        message: e.to_string(),
    })?;
    let mut bytes = Vec::new();
    file.read_to_end(&mut bytes).map_err(|e| Error::Io {
        path: shown.clone(),
        message: e.to_string(),
    })?;
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| {
        bad(format!(
            "not an lcorom ROM file (not a readable .npz archive: {e})"
        ))
    })?;
    let mut arrays = BTreeMap::new();
    for i in 0..zip.len() {
        let mut member = zip
            .by_index(i)
            .map_err(|e| bad(format!("damaged archive member {i}: {e}")))?;
        let name = member.name().to_string();
        let mut data = Vec::new();
        // Reading to the end verifies the member's CRC-32.
        member
            .read_to_end(&mut data)
            .map_err(|e| bad(format!("damaged array `{name}`: {e}")))?;
        let key = name.strip_suffix(".npy").unwrap_or(&name).to_string();
        let raw = parse_npy(&data).map_err(|e| bad(format!("array `{key}`: {e}")))?;
        arrays.insert(key, raw);
    }
    Ok(Archive {
        path: shown,
        arrays,
    })
}

/// Loads a reduced model saved by [`save`]; the full-order model is not needed.
pub fn load(path: &Path) -> Result<Rom> {
    let ar = read_archive(path)?;
    let meta: Value = serde_json::from_str(&ar.text("metadata")?)
        .map_err(|e| ar.bad(format!("the metadata record is not JSON: {e}")))?;
    if meta.get("format").and_then(Value::as_str) != Some(FORMAT) {
        return Err(ar.bad(format!(
            "not an lcorom ROM file (format is not \"{FORMAT}\")"
        )));
    }
    let version = meta
        .get("format_version")
        .and_then(Value::as_u64)
        .ok_or_else(|| ar.bad("the metadata has no format_version"))?;
    if version > FORMAT_VERSION {
        return Err(ar.bad(format!(
            "format version {version} is newer than this lcorom reads ({FORMAT_VERSION}); upgrade lcorom"
        )));
    }
    let num = |k: &str| -> Result<f64> {
        meta.get(k)
            .and_then(Value::as_f64)
            .filter(|x| x.is_finite())
            .ok_or_else(|| ar.bad(format!("metadata field `{k}` is missing or not a number")))
    };
    let int = |k: &str| -> Result<usize> {
        meta.get(k)
            .and_then(Value::as_u64)
            .map(|x| x as usize)
            .ok_or_else(|| ar.bad(format!("metadata field `{k}` is missing or not an integer")))
    };
    let text = |k: &str| -> Result<String> {
        meta.get(k)
            .and_then(Value::as_str)
            .map(String::from)
            .ok_or_else(|| ar.bad(format!("metadata field `{k}` is missing or not text")))
    };
    let list = |k: &str| -> Result<&Vec<Value>> {
        meta.get(k)
            .and_then(Value::as_array)
            .ok_or_else(|| ar.bad(format!("metadata field `{k}` is missing or not a list")))
    };
    let strings = |k: &str| -> Result<Vec<String>> {
        list(k)?
            .iter()
            .map(|v| v.as_str().map(String::from))
            .collect::<Option<_>>()
            .ok_or_else(|| ar.bad(format!("metadata field `{k}` must list text")))
    };
    let u0 = num("u0")?;
    let (order, param_order) = (int("order")?, int("param_order")?);
    crate::tensor::check_orders(order, param_order).map_err(|e| ar.bad(e.to_string()))?;
    let method = {
        let m = meta
            .get("method")
            .ok_or_else(|| ar.bad("metadata field `method` is missing"))?;
        match m.get("kind").and_then(Value::as_str) {
            Some("analytic") => Method::Analytic,
            Some("fd") => {
                let f = |k: &str| {
                    m.get(k)
                        .and_then(Value::as_f64)
                        .ok_or_else(|| ar.bad(format!("method field `{k}` is missing")))
                };
                Method::FiniteDifference(FdOptions {
                    state: f("state_step")?,
                    param: f("param_step")?,
                    estimate_error: m
                        .get("estimate_error")
                        .and_then(Value::as_bool)
                        .ok_or_else(|| ar.bad("method field `estimate_error` is missing"))?,
                    drop_tolerance: f("drop_tolerance")?,
                })
            }
            _ => return Err(ar.bad("metadata field `method` has an unknown kind")),
        }
    };
    let (shape, eigenvalues) = ar.c64s("eigenvalues", &[None])?;
    let m = shape[0];
    let (shape, phi) = ar.c64s("right", &[Some(m), None])?;
    let n = shape[1];
    let (_, psi) = ar.c64s("left", &[Some(m), Some(n)])?;
    let rows = |v: Vec<C64>, w: usize| -> Vec<Vec<C64>> {
        v.chunks(w.max(1)).map(|c| c.to_vec()).collect()
    };
    let modes = Modes::new(eigenvalues, rows(phi, n), rows(psi, n))
        .map_err(|e| ar.bad(format!("the modes are invalid: {e}")))?;
    let real: Vec<bool> = list("real")?
        .iter()
        .map(Value::as_bool)
        .collect::<Option<_>>()
        .ok_or_else(|| ar.bad("metadata field `real` must list booleans"))?;
    if real != modes.real() {
        return Err(ar.bad("metadata field `real` disagrees with the eigenvalues"));
    }
    let (shape, scales) = ar.c64s("coord_scales", &[None])?;
    let q = shape[0];
    let coord_modes: Vec<usize> = list("coord_modes")?
        .iter()
        .map(|v| v.as_u64().map(|x| x as usize).filter(|&x| x < m))
        .collect::<Option<_>>()
        .ok_or_else(|| ar.bad("metadata field `coord_modes` must list mode indices"))?;
    if coord_modes.len() != q || q != 2 * m - real.iter().filter(|&&r| r).count() {
        return Err(ar.bad("the real coordinates do not match the modes"));
    }
    let coords: Vec<(usize, C64)> = coord_modes.into_iter().zip(scales).collect();
    let (shape, monos) = ar.i64s("monomials", &[None, Some(5)])?;
    let t = shape[0];
    let (_, coefs) = ar.c64s("coefficients", &[Some(param_order + 1), Some(t), Some(m)])?;
    let mut terms = BTreeMap::new();
    for k in 0..t {
        let row = &monos[5 * k..5 * k + 5];
        let deg = row.iter().take_while(|&&v| v >= 0).count();
        let key: Vec<u8> = row[..deg]
            .iter()
            .map(|&v| u8::try_from(v).ok().filter(|&v| (v as usize) < q))
            .collect::<Option<_>>()
            .ok_or_else(|| ar.bad(format!("term {k} names a variable outside 0..{q}")))?;
        if row[deg..].iter().any(|&v| v != -1) || key.windows(2).any(|w| w[0] > w[1]) || deg > order
        {
            return Err(ar.bad(format!("term {k} is malformed: {row:?}")));
        }
        let c = (0..=param_order)
            .map(|j| coefs[(j * t + k) * m..(j * t + k + 1) * m].to_vec())
            .collect();
        if terms.insert(key, c).is_some() {
            return Err(ar.bad(format!("term {k} repeats a monomial")));
        }
    }
    let poly = ReducedPoly::from_terms(m, param_order, terms).map_err(|e| ar.bad(e.to_string()))?;
    if poly.len() != t {
        return Err(ar.bad("the polynomial has all-zero terms"));
    }
    let (_, gust_input) = ar.c64s("gust_input", &[Some(m)])?;
    let rates: Vec<f64> = list("forcing_rates")?
        .iter()
        .map(|v| v.as_f64().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| ar.bad("metadata field `forcing_rates` must list numbers"))?;
    let nf = rates.len();
    let (_, fw) = ar.f64s("forcing_weights", &[Some(nf), Some(n)])?;
    let (_, fp) = ar.c64s("forcing_projected", &[Some(nf), Some(m)])?;
    let forcing = (0..nf)
        .map(|i| {
            (
                rates[i],
                fw[i * n..(i + 1) * n].to_vec(),
                fp[i * m..(i + 1) * m].to_vec(),
            )
        })
        .collect();
    let output_names = strings("outputs")?;
    let (_, ow) = ar.f64s("output_weights", &[Some(output_names.len()), Some(n)])?;
    let outputs = output_names
        .into_iter()
        .enumerate()
        .map(|(i, name)| Output {
            name,
            weights: ow[i * n..(i + 1) * n]
                .iter()
                .enumerate()
                .filter(|(_, c)| **c != 0.0)
                .map(|(j, &c)| (j, c))
                .collect(),
        })
        .collect();
    let fd_error = if ar.arrays.contains_key("fd_error") {
        let (_, e) = ar.f64s("fd_error", &[Some(param_order + 1), Some(order + 1)])?;
        Some(e.chunks(order + 1).map(|c| c.to_vec()).collect())
    } else {
        None
    };
    let state_names = strings("state_names")?;
    if state_names.len() != n {
        return Err(ar.bad(format!(
            "metadata lists {} state names for {n} states",
            state_names.len()
        )));
    }
    let residual_evals = int("residual_evals")?;
    let positive_u = meta
        .get("positive_u")
        .and_then(Value::as_bool)
        .ok_or_else(|| ar.bad("metadata field `positive_u` is missing"))?;
    let term_counts = term_counts(&poly, order);
    let gram = gram_matrix(&modes.phi);
    Ok(Rom {
        u0,
        order,
        param_order,
        eigenvalues: modes.eigenvalues,
        real,
        coords,
        phi: modes.phi,
        psi: modes.psi,
        poly,
        gust_input,
        forcing,
        residual_evals,
        fd_error,
        term_counts,
        method,
        state_names,
        outputs,
        positive_u,
        gram,
        provenance: Provenance {
            model: text("model")?,
            parameter: text("parameter")?,
            version: text("lcorom_version")?,
        },
    })
}

impl Rom {
    /// Saves the model to `path` (see [`crate::rom_file`] for the format); atomic.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        save(self, path.as_ref())
    }

    /// Loads a model saved by [`Rom::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<Rom> {
        load(path.as_ref())
    }
}
