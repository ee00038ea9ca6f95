//! Real-format fixtures (written by lerobot, h5py and minari; fixtures/formats/README.md):
//! roles, and read -> change actions -> write back -> read round trips in which nothing but
//! the changed actions moves.

use std::path::{Path, PathBuf};

use concord_data::io::{self, ColumnUse, Format, ReadOptions};
use concord_data::{Dataset, Matrix};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/formats")
        .join(name)
}

/// The dataset with the actions of two rows swapped with their successors' (values some
/// demonstrator gave, so every format stores them exactly).
fn relabelled(data: &Dataset) -> (Dataset, Vec<usize>) {
    let mut actions: Matrix = data.actions().clone();
    let rows: Vec<usize> = vec![3, data.len() / 2];
    for &i in &rows {
        let next = data.actions().row(i + 1).to_vec();
        actions.row_mut(i).copy_from_slice(&next);
    }
    (data.with_actions(actions).unwrap(), rows)
}

fn all_files(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut pending = vec![root.to_path_buf()];
    while let Some(dir) = pending.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                pending.push(path);
            } else {
                out.push(path.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn lerobot_roles_rows_and_groups() {
    for version in ["lerobot_v21", "lerobot_v30"] {
        let loaded = io::load(fixture(version), &ReadOptions::default()).unwrap();
        let data = &loaded.data;
        assert_eq!(data.len(), 305, "{version}");
        assert_eq!(data.trajectory_ids().len(), 6);
        let groups: std::collections::BTreeSet<u32> = data.group().iter().copied().collect();
        assert_eq!(groups.len(), 2);
        assert_eq!(
            data.state_names(),
            ["observation.state.x", "observation.state.y"]
        );
        assert_eq!(data.action_names(), ["action.a_x", "action.a_y"]);
        let role = |name: &str| {
            loaded
                .columns
                .iter()
                .find(|c| c.name == name)
                .map(|c| c.used_as)
                .unwrap()
        };
        assert_eq!(role("episode_index"), ColumnUse::Trajectory);
        assert_eq!(role("frame_index"), ColumnUse::Step);
        assert_eq!(role("task_index"), ColumnUse::Group);
        assert_eq!(role("observation.goal"), ColumnUse::Unused);
        assert_eq!(role("index"), ColumnUse::Unused);
        assert_eq!(role("timestamp"), ColumnUse::Unused);
    }
}

#[test]
fn lerobot_more_state_features_and_unknown_ones() {
    let options = ReadOptions {
        states: io::Columns::Names(vec!["observation.state".into(), "observation.goal".into()]),
        ..ReadOptions::default()
    };
    let data = io::read(fixture("lerobot_v30"), &options).unwrap();
    assert_eq!(data.state_dim(), 4);
    let options = ReadOptions {
        states: io::Columns::Names(vec!["observation.velocity".into()]),
        ..ReadOptions::default()
    };
    let err = io::read(fixture("lerobot_v30"), &options)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("observation.velocity") && err.contains("observation.goal"),
        "{err}"
    );
}

#[test]
fn lerobot_write_back_changes_only_actions_and_their_stats() {
    for version in ["lerobot_v21", "lerobot_v30"] {
        let input = fixture(version);
        let options = ReadOptions::default();
        let data = io::read(&input, &options).unwrap();
        let (cleaned, rows) = relabelled(&data);
        let dir = tempfile::tempdir().unwrap();
        let output = dir.path().join("out");
        io::write_like_input(&input, &options, &output, &cleaned).unwrap();
        assert_eq!(Format::of(&output).unwrap(), Format::LeRobot);
        let back = io::read(&output, &options).unwrap();
        assert_eq!(back.actions(), cleaned.actions(), "{version}");
        assert_eq!(back.states(), data.states());
        assert_eq!(back.trajectory(), data.trajectory());
        assert_eq!(back.step(), data.step());
        assert_eq!(back.group(), data.group());
        assert_ne!(back.actions().row(rows[0]), data.actions().row(rows[0]));
        // Every file is there; those that hold no action values are byte-identical.
        assert_eq!(all_files(&input), all_files(&output));
        for file in all_files(&input) {
            let name = file.to_string_lossy();
            let may_change = name.starts_with("data/")
                || name.contains("stats")
                || name.starts_with("meta/episodes/");
            if !may_change {
                assert_eq!(
                    std::fs::read(input.join(&file)).unwrap(),
                    std::fs::read(output.join(&file)).unwrap(),
                    "{version}: {name}"
                );
            }
        }
        // Every non-action column of the data files is unchanged.
        let everything = ReadOptions {
            states: io::Columns::Names(vec!["observation.state".into(), "observation.goal".into()]),
            actions: io::Columns::Names(vec!["index".into(), "timestamp".into()]),
            ..ReadOptions::default()
        };
        let a = io::read(&input, &everything).unwrap();
        let b = io::read(&output, &everything).unwrap();
        assert_eq!(a, b, "{version}");
        // Writing the unchanged dataset copies every file byte for byte.
        let same = dir.path().join("same");
        io::write_like_input(&input, &options, &same, &data).unwrap();
        for file in all_files(&input) {
            assert_eq!(
                std::fs::read(input.join(&file)).unwrap(),
                std::fs::read(same.join(&file)).unwrap()
            );
        }
    }
}

#[test]
fn hdf5_roles_and_rows() {
    let robomimic = io::load(fixture("robomimic.hdf5"), &ReadOptions::default()).unwrap();
    assert_eq!(robomimic.data.len(), 305);
    assert_eq!(robomimic.data.trajectory_ids().len(), 6);
    // The image is not a state; every low-dimensional observation is.
    assert_eq!(
        robomimic.data.state_names(),
        [
            "object.0",
            "object.1",
            "robot0_eef_pos.0",
            "robot0_eef_pos.1"
        ]
    );
    assert_eq!(robomimic.data.action_names(), ["actions.0", "actions.1"]);
    let minari = io::load(fixture("minari.hdf5"), &ReadOptions::default()).unwrap();
    assert_eq!(minari.data.len(), 305);
    assert_eq!(minari.data.trajectory_ids().len(), 6);
    assert_eq!(minari.data.state_dim(), 2);
    // Both hold the same demonstrations (Minari's in float32).
    let options = ReadOptions {
        states: io::Columns::Names(vec!["robot0_eef_pos".into()]),
        ..ReadOptions::default()
    };
    let chosen = io::read(fixture("robomimic.hdf5"), &options).unwrap();
    for (a, b) in chosen
        .states()
        .as_slice()
        .iter()
        .zip(minari.data.states().as_slice())
    {
        assert!((a - b).abs() < 1e-6);
    }
}

/// The number of bytes in which two files of the same length differ.
fn differing_bytes(a: &Path, b: &Path) -> usize {
    let (a, b) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert_eq!(a.len(), b.len());
    a.iter().zip(&b).filter(|(x, y)| x != y).count()
}

/// Cleans `input` with two rows relabelled and checks the output: the input byte for byte
/// but within the changed action values, which read back as the cleaned actions.
fn assert_hdf5_write_back(input: &Path, bytes_per_value: usize) {
    let options = ReadOptions::default();
    let data = io::read(input, &options).unwrap();
    let (cleaned, rows) = relabelled(&data);
    let changed_values: usize = rows
        .iter()
        .map(|&i| {
            let (old, new) = (data.actions().row(i), cleaned.actions().row(i));
            old.iter().zip(new).filter(|(a, b)| a != b).count()
        })
        .sum();
    assert!(changed_values > 0);
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("cleaned.hdf5");
    io::write_like_input(input, &options, &output, &cleaned).unwrap();
    let again = io::read(&output, &options).unwrap();
    assert_eq!(again.actions().as_slice(), cleaned.actions().as_slice());
    assert_eq!(again.states().as_slice(), data.states().as_slice());
    let differing = differing_bytes(input, &output);
    assert!(
        differing > 0 && differing <= changed_values * bytes_per_value,
        "{differing} bytes differ for {changed_values} changed values"
    );
}

/// h5py writes version 1 object headers and contiguous datasets: the output is the input
/// with only the changed action values' bytes rewritten (f64 in robomimic, f32 in Minari).
#[test]
fn hdf5_write_back_rewrites_only_changed_action_bytes() {
    assert_hdf5_write_back(&fixture("robomimic.hdf5"), 8);
    assert_hdf5_write_back(&fixture("minari.hdf5"), 4);
}

/// A Minari-layout file of `episodes` episodes of 10 steps, its actions stored by `store`.
fn minari_file(
    dir: &Path,
    episodes: usize,
    store: impl Fn(&mut hdf5_pure::DatasetBuilder, &[f32]),
) -> PathBuf {
    let mut builder = hdf5_pure::FileBuilder::new();
    for e in 0..episodes {
        let mut group = builder.create_group(&format!("episode_{e}"));
        let observations: Vec<f64> = (0..22).map(|i| (e * 100 + i) as f64 * 0.01).collect();
        group
            .create_dataset("observations")
            .with_f64_data(&observations)
            .with_shape(&[11, 2]);
        let actions: Vec<f32> = (0..20).map(|i| ((e + i) % 3) as f32 - 1.0).collect();
        store(group.create_dataset("actions"), &actions);
        builder.add_group(group.finish());
    }
    let path = dir.join("chunked.hdf5");
    builder.write(&path).unwrap();
    path
}

/// Chunked actions (edge chunks padded, as HDF5 stores them) are rewritten chunk row by
/// chunk row; compressed ones cannot be rewritten at the same size and are refused.
#[test]
fn hdf5_write_back_of_chunked_actions() {
    let dir = tempfile::tempdir().unwrap();
    let chunked = minari_file(dir.path(), 3, |d, a| {
        d.with_f32_data(a).with_shape(&[10, 2]).with_chunks(&[4, 1]);
    });
    assert_hdf5_write_back(&chunked, 4);

    let other = tempfile::tempdir().unwrap();
    let compressed = minari_file(other.path(), 3, |d, a| {
        d.with_f32_data(a)
            .with_shape(&[10, 2])
            .with_chunks(&[4, 2])
            .with_deflate(4);
    });
    let options = ReadOptions::default();
    let data = io::read(&compressed, &options).unwrap();
    let (cleaned, _) = relabelled(&data);
    let output = other.path().join("out.hdf5");
    let err = io::write_like_input(&compressed, &options, &output, &cleaned)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("compressed") && err.contains("actions"),
        "{err}"
    );
    assert!(!output.exists());
}

