//! Hostile and mistaken inputs through the CLI: every one gets a clear error (exit code 1, never
//! a panic's 101 or an abort's 134), in bounded time and memory, and leaves no file behind.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use faer::Mat;
use mlcur_train::SampleSet;
use mlcur_train::data::{self, npy};

mod common;
use common::npy_raw;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mlcur-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A fresh empty folder.
fn folder(name: &str) -> PathBuf {
    let d = tmp(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn listing(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Runs the CLI with a watchdog: a run past 60 s is a hang. `ulimit_kib` bounds its address
/// space (through the shell's `ulimit -v`), so an allocation past it aborts the process.
fn run_limited(args: &[&str], ulimit_kib: Option<u64>) -> Output {
    let bin = env!("CARGO_BIN_EXE_mlcur-train");
    let mut cmd = match ulimit_kib {
        Some(k) => {
            let mut c = Command::new("sh");
            c.arg("-c").arg(format!("ulimit -v {k}; exec \"$0\" \"$@\"")).arg(bin).args(args);
            c
        }
        None => {
            let mut c = Command::new(bin);
            c.args(args);
            c
        }
    };
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("{args:?} hangs (killed after 60 s)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

/// Fails cleanly (exit code 1) with a message holding every one of `words`.
fn refused(args: &[&str], words: &[&str]) -> String {
    refused_limited(args, words, None)
}

fn refused_limited(args: &[&str], words: &[&str], ulimit_kib: Option<u64>) -> String {
    let out = run_limited(args, ulimit_kib);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{args:?}: exit {:?}: {t}", out.status);
    for w in words {
        assert!(t.contains(w), "{args:?}: no '{w}' in: {t}");
    }
    t
}

/// A small valid sample set (C = 1, W = 2) and a model fitted to it.
fn model(name: &str, unconditional: bool) -> (PathBuf, PathBuf) {
    let set = tmp(&format!("{name}.npz"));
    let c = Mat::from_fn(40, 1, |i, _| i as f64 / 40.0);
    let w = Mat::from_fn(40, 2, |i, j| (i % 2) as f64 + j as f64 * c[(i, 0)]);
    std::fs::write(&set, SampleSet { contexts: c, samples: w }.to_npz_bytes()).unwrap();
    let m = tmp(&format!("{name}.mlcur"));
    let mut args = vec!["fit", "--samples", set.to_str().unwrap(), "-k", "2", "-q"];
    args.extend(["--out", m.to_str().unwrap()]);
    if unconditional {
        args.push("--unconditional");
    }
    let out = run_limited(&args, None);
    assert!(out.status.success(), "{}", text(&out));
    (set, m)
}

#[test]
fn empty_arrays_with_huge_dimensions_are_refused_at_once() {
    let (_, m) = model("empty", false);
    let (_, m0) = model("empty0", true);
    let dir = folder("empty-out");
    let out = dir.join("p.npy");
    for (model, shape) in [(&m, "(0, 4611686018427387904)"), (&m0, "(1000000000000, 0)")] {
        let ctx = tmp("empty-contexts.npy");
        std::fs::write(&ctx, npy_raw("<f8", false, shape, &[])).unwrap();
        let started = Instant::now();
        refused(
            &[
                "predict",
                "--model",
                model.to_str().unwrap(),
                "--contexts",
                ctx.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            &["empty array", "holds nothing"],
        );
        assert!(started.elapsed() < Duration::from_secs(20), "{shape}: slow refusal");
        // The same file as training data.
        let set = tmp("empty-set.npz");
        let bytes = npy::npz_bytes(&[("samples", 2, 1, &[1.0, 2.0])]);
        let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let stored = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        zip.start_file("contexts.npy", stored).unwrap();
        zip.write_all(&npy_raw("<f8", false, shape, &[])).unwrap();
        let mut archive = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
        zip.raw_copy_file(archive.by_name("samples.npy").unwrap()).unwrap();
        std::fs::write(&set, zip.finish().unwrap().into_inner()).unwrap();
        let model_out = dir.join("m.mlcur");
        refused(
            &["fit", "--samples", set.to_str().unwrap(), "--out", model_out.to_str().unwrap()],
            &["empty array"],
        );
    }
    assert!(listing(&dir).is_empty(), "{:?}", listing(&dir));
}

/// An .npz whose `samples` entry deflates `bytes` zeros behind a consistent header: a small file
/// that inflates to `bytes`.
fn zip_bomb(path: &Path, rows: u64) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let deflated = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .compression_level(Some(1))
        .large_file(true);
    zip.start_file("contexts.npy", deflated).unwrap();
    zip.write_all(&npy::npy_bytes(2, 1, &[0.0, 1.0])).unwrap();
    zip.start_file("samples.npy", deflated).unwrap();
    zip.write_all(&npy_raw("<f8", false, &format!("({rows}, 2)"), &[])).unwrap();
    let zeros = vec![0u8; 1 << 20];
    let mut left = rows * 16;
    while left > 0 {
        let n = left.min(zeros.len() as u64) as usize;
        zip.write_all(&zeros[..n]).unwrap();
        left -= n as u64;
    }
    zip.finish().unwrap();
}

#[test]
fn a_zip_bomb_is_refused_before_it_inflates_with_memory_bounded() {
    let bomb = tmp("bomb.npz");
    // 256 MiB of zeros in a file of a few hundred KiB.
    zip_bomb(&bomb, 1 << 24);
    assert!(std::fs::metadata(&bomb).unwrap().len() < 4 << 20);
    let dir = folder("bomb-out");
    let out = dir.join("m.mlcur");
    // Under an address-space limit below the inflated size: inflating would abort the process.
    refused_limited(
        &[
            "fit",
            "--samples",
            bomb.to_str().unwrap(),
            "--max-memory",
            "64M",
            "--out",
            out.to_str().unwrap(),
        ],
        &["array 'samples'", "needs an estimated 512.0 MiB", "memory limit is 64.0 MiB"],
        Some(300 << 10),
    );
    assert!(listing(&dir).is_empty());
    // A zip entry that declares fewer bytes than its header's shape needs is truncated.
    let lying = tmp("lying.npz");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&lying).unwrap());
    let stored =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("contexts.npy", stored).unwrap();
    zip.write_all(&npy::npy_bytes(2, 1, &[0.0, 1.0])).unwrap();
    zip.start_file("samples.npy", stored).unwrap();
    zip.write_all(&npy_raw("<f8", false, "(20, 2)", &[0; 64])).unwrap();
    zip.finish().unwrap();
    refused(
        &["fit", "--samples", lying.to_str().unwrap(), "--out", out.to_str().unwrap()],
        &["needs 320 bytes of data"],
    );
}

#[test]
fn fits_too_large_for_memory_are_refused_with_the_estimate() {
    let dir = folder("wide");
    let contexts = dir.join("c.csv");
    let samples = dir.join("w.csv");
    std::fs::write(&contexts, "0\n1\n").unwrap();
    let row = vec!["0.5"; 1_000_000].join(",");
    std::fs::write(&samples, format!("{row}\n{row}\n")).unwrap();
    let out = dir.join("m.mlcur");
    let (c, w, o) = (contexts.to_str().unwrap(), samples.to_str().unwrap(), out.to_str().unwrap());
    for extra in [&[][..], &["--no-covariance"][..], &["--method", "em"][..]] {
        let mut args = vec!["fit", "--contexts-csv", c, "--samples-csv", w, "-k", "1", "--out", o];
        args.extend_from_slice(extra);
        refused_limited(&args, &["W = 1000000", "needs an estimated", "TiB"], Some(2 << 20));
    }
    assert_eq!(listing(&dir), ["c.csv", "w.csv"]);
}

#[test]
fn flag_values_past_their_bounds_name_the_bound() {
    let (set, _) = model("bounds", false);
    let s = set.to_str().unwrap();
    let out = tmp("bounds-out.mlcur");
    let o = out.to_str().unwrap();
    refused(
        &["fit", "--samples", s, "--n-init", "18446744073709551615", "--out", o],
        &["at most 10000"],
    );
    refused(&["fit", "--samples", s, "-k", "100000", "--out", o], &["at most 10000"]);
    refused(&["fit", "--samples", s, "--max-iter", "1000000000", "--out", o], &["at most 1000000"]);
    refused(&["fit", "--samples", s, "--n-eff", "1e-320", "--out", o], &["too small"]);
    let demos = tmp("bounds-demos.npz");
    let demo = |v: f64| mlcur_train::Demonstration {
        trajectory: Mat::from_fn(30, 2, |t, j| v + 0.01 * (t * (j + 1)) as f64),
        timestamps: None,
        context: vec![v],
    };
    std::fs::write(&demos, data::demos_to_npz_bytes(&[demo(0.0), demo(1.0), demo(2.0)])).unwrap();
    let d = demos.to_str().unwrap();
    for basis in ["100000", "1000000000000"] {
        refused(&["fit", "--demos", d, "--basis", basis, "--out", o], &["at most 1000"]);
    }
    // A bad sample period fails before any fitting.
    let started = Instant::now();
    refused(
        &["fit", "--demos", d, "-k", "1", "--sample-period", "nan", "--out", o],
        &["sample-period", "finite"],
    );
    assert!(started.elapsed() < Duration::from_secs(20));
    assert!(!out.exists());
}

/// Writes demonstrations by hand: `lengths` and `timestamps` as given.
fn demos_raw(path: &Path, rows: usize, lengths: &[f64], stamps: Option<&[f64]>) {
    let traj: Vec<f64> = (0..rows).map(|i| i as f64 * 0.01).collect();
    let contexts: Vec<f64> = (0..lengths.len()).map(|i| i as f64).collect();
    let mut arrays: Vec<(&str, usize, usize, &[f64])> = vec![
        ("trajectories", rows, 1, &traj),
        ("lengths", lengths.len(), 1, lengths),
        ("contexts", lengths.len(), 1, &contexts),
    ];
    if let Some(s) = stamps {
        arrays.push(("timestamps", s.len(), 1, s));
    }
    std::fs::write(path, npy::npz_bytes(&arrays)).unwrap();
}

#[test]
fn demonstration_lengths_and_timestamps_are_checked_not_trusted() {
    let out = tmp("lengths-out.mlcur");
    let o = out.to_str().unwrap();
    let d = tmp("lengths.npz");
    demos_raw(&d, 4, &[1.0, 1e30], None);
    refused(&["fit", "--demos", d.to_str().unwrap(), "--out", o], &["lengths sum past"]);
    let mut stamps: Vec<f64> = (0..20).map(f64::from).collect();
    stamps[7] = f64::NAN;
    demos_raw(&d, 20, &[10.0, 10.0], Some(&stamps));
    refused(&["fit", "--demos", d.to_str().unwrap(), "--out", o], &["timestamps", "NaN"]);
    assert!(!out.exists());
}

#[test]
fn a_killed_write_leaves_the_old_file_or_the_new_one_and_nothing_else() {
    let (_, m) = model("kill", false);
    let dir = folder("kill-out");
    let contexts = dir.join("c.csv");
    let rows: String = (0..200_000).map(|i| format!("{}\n", (i % 97) as f64 / 97.0)).collect();
    std::fs::write(&contexts, rows).unwrap();
    let out = dir.join("p.npy");
    std::fs::write(&out, npy::npy_bytes(1, 2, &[1.0, 2.0])).unwrap();
    let bin = env!("CARGO_BIN_EXE_mlcur-train");
    let args =
        ["predict", "--model", m.to_str().unwrap(), "--contexts", contexts.to_str().unwrap()];
    // How long a whole run takes, to spread the kills over it.
    let started = Instant::now();
    let full = Command::new(bin).args(args).args(["--out", out.to_str().unwrap()]).output();
    assert!(full.unwrap().status.success());
    let whole = started.elapsed();
    for i in 0..20u32 {
        let mut child = Command::new(bin)
            .args(args)
            .args(["--out", out.to_str().unwrap()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(whole * i / 20 + whole / 2 * (i % 2));
        let _ = child.kill();
        let _ = child.wait();
        assert_eq!(listing(&dir), ["c.csv", "p.npy"], "kill {i}");
        let a = npy::read_npy_file(&out).unwrap_or_else(|e| panic!("kill {i}: {e}"));
        assert!(a.shape == [1, 2] || a.shape == [200_000, 2], "kill {i}: {:?}", a.shape);
    }
}

#[test]
fn a_typo_in_the_first_csv_row_is_an_error_not_a_header() {
    let (_, m) = model("typo", false);
    let ctx = tmp("typo.csv");
    std::fs::write(&ctx, "0.1x\n0.2\n0.3\n").unwrap();
    let out = tmp("typo-out.csv");
    let _ = std::fs::remove_file(&out);
    let (m, c, o) = (m.to_str().unwrap(), ctx.to_str().unwrap(), out.to_str().unwrap());
    let predict = ["predict", "--model", m, "--contexts", c, "--out", o];
    refused(&predict, &["line 1, column 1: '0.1x' is not a number"]);
    // A row of names is still a header.
    std::fs::write(&ctx, "c\n0.1\n0.2\n").unwrap();
    let ok = run_limited(&predict, None);
    assert!(ok.status.success(), "{}", text(&ok));
    assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 2);
}

#[test]
fn a_decode_error_prints_its_cause_once() {
    let (_, m) = model("once", false);
    let mut bytes = std::fs::read(&m).unwrap();
    // A flipped checksum byte: the decoder's reason must appear once, not once more as the
    // error's source.
    let last = bytes.len() - 1;
    bytes[last] ^= 0xff;
    let bad = tmp("once-bad.mlcur");
    std::fs::write(&bad, &bytes).unwrap();
    let t = refused(&["inspect", bad.to_str().unwrap()], &["once-bad.mlcur"]);
    let line = t.lines().find(|l| l.starts_with("error:")).unwrap();
    let cause = line.rsplit(": ").next().unwrap();
    assert_eq!(line.matches(cause).count(), 1, "{line}");
}
