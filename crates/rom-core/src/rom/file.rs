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
//! trajectories bit for bit, and the archive is the same bytes every time (no timestamps):
//! [`to_bytes`] builds it in memory and [`from_bytes`] parses it (pickling uses these, with
//! no file), [`save`] writes and [`load`] reads those same bytes.
//!
//! Writes. The target must be absent or a regular file; a directory, device, FIFO or socket
//! is refused untouched ([`Error::InvalidArgument`] naming `path`). A symbolic link is
//! written through: the file it names, which must exist and be regular (a dangling link or a
//! link to anything else is refused), is replaced, beside itself, and the link stays a link.
//! The protocol:
//!
//! 1. a temporary file `.NAME.<16 hex digits>.tmp` in the target's directory (NAME the
//!    target's file name, cut to 200 bytes), its name random and created exclusively
//!    (`O_CREAT | O_EXCL | O_NOFOLLOW`: an existing file or symbolic link of that name is
//!    never opened, another name is drawn);
//! 2. given the permissions of the file it replaces (owner-only until then), the archive
//!    written to it and fsynced;
//! 3. renamed over the target, atomically;
//! 4. the directory fsynced (best effort).
//!
//! A failure at any step removes the temporary file and leaves the target as it was; only a
//! killed process can leave a `.NAME.<hex>.tmp` behind, never a partial target. Concurrent
//! saves to one path each write their own temporary file: the last rename wins, and the
//! target is always one complete archive. (Renaming replaces the directory entry: other hard
//! links keep the old contents, and the new file has the saving user as owner.)
//!
//! Reads. [`load`] reads regular files only (the type is checked before opening, and the
//! file is opened non-blocking, so a FIFO or device cannot block or flood it): anything else
//! is an [`Error::InvalidArgument`] naming `path`, a file that cannot be read an
//! [`Error::Io`], one over [`MAX_FILE_BYTES`] an [`Error::File`], refused before reading.
//! The contents are then checked as by [`from_bytes`]: that members are stored (a
//! `numpy.savez_compressed` repack is refused, with that advice) and named once, the zip
//! CRCs, the format name and version, every dtype and shape, finiteness, the metadata's
//! ranges (orders, `u0`, FD steps, decay rates ≥ 0, the coordinate pattern) and the
//! biorthonormality of the modes; a file that fails a check is an [`Error::File`] naming
//! the file and what is wrong.

use crate::error::{Error, Result};
use crate::model::Output;
use crate::rom::poly::ReducedPoly;
use crate::rom::tensor::FdOptions;
use crate::rom::{Forcing, Method, Modes, Parts, Provenance, Rom};
use num_complex::Complex64 as C64;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The format name recorded in every file.
pub const FORMAT: &str = "lcorom-rom";
/// The format version written; files of a higher version are refused.
pub const FORMAT_VERSION: u64 = 1;
/// The largest file [`load`] reads (4 GiB); larger files are refused before reading.
pub const MAX_FILE_BYTES: u64 = 4 << 30;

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

/// The archive of `rom` (the contents of its file) in memory; `shown` names it in errors.
fn encode(rom: &Rom, shown: &str) -> Result<Vec<u8>> {
    let zip_err = |e: zip::result::ZipError| {
        Error::io(
            shown,
            std::io::Error::other(format!("cannot build the archive: {e}")),
        )
    };
    let members: Vec<(String, Vec<u8>)> = arrays(rom)?
        .into_iter()
        .map(|(name, array)| (format!("{name}.npy"), array.npy()))
        .collect();
    // Each member costs its data, a local header and a central-directory entry.
    let size: usize = members
        .iter()
        .map(|(n, d)| d.len() + 2 * n.len() + 128)
        .sum();
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::with_capacity(size + 64)));
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    // Writing into memory cannot fail for I/O reasons, and the names are distinct, so none of
    // these errors (which would leave the writer to print while it is dropped) occurs.
    for (name, data) in &members {
        zip.start_file(name.as_str(), opts).map_err(zip_err)?;
        zip.write_all(data).map_err(|e| zip_err(e.into()))?;
    }
    Ok(zip.finish().map_err(zip_err)?.into_inner())
}

/// The contents of the file [`save`] writes for `rom`: a `.npz` archive in memory.
pub fn to_bytes(rom: &Rom) -> Result<Vec<u8>> {
    encode(rom, "<memory>")
}

/// Saves `rom` to `path` (conventionally ending in `.npz`), atomically: see the module
/// documentation for the protocol and for which targets are refused.
pub fn save(rom: &Rom, path: &Path) -> Result<()> {
    let shown = path.display().to_string();
    let bytes = encode(rom, &shown)?;
    write_atomic(path, &bytes, &mut random_suffix)
}

/// What a file type is, for messages ("a directory", "a FIFO", …).
fn kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_file() {
        "a regular file"
    } else {
        "not a regular file"
    }
}

/// The file a save replaces: `path` itself when absent or a regular file, the file a
/// symbolic link names (resolved) when that is a regular file; and the permissions of the
/// file replaced. Anything else is refused, naming `path`.
fn save_target(path: &Path, shown: &str) -> Result<(PathBuf, Option<std::fs::Permissions>)> {
    let io = |e: std::io::Error| Error::io(shown, e);
    let refuse = |what: String| {
        Error::invalid(
            "path",
            format!("{shown} is {what}; a ROM is saved to a regular file only"),
        )
    };
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok((path.to_path_buf(), None)),
        Err(e) => Err(io(e)),
        Ok(md) if md.is_file() => Ok((path.to_path_buf(), Some(md.permissions()))),
        Ok(md) if md.file_type().is_symlink() => {
            let resolved = std::fs::canonicalize(path).map_err(|e| {
                refuse(format!(
                    "a symbolic link that does not resolve to a file ({e})"
                ))
            })?;
            let md = std::fs::metadata(&resolved).map_err(io)?;
            if !md.is_file() {
                return Err(refuse(format!(
                    "a symbolic link to {} ({})",
                    kind(&md.file_type()),
                    resolved.display()
                )));
            }
            Ok((resolved, Some(md.permissions())))
        }
        Ok(md) => Err(refuse(kind(&md.file_type()).to_string())),
    }
}