#[test]
fn lerobot_style_csv_gets_its_roles_without_flags() {
    let loaded = io::load(
        fixture("obstacle2d_lerobot_names.csv"),
        &ReadOptions::default(),
    )
    .unwrap();
    assert_eq!(loaded.data.len(), 1027);
    assert_eq!(loaded.data.trajectory_ids().len(), 20);
    assert_eq!(
        loaded.data.state_names(),
        ["observation.state.0", "observation.state.1"]
    );
    assert_eq!(loaded.data.action_names(), ["action.0", "action.1"]);
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    for unused in ["index", "timestamp", "next.done", "note"] {
        let c = loaded.columns.iter().find(|c| c.name == unused).unwrap();
        assert_eq!(c.used_as, ColumnUse::Unused, "{unused}");
    }
}

#[test]
fn action_declarations_must_name_action_columns() {
    let path = fixture("obstacle2d_lerobot_names.csv");
    let declare = |name: &str| ReadOptions {
        action_dims: vec![(
            name.into(),
            concord_data::ActionDim::continuous(-1.0, 1.0).unwrap(),
        )],
        ..ReadOptions::default()
    };
    let err = io::read(&path, &declare("a_z")).unwrap_err().to_string();
    assert!(
        err.contains("'a_z'") && err.contains("action.0, action.1"),
        "{err}"
    );
    let data = io::read(&path, &declare("action.*")).unwrap();
    for dim in data.action_space().dims() {
        assert_eq!(dim.bounds(), (-1.0, 1.0));
    }
}
