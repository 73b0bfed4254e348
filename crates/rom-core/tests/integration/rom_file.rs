//! ROM files: a saved and loaded model is the same model, bit for bit; damaged and foreign
//! files are refused with an error that names the file.

use rom_core::integrate::simulation::Simulation;
use rom_core::linalg::eigen::ModeSelector;
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::tensor::FdOptions;
use rom_core::rom::{Method, Rom, RomOptions};
use rom_core::{Aerofoil, AerofoilParams, Error, Gust};
use std::io::Write;
use std::path::PathBuf;

fn subcritical() -> Aerofoil {
    Aerofoil::new(AerofoilParams {
        beta3: -3.0,
        beta5: 20.0,
        ..Default::default()
    })
    .unwrap()
}

fn rom(method: Method) -> Rom {
    let modes = [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ModeSelector::Near(C64::new(-0.1393, 0.0)),
    ];
    Rom::build(
        &subcritical(),
        6.2851,
        &modes,
        RomOptions {
            order: 5,
            param_order: 3,
            method,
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
    let d = std::env::temp_dir().join(format!("lcorom-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

fn trajectory(r: &Rom) -> Vec<f64> {
    let mut w0 = vec![0.0; 10];
    w0[1] = 0.1;
    let gust = Gust::one_minus_cosine(0.05, 20.0, 10.0).unwrap();
    let t: Vec<f64> = (0..=400).map(|k| k as f64 * 0.5).collect();
    let (tr, z) = r
        .simulate(&Simulation::new(6.5, 200.0, &w0).gust(&gust).t_eval(&t))
        .unwrap();
    tr.y.into_iter()
        .chain(z.into_iter().flat_map(|c| [c.re, c.im]))
        .collect()
}

/// Expected: the original model itself. Equality is exact (`==` on every field and on the
/// f64 bits of a whole gust response), for analytic and FD builds with error estimates.
#[test]
fn round_trip_is_bit_identical() {
    let d = dir("round-trip");
    for (name, method) in [
        ("analytic", Method::Analytic),
        (
            "fd",
            Method::FiniteDifference(FdOptions {
                estimate_error: true,
                ..Default::default()
            }),
        ),
    ] {
        let original = rom(method);
        let path = d.join(format!("{name}.npz"));
        original.save(&path).unwrap();
        let loaded = Rom::load(&path).unwrap();
        assert_eq!(loaded, original, "{name}");
        let (a, b) = (trajectory(&original), trajectory(&loaded));
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        // No temporary file is left beside it.
        let leftovers: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
    }
}

fn file_error(path: &std::path::Path) -> String {
    match Rom::load(path) {
        Err(Error::File { path: p, reason }) => {
            assert_eq!(p, path.display().to_string());
            reason
        }
        other => panic!("{}: expected a file error, got {other:?}", path.display()),
    }
}

/// Zip members of a saved file, as (name, bytes), to rebuild damaged variants.
fn members(path: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    use std::io::Read;
    let mut z = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).unwrap();
            let mut b = Vec::new();
            f.read_to_end(&mut b).unwrap();
            (f.name().to_string(), b)
        })
        .collect()
}

fn write_members(path: &std::path::Path, members: &[(String, Vec<u8>)]) {
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let o =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, b) in members {
        z.start_file(name.as_str(), o).unwrap();
        z.write_all(b).unwrap();
    }
    z.finish().unwrap();
}

/// Each damaged or foreign file is refused with `Error::File` naming the file and saying
/// what is wrong (the expected phrase is part of each case).
#[test]
fn damaged_and_foreign_files_are_refused() {
    let d = dir("damaged");
    let good = d.join("good.npz");
    rom(Method::Analytic).save(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let parts = members(&good);
    let edit = |name: &str, f: &dyn Fn(&mut Vec<u8>)| -> Vec<(String, Vec<u8>)> {
        parts
            .iter()
            .map(|(n, b)| {
                let mut b = b.clone();
                if n == name {
                    f(&mut b);
                }
                (n.clone(), b)
            })
            .collect()
    };
    let without = |name: &str| -> Vec<(String, Vec<u8>)> {
        parts.iter().filter(|(n, _)| n != name).cloned().collect()
    };
    let meta_with = |from: &str, to: &str| {
        edit("metadata.npy", &|b| {
            // The metadata is UTF-32: replace within the decoded text, then re-encode.
            let start = b.iter().position(|&c| c == b'\n').unwrap() + 1;
            let text: String = b[start..]
                .chunks(4)
                .map(|c| char::from_u32(u32::from_le_bytes(c.try_into().unwrap())).unwrap())
                .collect();
            assert!(text.contains(from), "{from}");
            let new = text.replace(from, to);
            assert_eq!(new.chars().count(), text.chars().count());
            b.truncate(start);
            b.extend(new.chars().flat_map(|c| (c as u32).to_le_bytes()));
        })
    };
    // (name, how the file is damaged, what the error says)
    type Case<'a> = (&'a str, Box<dyn Fn(&std::path::Path) + 'a>, &'a str);
    let cases: Vec<Case> = vec![
        (
            "truncated",
            Box::new(|p| std::fs::write(p, &bytes[..bytes.len() / 2]).unwrap()),
            "not a readable .npz",
        ),
        (
            "empty",
            Box::new(|p| std::fs::write(p, b"").unwrap()),
            "not a readable .npz",
        ),
        (
            "text",
            Box::new(|p| std::fs::write(p, b"u0 = 6.28\n").unwrap()),
            "not a readable .npz",
        ),
        (
            "flipped byte",
            Box::new(|p| {
                let mut b = bytes.clone();
                let i = b.len() / 3;
                b[i] ^= 0x40;
                std::fs::write(p, b).unwrap()
            }),
            "damaged",
        ),
        (
            "foreign npz",
            Box::new(|p| {
                write_members(p, &[("x.npy".to_string(), parts[1].1.clone())]);
            }),
            "array `metadata` is missing",
        ),
        (
            "other format",
            Box::new(|p| write_members(p, &meta_with("lcorom-rom", "lcorom-xyz"))),
            "not an lcorom ROM file",
        ),
        (
            "newer version",
            Box::new(|p| {
                write_members(
                    p,
                    &meta_with("\"format_version\":1", "\"format_version\":9"),
                )
            }),
            "newer",
        ),
        (
            "missing array",
            Box::new(|p| write_members(p, &without("coefficients.npy"))),
            "array `coefficients` is missing",
        ),
        (
            "wrong dtype",
            Box::new(|p| {
                write_members(
                    p,
                    &edit("gust_input.npy", &|b| {
                        let i = b.windows(4).position(|w| w == b"<c16").unwrap();
                        b[i..i + 4].copy_from_slice(b"<f16");
                    }),
                )
            }),
            "dtype",
        ),
        (
            "short data",
            Box::new(|p| {
                write_members(
                    p,
                    &edit("right.npy", &|b| {
                        b.truncate(b.len() - 16);
                    }),
                )
            }),
            "bytes",
        ),
        (
            "not biorthonormal",
            Box::new(|p| {
                write_members(
                    p,
                    &edit("left.npy", &|b| {
                        // Scale the first entry's real part: Ψᴴ Φ ≠ I.
                        let start = b.iter().position(|&c| c == b'\n').unwrap() + 1;
                        let x = f64::from_le_bytes(b[start..start + 8].try_into().unwrap());
                        let y = if x == 0.0 { 0.5 } else { 1.5 * x };
                        b[start..start + 8].copy_from_slice(&y.to_le_bytes());
                    }),
                )
            }),
            "biorthonormal",
        ),
        (
            "non-finite coefficient",
            Box::new(|p| {
                write_members(
                    p,
                    &edit("coefficients.npy", &|b| {
                        let start = b.iter().position(|&c| c == b'\n').unwrap() + 1;
                        b[start..start + 8].copy_from_slice(&f64::NAN.to_le_bytes());
                    }),
                )
            }),
            "non-finite",
        ),
    ];
    assert!(cases.len() >= 10);
    for (label, make, phrase) in cases {
        let p = d.join(format!("{}.npz", label.replace(' ', "_")));
        make(&p);
        let reason = file_error(&p);
        assert!(
            reason.contains(phrase),
            "{label}: reason {reason:?} lacks {phrase:?}"
        );
    }
    // A missing file is an I/O error, not a format error.
    assert!(matches!(
        Rom::load(d.join("absent.npz")),
        Err(Error::Io { .. })
    ));
    // A write that cannot succeed leaves nothing behind.
    let r = rom(Method::Analytic);
    assert!(matches!(
        r.save(d.join("no-such-dir").join("x.npz")),
        Err(Error::Io { .. })
    ));
}