/// A fresh random 64-bit suffix for a temporary file's name: std's randomly keyed hasher
/// over the process id, the time, the thread and a counter.
fn random_suffix() -> u64 {
    use std::hash::{BuildHasher, Hash, Hasher};
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNT: AtomicU64 = AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    );
    h.write_u64(COUNT.fetch_add(1, Ordering::Relaxed));
    std::thread::current().id().hash(&mut h);
    h.finish()
}

/// A temporary file this process created; removed when dropped unless disarmed (renamed).
struct TempFile {
    path: PathBuf,
    armed: bool,
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// How many temporary names a save tries before giving up.
const TEMP_ATTEMPTS: usize = 64;

/// Creates `.NAME.<suffix>.tmp` in `dir` exclusively, never opening an existing file or
/// following a symbolic link, drawing another suffix while the name is taken; `private`
/// creates it readable by the owner only (until given the permissions of the file it
/// replaces, so that no one else can open it meanwhile).
fn create_temp(
    dir: &Path,
    name: &str,
    private: bool,
    suffix: &mut dyn FnMut() -> u64,
) -> std::io::Result<(std::fs::File, TempFile)> {
    let mut last = None;
    for _ in 0..TEMP_ATTEMPTS {
        let path = dir.join(format!(".{name}.{:016x}.tmp", suffix()));
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            opts.custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
                .mode(if private { 0o600 } else { 0o666 });
        }
        #[cfg(not(unix))]
        let _ = private;
        match opts.open(&path) {
            Ok(file) => return Ok((file, TempFile { path, armed: true })),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::AlreadyExists,
        format!(
            "no free temporary name in {} after {TEMP_ATTEMPTS} tries ({})",
            dir.display(),
            last.map_or_else(String::new, |e| e.to_string())
        ),
    ))
}

