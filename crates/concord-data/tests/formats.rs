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

/// Every row of a parquet file, batch by batch.
fn parquet_rows(path: &Path) -> Vec<arrow_array::RecordBatch> {
    let file = std::fs::File::open(path).unwrap();
    parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap()
        .build()
        .unwrap()
        .map(Result::unwrap)
        .collect()
}

/// Row `row` of column `name`, as a one-row array's data.
fn cell(
    batches: &[arrow_array::RecordBatch],
    name: &str,
    row: usize,
) -> impl PartialEq + std::fmt::Debug + use<> {
    let mut row = row;
    for batch in batches {
        if row < batch.num_rows() {
            return batch.column_by_name(name).unwrap().slice(row, 1).to_data();
        }
        row -= batch.num_rows();
    }
    panic!("no row {row} of {name}")
}

/// An integer column's values.
fn ints(batches: &[arrow_array::RecordBatch], name: &str) -> Vec<i64> {
    use arrow_array::cast::AsArray;
    batches
        .iter()
        .flat_map(|b| {
            let column = b.column_by_name(name).unwrap();
            column
                .as_primitive::<arrow_array::types::Int64Type>()
                .values()
                .to_vec()
        })
        .collect()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `concord clean --resolve drop-episodes` on a LeRobot v3.0 dataset: the kept episodes'
/// frames and metadata rows, every column as it was but the indices, renumbered as LeRobot's
/// `delete_episodes` does; the totals and statistics of the kept episodes.
#[test]
fn lerobot_v30_drop_episodes_renumbers_like_lerobot() {
    let input = fixture("lerobot_v30");
    let options = ReadOptions::default();
    let data = io::read(&input, &options).unwrap();
    let tasks = parquet_rows(&input.join("meta/tasks.parquet"));
    let task_text = |batches: &[arrow_array::RecordBatch], task: i64| {
        let index = ints(batches, "task_index");
        let row = index.iter().position(|&t| t == task).unwrap();
        cell(batches, "__index_level_0__", row)
    };
    // Episodes alternate between two tasks: dropping 0, 2 and 4 drops task 0 too.
    for dropped in [vec![1u32, 4], vec![0, 2, 4]] {
        let kept_rows: Vec<usize> = (0..data.len())
            .filter(|&r| !dropped.contains(&data.trajectory()[r]))
            .collect();
        let kept = data.select_rows(&kept_rows).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let output = dir.path().join("out");
        io::write_like_input(&input, &options, &output, &kept).unwrap();
        let case = format!("dropping {dropped:?}");

        let back = io::read(&output, &options).unwrap();
        assert_eq!(back.states(), kept.states(), "{case}");
        assert_eq!(back.actions(), kept.actions(), "{case}");
        let kept_episodes: Vec<u32> = (0..6).filter(|e| !dropped.contains(e)).collect();
        let renumbered: Vec<u32> = kept
            .trajectory()
            .iter()
            .map(|t| kept_episodes.iter().position(|k| k == t).unwrap() as u32)
            .collect();
        assert_eq!(back.trajectory(), renumbered, "{case}");

        // Data: the kept frames, every column as it was but the renumbered ones.
        let file = "data/chunk-000/file-000.parquet";
        let (a, b) = (
            parquet_rows(&input.join(file)),
            parquet_rows(&output.join(file)),
        );
        assert_eq!(
            a[0].schema(),
            b[0].schema(),
            "{case}: schema and its metadata"
        );
        assert_eq!(
            b.iter().map(|b| b.num_rows()).sum::<usize>(),
            kept_rows.len()
        );
        assert_eq!(
            ints(&b, "index"),
            (0..kept_rows.len() as i64).collect::<Vec<_>>()
        );
        assert_eq!(
            ints(&b, "episode_index"),
            renumbered.iter().map(|&e| i64::from(e)).collect::<Vec<_>>()
        );
        let new_tasks = parquet_rows(&output.join("meta/tasks.parquet"));
        for (new, &old) in kept_rows.iter().enumerate() {
            for field in a[0].schema().fields() {
                let name = field.name().as_str();
                match name {
                    "index" | "episode_index" => {}
                    "task_index" => {
                        let task = |batches: &[_], row| ints(batches, name)[row];
                        assert_eq!(
                            task_text(&tasks, task(&a, old)),
                            task_text(&new_tasks, task(&b, new)),
                            "{case}: frame {old}'s task"
                        );
                    }
                    _ => assert_eq!(cell(&a, name, old), cell(&b, name, new), "{case}: {name}"),
                }
            }
        }
        let used_tasks = if dropped.len() == 3 { 1 } else { 2 };
        assert_eq!(
            ints(&new_tasks, "task_index"),
            (0..used_tasks).collect::<Vec<_>>()
        );
        if used_tasks == 2 {
            assert_eq!(
                std::fs::read(input.join("meta/tasks.parquet")).unwrap(),
                std::fs::read(output.join("meta/tasks.parquet")).unwrap()
            );
        }

        // Episode metadata: the kept rows, renumbered, every other column as it was.
        let file = "meta/episodes/chunk-000/file-000.parquet";
        let (a, b) = (
            parquet_rows(&input.join(file)),
            parquet_rows(&output.join(file)),
        );
        assert_eq!(a[0].schema(), b[0].schema());
        assert_eq!(
            ints(&b, "episode_index"),
            (0..kept_episodes.len() as i64).collect::<Vec<_>>()
        );
        let lengths = ints(&b, "length");
        let ends: Vec<i64> = lengths
            .iter()
            .scan(0, |end, l| {
                *end += l;
                Some(*end)
            })
            .collect();
        assert_eq!(ints(&b, "dataset_to_index"), ends);
        let starts: Vec<i64> = ends.iter().zip(&lengths).map(|(e, l)| e - l).collect();
        assert_eq!(ints(&b, "dataset_from_index"), starts);
        for (new, &old) in kept_episodes.iter().enumerate() {
            for field in a[0].schema().fields() {
                let name = field.name().as_str();
                if !matches!(
                    name,
                    "episode_index" | "dataset_from_index" | "dataset_to_index"
                ) {
                    let old = old as usize;
                    assert_eq!(cell(&a, name, old), cell(&b, name, new), "{case}: {name}");
                }
            }
        }

        // info.json: the totals replaced, every other byte as it was.
        let episodes = kept_episodes.len();
        let expected = std::fs::read_to_string(input.join("meta/info.json"))
            .unwrap()
            .replace(
                "\"total_episodes\": 6",
                &format!("\"total_episodes\": {episodes}"),
            )
            .replace(
                "\"total_frames\": 305",
                &format!("\"total_frames\": {}", kept.len()),
            )
            .replace(
                "\"total_tasks\": 2",
                &format!("\"total_tasks\": {used_tasks}"),
            )
            .replace(
                "\"train\": \"0:6\"",
                &format!("\"train\": \"0:{episodes}\""),
            );
        assert_eq!(
            std::fs::read_to_string(output.join("meta/info.json")).unwrap(),
            expected
        );

        // stats.json: the kept frames' statistics (pooled from the episodes').
        let stats = json(&output.join("meta/stats.json"));
        let action = &stats["action"];
        assert_eq!(action["count"], serde_json::json!([kept.len()]));
        for k in 0..2 {
            let column: Vec<f64> = (0..kept.len()).map(|r| kept.actions().get(r, k)).collect();
            let n = column.len() as f64;
            let mean = column.iter().sum::<f64>() / n;
            let std = (column.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
            let min = column.iter().copied().fold(f64::INFINITY, f64::min);
            let max = column.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let stat = |name: &str| action[name][k].as_f64().unwrap();
            assert_eq!(stat("min"), min);
            assert_eq!(stat("max"), max);
            assert!((stat("mean") - mean).abs() < 1e-6, "{case}");
            assert!((stat("std") - std).abs() < 1e-6, "{case}");
        }
        // Integer features keep integer extremes; every feature of info.json has stats.
        assert_eq!(stats["frame_index"]["min"], serde_json::json!([0]));
        let features = json(&input.join("meta/info.json"))["features"].clone();
        let keys =
            |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
        assert_eq!(keys(&stats), keys(&features));
        assert_eq!(all_files(&input), all_files(&output));
    }
}

#[test]
fn lerobot_drop_episodes_refusals() {
    let options = ReadOptions::default();
    let dir = tempfile::tempdir().unwrap();
    let without = |data: &Dataset, episode: u32| {
        let rows: Vec<usize> = (0..data.len())
            .filter(|&r| data.trajectory()[r] != episode)
            .collect();
        data.select_rows(&rows).unwrap()
    };
    let refusal = |input: &Path, data: &Dataset| {
        let output = dir.path().join("out");
        let err = io::write_like_input(input, &options, &output, data)
            .unwrap_err()
            .to_string();
        assert!(!output.exists(), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        err
    };
    // v2.1: LeRobot's delete_episodes is v3.0's.
    let v21 = fixture("lerobot_v21");
    let data = io::read(&v21, &options).unwrap();
    let err = refusal(&v21, &without(&data, 1));
    assert!(err.contains("info.json") && err.contains("v3.0"), "{err}");

    let v30 = fixture("lerobot_v30");
    let data = io::read(&v30, &options).unwrap();
    // An episode kept in part.
    let rows: Vec<usize> = (10..data.len()).collect();
    let err = refusal(&v30, &data.select_rows(&rows).unwrap());
    assert!(err.contains("episode 0: 41 of its 51 frames"), "{err}");
    // Kept actions changed.
    let (relabelled, _) = relabelled(&data);
    let err = refusal(&v30, &without(&relabelled, 5));
    assert!(err.contains("frame 3") && err.contains("actions"), "{err}");
    assert!(io::lerobot::can_drop_episodes(&v30).is_ok());

    // A video feature.
    let videos = dir.path().join("videos");
    std::fs::create_dir(&videos).unwrap();
    std::fs::create_dir(videos.join("meta")).unwrap();
    let mut info = json(&v30.join("meta/info.json"));
    info["features"]["observation.images.top"] =
        serde_json::json!({"dtype": "video", "shape": [3, 64, 64], "names": null});
    std::fs::write(videos.join("meta/info.json"), info.to_string()).unwrap();
    let err = io::lerobot::can_drop_episodes(&videos)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("'observation.images.top' is a video") && err.contains("lerobot-edit-dataset"),
        "{err}"
    );
}
