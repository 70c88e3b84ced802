//! Data readers: numpy and CSV files as numpy and editors write them, and errors that name the
//! file, the array and the row.

use std::path::{Path, PathBuf};

use mlcur_train::data::{self, csv, npy};
use mlcur_train::{SampleSet, TrainError};

mod common;
use common::npy_raw;

fn p() -> &'static Path {
    Path::new("x.npy")
}

fn message(e: TrainError) -> String {
    e.to_string()
}

#[test]
fn npy_dtypes_and_orders() {
    let f32s: Vec<u8> =
        [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    let a = npy::read_npy_bytes(&npy_raw("<f4", false, "(2, 3)", &f32s), p(), "a").unwrap();
    assert_eq!((a.shape.clone(), a.data.clone()), (vec![2, 3], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
    // Fortran order: stored column by column, read back row-major.
    let f = npy::read_npy_bytes(&npy_raw("<f4", true, "(2, 3)", &f32s), p(), "a").unwrap();
    assert_eq!(f.data, vec![1.0, 3.0, 5.0, 2.0, 4.0, 6.0]);
    let ints: Vec<u8> = [7i64, -2].iter().flat_map(|v| v.to_le_bytes()).collect();
    assert_eq!(
        npy::read_npy_bytes(&npy_raw("<i8", false, "(2,)", &ints), p(), "a").unwrap().data,
        vec![7.0, -2.0]
    );
    let be: Vec<u8> = [0.5f64].iter().flat_map(|v| v.to_be_bytes()).collect();
    assert_eq!(
        npy::read_npy_bytes(&npy_raw(">f8", false, "(1,)", &be), p(), "a").unwrap().data,
        vec![0.5]
    );
    // Round trip of what mlcur-train writes.
    let out = npy::npy_bytes(2, 2, &[1.5, -2.0, 3.25, 4.0]);
    assert_eq!(npy::read_npy_bytes(&out, p(), "a").unwrap().data, vec![1.5, -2.0, 3.25, 4.0]);
}

#[test]
fn npy_errors_name_the_problem() {
    let e = message(npy::read_npy_bytes(b"hello", p(), "contexts").unwrap_err());
    assert!(
        e.contains("x.npy") && e.contains("array 'contexts'") && e.contains("not a valid .npy"),
        "{e}"
    );
    let lying = npy_raw("<f8", false, "(1000000000, 1000)", &[0; 16]);
    let e = message(npy::read_npy_bytes(&lying, p(), "samples").unwrap_err());
    assert!(e.contains("header claims 1000000000000 values"), "{e}");
    let short = npy_raw("<f8", false, "(4,)", &[0; 16]);
    let e = message(npy::read_npy_bytes(&short, p(), "samples").unwrap_err());
    assert!(e.contains("samples"), "{e}");
    let strings = npy_raw("|S3", false, "(2,)", b"abcdef");
    let e = message(npy::read_npy_bytes(&strings, p(), "samples").unwrap_err());
    assert!(e.contains("|S3") && e.contains("float64, float32") && e.contains("integer"), "{e}");
    // Every integer width is read, unsigned ones included.
    let bytes = npy_raw("|u1", false, "(3,)", &[0, 7, 255]);
    assert_eq!(npy::read_npy_bytes(&bytes, p(), "a").unwrap().data, vec![0.0, 7.0, 255.0]);
    let cube = npy::Array { shape: vec![2, 2, 2], data: vec![0.0; 8] };
    assert!(message(cube.into_matrix(p(), "samples").unwrap_err()).contains("expected 2-D"));
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mlcur-readers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn sample_sets_check_shapes_and_values() {
    let path = tmp("bad.npz");
    std::fs::write(
        &path,
        npy::npz_bytes(&[("contexts", 3, 1, &[0.0, 1.0, 2.0]), ("samples", 2, 1, &[0.0, 1.0])]),
    )
    .unwrap();
    let e = message(SampleSet::from_npz(&path, "contexts", "samples").unwrap_err());
    assert!(e.contains("3 contexts but 2 samples"), "{e}");
    std::fs::write(
        &path,
        npy::npz_bytes(&[
            ("contexts", 2, 1, &[0.0, 1.0]),
            ("samples", 2, 1, &[0.0, f64::INFINITY]),
        ]),
    )
    .unwrap();
    let e = message(SampleSet::from_npz(&path, "contexts", "samples").unwrap_err());
    assert!(e.contains("bad.npz") && e.contains("samples: row 1, column 0 is inf"), "{e}");
    std::fs::write(&path, b"").unwrap();
    assert!(
        message(SampleSet::from_npz(&path, "contexts", "samples").unwrap_err())
            .contains("not an .npz archive")
    );
    let e = message(SampleSet::from_npz(&tmp("missing.npz"), "contexts", "samples").unwrap_err());
    assert!(e.contains("missing.npz"), "{e}");
}

#[test]
fn csv_tables() {
    let t = csv::parse_table(b"t,q0,q1\n0,1,2\n0.5,3,4\n\n1,5,6\n", p()).unwrap();
    assert_eq!(t.header.as_deref(), Some(&["t".to_string(), "q0".into(), "q1".into()][..]));
    assert_eq!((t.rows(), t.cols), (3, 3));
    let e = message(csv::parse_table(b"1,2\n3\n", p()).unwrap_err());
    assert!(e.contains("line 2 has 1 columns, earlier rows have 2"), "{e}");
    let e = message(csv::parse_table(b"1,2\n3,x\n", p()).unwrap_err());
    assert!(e.contains("line 2, column 2: 'x' is not a number"), "{e}");
    assert!(message(csv::parse_table(b"", p()).unwrap_err()).contains("no data rows"));
}

#[test]
fn csv_demonstration_folders() {
    let dir = tmp("demos");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("contexts.csv"), "c0,c1\n0.1,0.2\n0.3,0.4\n").unwrap();
    std::fs::write(dir.join("demo_000.csv"), "time,j0\n0,1\n0.1,2\n0.2,3\n").unwrap();
    std::fs::write(dir.join("demo_001.csv"), "time,j0\n0,1\n0.2,2\n").unwrap();
    let demos = data::demos_from_csv_dir(&dir).unwrap();
    assert_eq!(demos.len(), 2);
    assert_eq!(demos[0].timestamps.as_deref(), Some(&[0.0, 0.1, 0.2][..]));
    assert_eq!((demos[1].trajectory.nrows(), demos[1].trajectory.ncols()), (2, 1));
    assert_eq!(demos[1].context, vec![0.3, 0.4]);
    std::fs::write(dir.join("demo_001.csv"), "time,j0\n0,1\n0,2\n").unwrap();
    let e = message(data::demos_from_csv_dir(&dir).unwrap_err());
    assert!(e.contains("demonstration 1: timestamps must increase (row 1)"), "{e}");
    std::fs::remove_file(dir.join("demo_001.csv")).unwrap();
    let e = message(data::demos_from_csv_dir(&dir).unwrap_err());
    assert!(e.contains("2 contexts but 1 demonstration files"), "{e}");
}

#[test]
fn npy_header_lengths_past_the_file_are_errors_not_allocations() {
    // Found by fuzzing (tests/fuzz/regressions/read_npy): a version-2 header whose 4-byte length
    // asked for 2 GiB.
    let found = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/fuzz/regressions/read_npy/oom-header-length"),
    )
    .unwrap();
    let e = message(npy::read_npy_bytes(&found, p(), "x").unwrap_err());
    assert!(e.contains("header claims") && e.contains("bytes"), "{e}");
    let mut v1 = npy_raw("<f8", false, "(1,)", &[0; 8]);
    v1[8..10].copy_from_slice(&u16::MAX.to_le_bytes());
    let e = message(npy::read_npy_bytes(&v1, p(), "x").unwrap_err());
    assert!(e.contains("header claims 65535 bytes"), "{e}");
}

#[test]
fn npy_headers_with_nested_values_are_rejected_quickly() {
    // Found by fuzzing (tests/fuzz/regressions/read_npy): nested brackets that the Python-literal
    // parser takes exponential time on.
    let found = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/fuzz/regressions/read_npy/timeout-nested-brackets"),
    )
    .unwrap();
    let e = message(npy::read_npy_bytes(&found, p(), "x").unwrap_err());
    assert!(e.contains("nested values"), "{e}");
    let structured = npy_raw("[('a', '<f8')]", false, "(1,)", &[0; 8]);
    assert!(
        message(npy::read_npy_bytes(&structured, p(), "x").unwrap_err()).contains("nested values")
    );
    // Plain arrays still read.
    let plain = npy_raw("<f8", false, "(2, 1)", &[0; 16]);
    assert_eq!(npy::read_npy_bytes(&plain, p(), "x").unwrap().shape, vec![2, 1]);
}

#[test]
fn npy_shapes_whose_product_overflows_are_errors_not_panics() {
    // Found by fuzzing (tests/fuzz/regressions/read_npy): npyz multiplies the shape unchecked.
    let found = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/fuzz/regressions/read_npy/panic-shape-overflow"),
    )
    .unwrap();
    let e = message(npy::read_npy_bytes(&found, p(), "x").unwrap_err());
    assert!(e.contains("overflow"), "{e}");
    // A zero in front leaves the element count at 0, but not the strides behind it.
    let found = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/fuzz/regressions/read_npy/panic-stride-overflow"),
    )
    .unwrap();
    let e = message(npy::read_npy_bytes(&found, p(), "x").unwrap_err());
    assert!(e.contains("overflow"), "{e}");
    for shape in [
        "(4294967296, 4294967296)",
        "(0, 4294967296, 4294967296)",
        "(18446744073709551616,)",
        "(-1, 2)",
    ] {
        let raw = npy_raw("<f8", false, shape, &[0; 8]);
        let e = message(npy::read_npy_bytes(&raw, p(), "x").unwrap_err());
        assert!(e.contains("overflow"), "{shape}: {e}");
    }
    // A shape that fits still reads.
    let plain = npy_raw("<f8", false, "(1, 1)", &[0; 8]);
    assert_eq!(npy::read_npy_bytes(&plain, p(), "x").unwrap().shape, vec![1, 1]);
}