/// Replaces the file at `path` (see [`save_target`]) by `bytes` atomically, through a
/// temporary file named with suffixes drawn from `suffix`.
fn write_atomic(path: &Path, bytes: &[u8], suffix: &mut dyn FnMut() -> u64) -> Result<()> {
    let shown = path.display().to_string();
    let io = |e: std::io::Error| Error::io(shown.as_str(), e);
    let (target, permissions) = save_target(path, &shown)?;
    let name = target
        .file_name()
        .ok_or_else(|| Error::invalid("path", format!("{shown} names no file")))?
        .to_string_lossy();
    // Within NAME_MAX (255 bytes) with the dot, suffix and extension.
    let mut cut = name.len().min(200);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let (mut file, mut temp) =
        create_temp(&dir, &name[..cut], permissions.is_some(), suffix).map_err(io)?;
    if let Some(p) = permissions {
        file.set_permissions(p).map_err(io)?;
    }
    file.write_all(bytes).map_err(io)?;
    file.flush().map_err(io)?;
    file.sync_all().map_err(io)?;
    drop(file);
    std::fs::rename(&temp.path, &target).map_err(io)?;
    temp.armed = false;
    // The rename itself is durable once the directory is: best effort, as not every file
    // system can sync a directory.
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

fn method_json(method: &Method) -> Value {
    match method {
        Method::Analytic => json!({ "kind": "analytic" }),
        // A built model's method is resolved: `Auto` does not reach a file.
        Method::FiniteDifference(fd) | Method::Auto(fd) => {
            let mut m = json!({
                "kind": "fd",
                "state_step": fd.state,
                "param_step": fd.param,
                "estimate_error": fd.estimate_error,
                "drop_tolerance": fd.drop_tolerance,
            });
            // An unchecked build (infinite tolerance) leaves the field out.
            if fd.step_tolerance.is_finite() {
                m["step_tolerance"] = json!(fd.step_tolerance);
            }
            m
        }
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
        let width = match descr {
            "<c16" => 16,
            _ => 8,
        };
        let expected = raw
            .shape
            .iter()
            .try_fold(width, |a: usize, &d| a.checked_mul(d));
        if expected != Some(raw.data.len()) {
            return Err(self.bad(format!(
                "array `{name}` holds {} bytes, expected {}",
                raw.data.len(),
                expected.map_or_else(|| "more than can be addressed".into(), |e| e.to_string())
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

/// The names of the central directory's entries, in order and as stored: the zip reader
/// keeps only one entry of a repeated name, so repeats are found here.
fn central_names(bytes: &[u8], start: u64) -> Vec<&[u8]> {
    let mut names = Vec::new();
    let mut at = usize::try_from(start).unwrap_or(usize::MAX);
    while let Some(h) = at.checked_add(46).and_then(|end| bytes.get(at..end)) {
        if h[..4] != *b"PK\x01\x02" {
            break;
        }
        let le = |i: usize| u16::from_le_bytes([h[i], h[i + 1]]) as usize;
        let (name, extra, comment) = (le(28), le(30), le(32));
        match bytes.get(at + 46..at + 46 + name) {
            Some(n) => names.push(n),
            None => break,
        }
        at += 46 + name + extra + comment;
    }
    names
}

/// The arrays of the archive `bytes`, named `shown` in errors.
fn parse_archive(bytes: &[u8], shown: &str) -> Result<Archive> {
    let bad = |reason: String| Error::File {
        path: shown.to_string(),
        reason,
    };
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| {
        bad(format!(
            "not an lcorom ROM file (not a readable .npz archive: {e})"
        ))
    })?;
    let mut seen = std::collections::BTreeSet::new();
    for name in central_names(bytes, zip.central_directory_start()) {
        if !seen.insert(name) {
            return Err(bad(format!(
                "the archive holds member `{}` more than once",
                String::from_utf8_lossy(name)
            )));
        }
    }
    let mut arrays = BTreeMap::new();
    for i in 0..zip.len() {
        let (name, method, encrypted) = {
            let member = zip
                .by_index_raw(i)
                .map_err(|e| bad(format!("damaged archive member {i}: {e}")))?;
            (
                member.name().to_string(),
                member.compression(),
                member.encrypted(),
            )
        };
        if encrypted {
            return Err(bad(format!("member `{name}` is encrypted")));
        }
        if method != zip::CompressionMethod::Stored {
            use zip::CompressionMethod as Z;
            let how = [
                (Z::DEFLATE, "deflate"),
                (Z::DEFLATE64, "deflate64"),
                (Z::BZIP2, "bzip2"),
                (Z::LZMA, "lzma"),
                (Z::ZSTD, "zstd"),
                (Z::XZ, "xz"),
            ]
            .iter()
            .find(|(m, _)| *m == method)
            .map_or_else(|| format!("zip method {method}"), |(_, n)| n.to_string());
            return Err(bad(format!(
                "member `{name}` is compressed ({how}); lcorom writes and reads stored \
                 members: re-save with numpy.savez, not savez_compressed"
            )));
        }
        let mut member = zip
            .by_index(i)
            .map_err(|e| bad(format!("damaged archive member {i}: {e}")))?;
        let mut data = Vec::with_capacity(member.size().min(bytes.len() as u64) as usize);
        // Reading to the end verifies the member's CRC-32.
        member
            .read_to_end(&mut data)
            .map_err(|e| bad(format!("damaged array `{name}`: {e}")))?;
        let key = name.strip_suffix(".npy").unwrap_or(&name).to_string();
        let raw = parse_npy(&data).map_err(|e| bad(format!("array `{key}`: {e}")))?;
        if arrays.insert(key.clone(), raw).is_some() {
            return Err(bad(format!(
                "the archive holds array `{key}` more than once"
            )));
        }
    }
    Ok(Archive {
        path: shown.to_string(),
        arrays,
    })
}

/// The contents of the regular file at `path`, of at most [`MAX_FILE_BYTES`]; anything but
/// a regular file is refused before it is opened.
fn read_file(path: &Path, shown: &str) -> Result<Vec<u8>> {
    let io = |e: std::io::Error| Error::io(shown, e);
    let regular = |md: &std::fs::Metadata| -> Result<()> {
        if md.is_file() {
            Ok(())
        } else {
            Err(Error::invalid(
                "path",
                format!(
                    "{shown} is {}; a ROM is loaded from a regular file only",
                    kind(&md.file_type())
                ),
            ))
        }
    };
    regular(&std::fs::metadata(path).map_err(io)?)?;
    let mut opts = std::fs::OpenOptions::new();
    opts.read(true);
    #[cfg(unix)]
    {
        // Should the path become a FIFO after the check, opening it does not wait for a
        // writer; on a regular file the flag has no effect.
        use std::os::unix::fs::OpenOptionsExt;
        opts.custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC);
    }
    let file = opts.open(path).map_err(io)?;
    let md = file.metadata().map_err(io)?;
    regular(&md)?;
    let too_big = |len: u64| Error::File {
        path: shown.to_string(),
        reason: format!(
            "the file holds {len} bytes or more, over the {MAX_FILE_BYTES} a ROM file may have"
        ),
    };
    if md.len() > MAX_FILE_BYTES {
        return Err(too_big(md.len()));
    }
    let mut bytes = Vec::with_capacity(md.len() as usize);
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Loads a reduced model saved by [`save`]; the full-order model is not needed. See the
/// module documentation for what is checked.
pub fn load(path: &Path) -> Result<Rom> {
    let shown = path.display().to_string();
    let bytes = read_file(path, &shown)?;
    from_bytes(&bytes, &shown)
}

/// Parses the contents of a ROM file (as [`to_bytes`] makes them), with the checks of
/// [`load`]; errors name `name` as the file.
pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Rom> {
    parse(parse_archive(bytes, name)?)
}

/// The metadata record of an archive, its fields read with the archive's errors.
struct Meta<'a> {
    value: Value,
    ar: &'a Archive,
}

impl<'a> Meta<'a> {
    fn new(ar: &'a Archive) -> Result<Self> {
        let value: Value = serde_json::from_str(&ar.text("metadata")?)
            .map_err(|e| ar.bad(format!("the metadata record is not JSON: {e}")))?;
        if value.get("format").and_then(Value::as_str) != Some(FORMAT) {
            return Err(ar.bad(format!(
                "not an lcorom ROM file (format is not \"{FORMAT}\")"
            )));
        }
        let version = value
            .get("format_version")
            .and_then(Value::as_u64)
            .ok_or_else(|| ar.bad("the metadata has no format_version"))?;
        if version > FORMAT_VERSION {
            return Err(ar.bad(format!(
                "format version {version} is newer than this lcorom reads ({FORMAT_VERSION}); upgrade lcorom"
            )));
        }
        Ok(Meta { value, ar })
    }

    fn num(&self, k: &str) -> Result<f64> {
        self.value
            .get(k)
            .and_then(Value::as_f64)
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                self.ar
                    .bad(format!("metadata field `{k}` is missing or not a number"))
            })
    }

    fn int(&self, k: &str) -> Result<usize> {
        self.value
            .get(k)
            .and_then(Value::as_u64)
            .and_then(|x| usize::try_from(x).ok())
            .ok_or_else(|| {
                self.ar
                    .bad(format!("metadata field `{k}` is missing or not an integer"))
            })
    }

    fn flag(&self, k: &str) -> Result<bool> {
        self.value
            .get(k)
            .and_then(Value::as_bool)
            .ok_or_else(|| self.ar.bad(format!("metadata field `{k}` is missing")))
    }

    fn text(&self, k: &str) -> Result<String> {
        self.value
            .get(k)
            .and_then(Value::as_str)
            .map(String::from)
            .ok_or_else(|| {
                self.ar
                    .bad(format!("metadata field `{k}` is missing or not text"))
            })
    }

    fn list(&self, k: &str) -> Result<&Vec<Value>> {
        self.value.get(k).and_then(Value::as_array).ok_or_else(|| {
            self.ar
                .bad(format!("metadata field `{k}` is missing or not a list"))
        })
    }

    fn strings(&self, k: &str) -> Result<Vec<String>> {
        self.list(k)?
            .iter()
            .map(|v| v.as_str().map(String::from))
            .collect::<Option<_>>()
            .ok_or_else(|| self.ar.bad(format!("metadata field `{k}` must list text")))
    }

    /// The build method, its steps as `Rom::build` accepts them: positive (the drop
    /// tolerance non-negative) and finite.
    fn method(&self) -> Result<Method> {
        let ar = self.ar;
        let m = self
            .value
            .get("method")
            .ok_or_else(|| ar.bad("metadata field `method` is missing"))?;
        match m.get("kind").and_then(Value::as_str) {
            Some("analytic") => Ok(Method::Analytic),
            Some("fd") => {
                let f = |k: &str, zero_ok: bool| {
                    let x = m
                        .get(k)
                        .and_then(Value::as_f64)
                        .ok_or_else(|| ar.bad(format!("method field `{k}` is missing")))?;
                    if x.is_finite() && (x > 0.0 || (zero_ok && x == 0.0)) {
                        Ok(x)
                    } else {
                        Err(ar.bad(format!(
                            "method field `{k}` must be {} and finite, got {x}",
                            if zero_ok { "non-negative" } else { "positive" }
                        )))
                    }
                };
                Ok(Method::FiniteDifference(FdOptions {
                    state: f("state_step", false)?,
                    param: f("param_step", false)?,
                    estimate_error: m
                        .get("estimate_error")
                        .and_then(Value::as_bool)
                        .ok_or_else(|| ar.bad("method field `estimate_error` is missing"))?,
                    drop_tolerance: f("drop_tolerance", true)?,
                    // Absent from files of builds without the step check.
                    step_tolerance: match m.get("step_tolerance") {
                        None => f64::INFINITY,
                        Some(_) => f("step_tolerance", false)?,
                    },
                }))
            }
            _ => Err(ar.bad("metadata field `method` has an unknown kind")),
        }
    }
}

/// The model held by the arrays of `ar`, every field checked.
fn parse(ar: Archive) -> Result<Rom> {
    let meta = Meta::new(&ar)?;
    let positive_u = meta.flag("positive_u")?;
    let u0 = meta.num("u0")?;
    if positive_u && u0 <= 0.0 {
        return Err(ar.bad(format!(
            "metadata field `u0` must be positive for this model (positive_u), got {u0}"
        )));
    }
    let (order, param_order) = (meta.int("order")?, meta.int("param_order")?);
    crate::rom::tensor::check_orders(order, param_order)
        .map_err(|e| ar.bad(format!("metadata field {e}")))?;
    let method = meta.method()?;
    let (modes, real, n) = parse_modes(&ar, &meta)?;
    let m = modes.eigenvalues.len();
    let coords = parse_coordinates(&ar, &meta, &real)?;
    let poly = parse_terms(&ar, m, coords.len(), order, param_order)?;
    let (_, gust_input) = ar.c64s("gust_input", &[Some(m)])?;
    let forcing = parse_forcing(&ar, &meta, m, n)?;
    let outputs = parse_outputs(&ar, &meta, n)?;
    let fd_error = if ar.arrays.contains_key("fd_error") {
        let (_, e) = ar.f64s("fd_error", &[Some(param_order + 1), Some(order + 1)])?;
        Some(e.chunks(order + 1).map(|c| c.to_vec()).collect())
    } else {
        None
    };
    let state_names = meta.strings("state_names")?;
    if state_names.len() != n {
        return Err(ar.bad(format!(
            "metadata lists {} state names for {n} states",
            state_names.len()
        )));
    }
    let residual_evals = meta.int("residual_evals")?;
    Ok(Rom::from_parts(Parts {
        u0,
        order,
        param_order,
        modes,
        coords,
        poly,
        gust_input,
        forcing,
        residual_evals,
        fd_error,
        method,
        state_names,
        outputs,
        positive_u,
        provenance: Provenance {
            model: meta.text("model")?,
            parameter: meta.text("parameter")?,
            version: meta.text("lcorom_version")?,
        },
    }))
}

/// The eigenvalues with their right and left vectors (checked as at a build), which modes
/// are real, and the number of states n.
fn parse_modes(ar: &Archive, meta: &Meta) -> Result<(Modes, Vec<bool>, usize)> {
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
    let real: Vec<bool> = meta
        .list("real")?
        .iter()
        .map(Value::as_bool)
        .collect::<Option<_>>()
        .ok_or_else(|| ar.bad("metadata field `real` must list booleans"))?;
    if real != modes.real() {
        return Err(ar.bad("metadata field `real` disagrees with the eigenvalues"));
    }
    Ok((modes, real, n))
}

/// The real coordinates (mode, scale) as the build lists them: x = Re(κ z_j) for each
/// mode j, then x = Re(κ' z_j) for a complex one.
fn parse_coordinates(ar: &Archive, meta: &Meta, real: &[bool]) -> Result<Vec<(usize, C64)>> {
    let m = real.len();
    let (shape, scales) = ar.c64s("coord_scales", &[None])?;
    let q = shape[0];
    let coord_modes: Vec<usize> = meta
        .list("coord_modes")?
        .iter()
        .map(|v| v.as_u64().map(|x| x as usize).filter(|&x| x < m))
        .collect::<Option<_>>()
        .ok_or_else(|| ar.bad("metadata field `coord_modes` must list mode indices"))?;
    let pattern: Vec<usize> = (0..m)
        .flat_map(|j| std::iter::repeat_n(j, if real[j] { 1 } else { 2 }))
        .collect();
    if coord_modes != pattern || q != pattern.len() {
        return Err(ar.bad("the real coordinates do not match the modes"));
    }
    Ok(coord_modes.into_iter().zip(scales).collect())
}

/// The polynomial's terms: monomials in the q real coordinates (sorted variable indices,
/// padded with −1, of degree at most `order`) with their coefficients in ū.
fn parse_terms(
    ar: &Archive,
    m: usize,
    q: usize,
    order: usize,
    param_order: usize,
) -> Result<ReducedPoly> {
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
    Ok(poly)
}

/// The forcing terms (rate, full-order weights, projected weights) of the initial
/// condition; decay rates of exp(−rate·τ): a negative rate would grow without bound.
fn parse_forcing(ar: &Archive, meta: &Meta, m: usize, n: usize) -> Result<Vec<Forcing>> {
    let rates: Vec<f64> = meta
        .list("forcing_rates")?
        .iter()
        .map(|v| v.as_f64().filter(|x| x.is_finite() && *x >= 0.0))
        .collect::<Option<_>>()
        .ok_or_else(|| {
            ar.bad("metadata field `forcing_rates` must list finite non-negative decay rates")
        })?;
    let nf = rates.len();
    let (_, fw) = ar.f64s("forcing_weights", &[Some(nf), Some(n)])?;
    let (_, fp) = ar.c64s("forcing_projected", &[Some(nf), Some(m)])?;
    Ok((0..nf)
        .map(|i| {
            (
                rates[i],
                fw[i * n..(i + 1) * n].to_vec(),
                fp[i * m..(i + 1) * m].to_vec(),
            )
        })
        .collect())
}

/// The named outputs, their weights on the n states kept where non-zero.
fn parse_outputs(ar: &Archive, meta: &Meta, n: usize) -> Result<Vec<Output>> {
    let output_names = meta.strings("outputs")?;
    let (_, ow) = ar.f64s("output_weights", &[Some(output_names.len()), Some(n)])?;
    Ok(output_names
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
        .collect())
}

impl Rom {
    /// Saves the model to `path` (see [`crate::rom::file`] for the format and the write
    /// protocol); atomic, and refused for a target that is not a regular file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        save(self, path.as_ref())
    }

    /// Loads a model saved by [`Rom::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<Rom> {
        load(path.as_ref())
    }

    /// The contents of the model's file, in memory (see [`to_bytes`]).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        to_bytes(self)
    }

    /// A model from the contents of its file (see [`from_bytes`]); `name` names it in errors.
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Rom> {
        from_bytes(bytes, name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::eigen::ModeSelector;
    use crate::models::aerofoil::{Aerofoil, AerofoilParams};
    use crate::rom::RomOptions;
    use std::io::Cursor;

    /// A small analytic ROM of the subcritical aerofoil (critical pair, K = `order`, p = 1);
    /// it has initial-condition forcing, so `forcing_rates` is not empty.
    fn small(order: usize) -> Rom {
        let af = Aerofoil::new(AerofoilParams {
            beta3: -3.0,
            beta5: 20.0,
            ..Default::default()
        })
        .unwrap();
        Rom::build(
            &af,
            6.2851,
            &[ModeSelector::Critical],
            RomOptions {
                order,
                param_order: 1,
                ..Default::default()
            },
        )
        .unwrap()
    }

    /// A scratch directory, removed with what it holds when dropped.
    struct Scratch(PathBuf);

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    impl std::ops::Deref for Scratch {
        type Target = std::path::Path;
        fn deref(&self) -> &std::path::Path {
            &self.0
        }
    }

    impl AsRef<std::path::Path> for Scratch {
        fn as_ref(&self) -> &std::path::Path {
            &self.0
        }
    }

    fn dir(test: &str) -> Scratch {
        let d = std::env::temp_dir().join(format!("lcorom-unit-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Scratch(d)
    }

    /// The names in `d`, sorted.
    fn listing(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    fn temps(d: &Path) -> Vec<String> {
        listing(d)
            .into_iter()
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    fn members(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
        let mut z = zip::ZipArchive::new(Cursor::new(bytes)).unwrap();
        (0..z.len())
            .map(|i| {
                let mut f = z.by_index(i).unwrap();
                let mut b = Vec::new();
                f.read_to_end(&mut b).unwrap();
                (f.name().to_string(), b)
            })
            .collect()
    }

    fn rezip(members: &[(String, Vec<u8>)]) -> Vec<u8> {
        let mut z = zip::ZipWriter::new(Cursor::new(Vec::new()));
        let o = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        for (name, b) in members {
            z.start_file(name.as_str(), o).unwrap();
            z.write_all(b).unwrap();
        }
        z.finish().unwrap().into_inner()
    }

    fn file_reason(r: Result<Rom>, name: &str) -> String {
        match r {
            Err(Error::File { path, reason }) => {
                assert_eq!(path, name);
                reason
            }
            other => panic!("expected a file error, got {other:?}"),
        }
    }

    fn is_path_error(r: &Result<impl std::fmt::Debug>, what: &str) -> bool {
        matches!(r, Err(Error::InvalidArgument { name, reason }) if name == "path" && reason.contains(what))
    }

    #[cfg(unix)]
    fn mkfifo(p: &Path) {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(p.as_os_str().as_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    }

    #[cfg(unix)]
    fn is_fifo(p: &Path) -> bool {
        use std::os::unix::fs::FileTypeExt;
        std::fs::symlink_metadata(p).unwrap().file_type().is_fifo()
    }

    /// Expected: the file `save` writes is exactly `to_bytes`, the same bytes for the same
    /// model every time; `load` and `from_bytes` give the original model (`==` on every
    /// field), and re-encoding the loaded model gives the same bytes again.
    #[test]
    fn memory_and_file_round_trips_are_bit_identical() {
        let d = dir("round-trip");
        let rom = small(3);
        assert!(!rom.forcing.is_empty());
        let bytes = rom.to_bytes().unwrap();
        assert_eq!(bytes, to_bytes(&rom).unwrap());
        let path = d.join("rom.npz");
        rom.save(&path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
        let from_file = Rom::load(&path).unwrap();
        let from_memory = Rom::from_bytes(&bytes, "pickle").unwrap();
        assert_eq!(from_file, rom);
        assert_eq!(from_memory, rom);
        assert_eq!(from_memory.to_bytes().unwrap(), bytes);
        assert_eq!(listing(&d), ["rom.npz"]);
    }

    /// Symbolic links planted at temporary names (and at the old `.NAME.PID.tmp`) are never
    /// followed or removed: the save draws other names, the files they point to keep their
    /// contents, and a regular file at a drawn name is left alone too.
    #[cfg(unix)]
    #[test]
    fn temporary_files_are_created_exclusively() {
        let d = dir("exclusive");
        let bytes = small(2).to_bytes().unwrap();
        let target = d.join("out.npz");
        let temp = |s: u64| d.join(format!(".out.npz.{s:016x}.tmp"));
        let victims: Vec<PathBuf> = (0..3).map(|i| d.join(format!("victim{i}"))).collect();
        for v in &victims {
            std::fs::write(v, b"victim").unwrap();
        }
        let old_style = d.join(format!(".out.npz.{}.tmp", std::process::id()));
        std::os::unix::fs::symlink(&victims[0], temp(1)).unwrap();
        std::os::unix::fs::symlink(&victims[1], temp(2)).unwrap();
        std::os::unix::fs::symlink(&victims[2], &old_style).unwrap();
        // A dangling link: O_CREAT would create its target, O_EXCL refuses the name.
        std::os::unix::fs::symlink(d.join("created-through-link"), temp(3)).unwrap();
        std::fs::write(temp(4), b"someone else's").unwrap();
        let mut drawn = [1u64, 2, 3, 4, 5].into_iter();
        write_atomic(&target, &bytes, &mut || drawn.next().unwrap()).unwrap();
        assert_eq!(drawn.next(), None, "names 1..4 were taken, 5 was used");
        assert_eq!(std::fs::read(&target).unwrap(), bytes);
        for v in &victims {
            assert_eq!(std::fs::read(v).unwrap(), b"victim");
        }
        for (link, to) in [
            (temp(1), &victims[0]),
            (temp(2), &victims[1]),
            (old_style.clone(), &victims[2]),
        ] {
            assert_eq!(&std::fs::read_link(link).unwrap(), to);
        }
        assert!(!d.join("created-through-link").exists());
        assert_eq!(std::fs::read(temp(4)).unwrap(), b"someone else's");
        assert!(!temp(5).exists());
        // The public save, with the old-style name planted, does not follow it either.
        small(3).save(&target).unwrap();
        assert_eq!(std::fs::read(&victims[2]).unwrap(), b"victim");
        assert_eq!(Rom::load(&target).unwrap(), small(3));
        // When every name drawn is taken, the save fails and changes nothing.
        let before = listing(&d);
        let r = write_atomic(&target, b"new", &mut || 1);
        assert!(matches!(r, Err(Error::Io { .. })), "{r:?}");
        assert_eq!(listing(&d), before);
        assert_eq!(Rom::load(&target).unwrap(), small(3));
    }

    /// A FIFO, a directory, a dangling link and a link to a FIFO are refused as `path`, and
    /// each is still what it was, with no temporary file beside it.
    #[cfg(unix)]
    #[test]
    fn non_regular_targets_are_refused_untouched() {
        let d = dir("non-regular");
        let rom = small(2);
        let fifo = d.join("fifo");
        mkfifo(&fifo);
        assert!(is_path_error(&rom.save(&fifo), "a FIFO"));
        assert!(is_fifo(&fifo));
        let sub = d.join("sub");
        std::fs::create_dir(&sub).unwrap();
        assert!(is_path_error(&rom.save(&sub), "a directory"));
        assert!(sub.is_dir() && listing(&sub).is_empty());
        let dangling = d.join("dangling");
        std::os::unix::fs::symlink(d.join("missing"), &dangling).unwrap();
        assert!(is_path_error(&rom.save(&dangling), "does not resolve"));
        assert!(!d.join("missing").exists());
        let to_fifo = d.join("to-fifo");
        std::os::unix::fs::symlink(&fifo, &to_fifo).unwrap();
        assert!(is_path_error(
            &rom.save(&to_fifo),
            "a symbolic link to a FIFO"
        ));
        assert!(is_fifo(&fifo));
        assert_eq!(std::fs::read_link(&to_fifo).unwrap(), fifo);
        assert!(temps(&d).is_empty());
    }

    /// A link is written through: the file it names is replaced (keeping its permissions)
    /// and the link still names it; the temporary file lived beside the file, not the link.
    #[cfg(unix)]
    #[test]
    fn symbolic_links_are_written_through() {
        use std::os::unix::fs::PermissionsExt;
        let d = dir("link");
        let (a, b) = (d.join("a"), d.join("b"));
        std::fs::create_dir_all(&a).unwrap();
        std::fs::create_dir_all(&b).unwrap();
        let real = b.join("real.npz");
        std::fs::write(&real, b"old").unwrap();
        std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o640)).unwrap();
        let link = a.join("link.npz");
        std::os::unix::fs::symlink("../b/real.npz", &link).unwrap();
        let rom = small(2);
        rom.save(&link).unwrap();
        assert_eq!(
            std::fs::read_link(&link).unwrap(),
            Path::new("../b/real.npz")
        );
        assert_eq!(Rom::load(&real).unwrap(), rom);
        let mode = std::fs::metadata(&real).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o640);
        assert_eq!(listing(&a), ["link.npz"]);
        assert_eq!(listing(&b), ["real.npz"]);
    }

    /// `load` refuses a FIFO, a directory and /dev/zero as `path` without opening them: the
    /// FIFO (which has no writer) would block an open for reading.
    #[cfg(unix)]
    #[test]
    fn load_refuses_non_regular_files_without_blocking() {
        let d = dir("load-non-regular");
        let fifo = d.join("fifo");
        mkfifo(&fifo);
        let (tx, rx) = std::sync::mpsc::channel();
        let (f, dd) = (fifo.clone(), d.to_path_buf());
        std::thread::spawn(move || {
            let r = [
                is_path_error(&load(&f), "a FIFO"),
                is_path_error(&load(&dd), "a directory"),
                is_path_error(&load(Path::new("/dev/zero")), "a character device"),
            ];
            tx.send(r).unwrap();
        });
        let r = rx
            .recv_timeout(std::time::Duration::from_secs(20))
            .expect("load blocked");
        assert_eq!(r, [true; 3]);
        assert!(matches!(load(&d.join("absent")), Err(Error::Io { .. })));
    }

    /// A member repeated under the same name is refused, although the zip reader would keep
    /// only one of them; the same archive with distinct names loads (control).
    #[test]
    fn repeated_members_are_refused() {
        let rom = small(2);
        let parts = members(&rom.to_bytes().unwrap());
        for twice in ["metadata.npy", "right.npy"] {
            let mut m = parts.clone();
            let copy = m.iter().find(|(n, _)| n == twice).unwrap().1.clone();
            // The same length, so that renaming in place keeps every offset.
            let other = format!("{}X.npy", &twice[..twice.len() - 5]);
            m.push((other.clone(), copy));
            let distinct = rezip(&m);
            assert_eq!(from_bytes(&distinct, "f").unwrap(), rom);
            let mut same = distinct.clone();
            let (from, to) = (other.as_bytes(), twice.as_bytes());
            let mut hits = 0;
            for i in 0..same.len() - from.len() {
                if &same[i..i + from.len()] == from {
                    same[i..i + from.len()].copy_from_slice(to);
                    hits += 1;
                }
            }
            assert_eq!(hits, 2, "local header and central directory");
            let reason = file_reason(from_bytes(&same, "f"), "f");
            assert!(
                reason.contains(&format!("`{twice}` more than once")),
                "{reason}"
            );
        }
    }

    /// A member marked as deflated (as `numpy.savez_compressed` writes them) is refused with
    /// advice, before its data is decompressed.
    #[test]
    fn compressed_members_are_refused_with_advice() {
        let bytes = small(2).to_bytes().unwrap();
        let mut z = zip::ZipArchive::new(Cursor::new(&bytes[..])).unwrap();
        let (local, central) = {
            let f = z.by_index(0).unwrap();
            (f.header_start() as usize, f.central_header_start() as usize)
        };
        let name = z.name_for_index(0).unwrap().to_string();
        let mut b = bytes.clone();
        b[local + 8..local + 10].copy_from_slice(&8u16.to_le_bytes());
        b[central + 10..central + 12].copy_from_slice(&8u16.to_le_bytes());
        let reason = file_reason(from_bytes(&b, "f"), "f");
        assert!(
            reason.contains(&format!("member `{name}` is compressed (deflate)"))
                && reason.contains("numpy.savez, not savez_compressed"),
            "{reason}"
        );
    }

    /// Metadata out of range is refused (negative or huge negative decay rates, whose
    /// exp(−rate·τ) grows without bound; u0 ≤ 0 for a positive-ū model; orders out of range;
    /// bad FD steps; coordinates in another order), while the unchanged record loads, and a
    /// large positive rate (a forcing that decays at once) loads and simulates finitely.
    #[test]
    fn metadata_out_of_range_is_refused() {
        let rom = small(2);
        let parts = members(&rom.to_bytes().unwrap());
        let meta: Value = {
            let ar = parse_archive(&rom.to_bytes().unwrap(), "f").unwrap();
            serde_json::from_str(&ar.text("metadata").unwrap()).unwrap()
        };
        let with = |edit: &dyn Fn(&mut Value)| -> Vec<u8> {
            let mut m = meta.clone();
            edit(&mut m);
            let mut p = parts.clone();
            p.iter_mut().find(|(n, _)| n == "metadata.npy").unwrap().1 =
                Array::Str(m.to_string()).npy();
            rezip(&p)
        };
        assert_eq!(from_bytes(&with(&|_| {}), "f").unwrap(), rom);
        let nf = meta["forcing_rates"].as_array().unwrap().len();
        assert!(nf > 0);
        let rates = |r: f64| -> Vec<u8> { with(&move |m| m["forcing_rates"][0] = json!(r)) };
        let fd = |k: &'static str, x: f64| {
            with(&move |m| {
                m["method"] = json!({"kind": "fd", "state_step": 0.2, "param_step": 0.003,
                                     "estimate_error": false, "drop_tolerance": 10.0});
                m["method"][k] = json!(x);
            })
        };
        assert!(meta["positive_u"].as_bool().unwrap());
        let cases: Vec<(&str, Vec<u8>, &str)> = vec![
            ("rate -1e308", rates(-1e308), "forcing_rates"),
            ("rate -1", rates(-1.0), "forcing_rates"),
            (
                "u0 0",
                with(&|m| m["u0"] = json!(0.0)),
                "`u0` must be positive",
            ),
            ("u0 -1e308", with(&|m| m["u0"] = json!(-1e308)), "`u0`"),
            ("order 7", with(&|m| m["order"] = json!(7)), "order"),
            ("order 0", with(&|m| m["order"] = json!(0)), "order"),
            (
                "param_order 4",
                with(&|m| m["param_order"] = json!(4)),
                "param_order",
            ),
            ("state step 0", fd("state_step", 0.0), "state_step"),
            ("param step -1", fd("param_step", -1.0), "param_step"),
            (
                "drop tolerance -1",
                fd("drop_tolerance", -1.0),
                "drop_tolerance",
            ),
            (
                "coordinates swapped",
                with(&|m| m["coord_modes"] = json!([0, 0, 0])),
                "real coordinates",
            ),
        ];
        for (label, bytes, phrase) in cases {
            let reason = file_reason(from_bytes(&bytes, "f"), "f");
            assert!(reason.contains(phrase), "{label}: {reason}");
        }
        // Valid FD provenance loads (control of the FD cases).
        assert!(from_bytes(&fd("drop_tolerance", 0.0), "f").is_ok());
        for r in [0.0, 1e308] {
            let big = from_bytes(&rates(r), "f").unwrap();
            assert_eq!(big.forcing[0].0, r);
            let mut w0 = vec![0.0; big.n()];
            w0[0] = 0.1;
            let (tr, _) = big
                .simulate(&crate::integrate::simulation::Simulation::new(
                    6.0, 5.0, &w0,
                ))
                .unwrap();
            assert!(tr.y.iter().all(|y| y.is_finite()));
        }
    }

    /// Failed saves leave no temporary file: a parent that is a file, a target replaced by
    /// a directory while the save runs (the rename fails after the temporary file was
    /// written), and, for a user without root's override, a read-only directory.
    #[cfg(unix)]
    #[test]
    fn failed_saves_leave_no_temporary_file() {
        use std::os::unix::fs::PermissionsExt;
        let d = dir("failed");
        let rom = small(2);
        let bytes = rom.to_bytes().unwrap();
        std::fs::write(d.join("plain"), b"x").unwrap();
        let r = rom.save(d.join("plain").join("x.npz"));
        assert!(matches!(r, Err(Error::Io { .. })), "{r:?}");
        assert_eq!(listing(&d), ["plain"]);
        let target = d.join("racy.npz");
        let mut created = false;
        let r = write_atomic(&target, &bytes, &mut || {
            // Another process makes a directory of the target after it was checked.
            std::fs::create_dir(&target).unwrap();
            created = true;
            7
        });
        assert!(created && matches!(r, Err(Error::Io { .. })), "{r:?}");
        assert!(target.is_dir());
        assert_eq!(listing(&d), ["plain", "racy.npz"]);
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            let ro = d.join("ro");
            std::fs::create_dir(&ro).unwrap();
            std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
            let r = rom.save(ro.join("x.npz"));
            std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
            assert!(matches!(r, Err(Error::Io { .. })), "{r:?}");
            assert!(listing(&ro).is_empty());
        }
    }

    /// 8 threads saving two different models to one path 10 times each: every save
    /// succeeds, and the file is then exactly one of the two archives, with no temporary
    /// file left.
    #[test]
    fn concurrent_saves_leave_one_complete_file() {
        let d = dir("concurrent");
        let path = d.join("shared.npz");
        let roms = [small(2), small(3)];
        let bytes: Vec<Vec<u8>> = roms.iter().map(|r| r.to_bytes().unwrap()).collect();
        assert_ne!(bytes[0], bytes[1]);
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..8)
                .map(|t| {
                    let (rom, path) = (&roms[t % 2], &path);
                    s.spawn(move || (0..10).map(|_| rom.save(path)).collect::<Vec<_>>())
                })
                .collect();
            for h in handles {
                for r in h.join().unwrap() {
                    r.unwrap();
                }
            }
        });
        let last = std::fs::read(&path).unwrap();
        assert!(last == bytes[0] || last == bytes[1]);
        assert!(roms.contains(&Rom::load(&path).unwrap()));
        assert_eq!(listing(&d), ["shared.npz"]);
    }
}
