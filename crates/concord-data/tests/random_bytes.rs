//! No reader panics or over-allocates, whatever the bytes: random bytes and random edits
//! of valid files for every format (property tests), the inputs `cargo xtask fuzz` found
//! (`fixtures/fuzz/`, kept as regression tests), and the resource cases of issue 17 (a
//! 100,000-column header, deflate bombs, shapes larger than the file).

use std::io::Write;
use std::path::{Path, PathBuf};

use concord_data::DataError;
use concord_data::io::{self, Limits, ReadOptions};
use proptest::prelude::*;

const FORMATS: [&str; 4] = ["csv", "json", "npy", "npz"];

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

/// A small memory limit, so any claim of more is refused before allocating.
fn limited() -> ReadOptions {
    ReadOptions {
        limits: Limits {
            max_memory: 8 << 20,
        },
        ..ReadOptions::default()
    }
}

/// Reads `bytes` as a file of format `ext`; `Ok` or `Err` are both fine, a panic fails.
fn read_bytes(dir: &Path, ext: &str, bytes: &[u8]) -> Result<usize, DataError> {
    let path = dir.join(format!("input.{ext}"));
    std::fs::write(&path, bytes).unwrap();
    io::read(&path, &limited()).map(|d| d.len())
}

fn seed(ext: &str) -> Vec<u8> {
    std::fs::read(fixtures().join("fuzz").join(format!("seed.{ext}"))).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn random_bytes_never_panic_any_reader(
        bytes in proptest::collection::vec(any::<u8>(), 0..512),
        format in 0..FORMATS.len(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let _ = read_bytes(dir.path(), FORMATS[format], &bytes);
    }

    #[test]
    fn edited_valid_files_never_panic_any_reader(
        format in 0..FORMATS.len(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0..3u8), 1..6),
    ) {
        let ext = FORMATS[format];
        let mut bytes = seed(ext);
        for (at, byte, kind) in edits {
            let i = at.index(bytes.len() + 1);
            match kind {
                0 if i < bytes.len() => bytes[i] = byte,
                1 => bytes.insert(i, byte),
                _ => bytes.truncate(i),
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let _ = read_bytes(dir.path(), ext, &bytes);
    }
}

#[test]
fn the_seeds_are_valid_datasets() {
    let dir = tempfile::tempdir().unwrap();
    for ext in FORMATS {
        assert_eq!(read_bytes(dir.path(), ext, &seed(ext)).unwrap(), 6, "{ext}");
    }
}

/// Every input `cargo xtask fuzz` ever saved (`crash-*`, `hang-*` in fixtures/fuzz) reads
/// without a panic.
#[test]
fn saved_fuzz_inputs_read_without_panicking() {
    for entry in std::fs::read_dir(fixtures().join("fuzz")).unwrap() {
        let path = entry.unwrap().path();
        if FORMATS
            .iter()
            .any(|e| path.extension().is_some_and(|x| x == *e))
        {
            let _ = io::read(&path, &limited());
        }
    }
}

#[test]
fn a_header_of_100000_empty_names_is_refused_without_allocating_for_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = ",".repeat(100_000);
    text.push_str("\n1\n");
    let err = read_bytes(dir.path(), "csv", text.as_bytes()).unwrap_err();
    assert!(
        err.to_string().contains("column 1: the column has no name"),
        "{err}"
    );
    // Named columns and a one-field row: the reserve must come after the row check.
    let mut text: String = (0..100_000).map(|j| format!("c{j},")).collect();
    text.push_str("a_x\n1\n");
    let err = read_bytes(dir.path(), "csv", text.as_bytes()).unwrap_err();
    assert!(
        err.to_string()
            .contains("1 field(s), but the header has 100001"),
        "{err}"
    );
}

/// A `.npy` header for `shape` of `<f8`.
fn npy_header(shape: &str) -> Vec<u8> {
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
    let mut head = dict.into_bytes();
    while (10 + head.len() + 1) % 64 != 0 {
        head.push(b' ');
    }
    head.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(head.len() as u16).to_le_bytes());
    out.extend_from_slice(&head);
    out
}

fn npz(members: &[(&str, Vec<u8>)], declared_sizes: bool) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut out);
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .large_file(!declared_sizes);
        for (name, bytes) in members {
            zip.start_file(*name, options).unwrap();
            zip.write_all(bytes).unwrap();
        }
        zip.finish().unwrap();
    }
    out.into_inner()
}

#[test]
fn a_deflate_bomb_is_refused_before_it_is_decompressed() {
    let rows = 1_500_000usize; // 24 MB of zeros in well under 1 MB, above the 8 MiB limit
    let mut states = npy_header(&format!("({rows}, 2)"));
    states.resize(states.len() + rows * 16, 0);
    let actions = npy_header("(2,)").into_iter().chain([0u8; 16]).collect();
    let bomb = npz(&[("states.npy", states), ("actions.npy", actions)], true);
    assert!(bomb.len() < 1 << 20, "{} bytes", bomb.len());
    let dir = tempfile::tempdir().unwrap();
    let err = read_bytes(dir.path(), "npz", &bomb).unwrap_err();
    assert!(matches!(err, DataError::TooLarge { .. }), "{err}");
    assert!(
        err.to_string().contains("more than the limit of 8.0 MiB"),
        "{err}"
    );
}

#[test]
fn a_member_larger_than_its_array_is_refused() {
    let mut states = npy_header("(3, 2)");
    states.extend_from_slice(&[0u8; 48]);
    states.extend_from_slice(&[7u8; 5000]); // beyond what the shape describes
    let actions = npy_header("(3,)").into_iter().chain([0u8; 24]).collect();
    let file = npz(&[("states.npy", states), ("actions.npy", actions)], true);
    let dir = tempfile::tempdir().unwrap();
    let err = read_bytes(dir.path(), "npz", &file).unwrap_err();
    assert!(
        err.to_string()
            .contains("'states': at least 5000 byte(s) after the data")
            || err
                .to_string()
                .contains("'states': 5000 byte(s) after the data"),
        "{err}"
    );
}

#[test]
fn shapes_beyond_the_file_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    for shape in [
        "(4294967296, 4294967296)",
        "(18446744073709551615,)",
        "(1000000, 1000)",
    ] {
        let mut bytes = npy_header(shape);
        bytes.extend_from_slice(&[0u8; 64]);
        let err = read_bytes(dir.path(), "npy", &bytes).unwrap_err();
        assert!(
            err.to_string().contains("is larger than the"),
            "{shape}: {err}"
        );
    }
}

#[test]
fn json_larger_than_the_limit_is_refused_unread() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{{\"format\": \"{}\"}}", "x".repeat(5 << 20));
    let err = read_bytes(dir.path(), "json", text.as_bytes()).unwrap_err();
    assert!(matches!(err, DataError::TooLarge { .. }), "{err}");
}

/// The inputs `cargo xtask fuzz hdf5` found: a dataset that declares a shape but holds no
/// values (a panic before), and one that declares 17 GiB (read before, tens of seconds and
/// gigabytes): both are refused with an error, at the default memory limit.
#[test]
fn saved_hdf5_fuzz_inputs_are_refused() {
    for name in [
        "crash-hdf5-shape-without-values.hdf5",
        "hang-hdf5-huge-declared-shape.hdf5",
    ] {
        let path = fixtures().join("fuzz").join(name);
        assert!(io::read(&path, &ReadOptions::default()).is_err(), "{name}");
    }
}
