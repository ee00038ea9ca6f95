"""Concord's real-format outputs, loaded by the real libraries.

`concord clean` is run (as a user would, through the CLI binary) on the LeRobot v2.1/v3.0,
robomimic and Minari fixtures of fixtures/formats/; the outputs are then opened with
`lerobot`'s `LeRobotDataset` and with `h5py`, and compared with the inputs: the same rows,
every value outside the changed actions equal, and the actions equal to Concord's
`changes.csv`. A LeRobot v3.0 dataset cleaned with `--resolve drop-episodes` is compared
with what lerobot's own `delete_episodes` writes when it deletes the same episodes. The
binary is $CONCORD_BIN, else target/{release,debug}/concord.

Needs only python/requirements-formats.txt, not Concord's Python package.
"""

import csv
import json
import os
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures" / "formats"
# The fast detector, so that the test takes seconds; what it finds does not matter here,
# only that every change lands where changes.csv says and nothing else moves.
CLEAN = ["--detector", "cva"]


def concord_bin() -> str:
    if "CONCORD_BIN" in os.environ:
        return os.environ["CONCORD_BIN"]
    for profile in ("release", "debug"):
        candidate = ROOT / "target" / profile / "concord"
        if candidate.exists():
            return str(candidate)
    pytest.fail("no concord binary: build it with `cargo build -p concord-cli`")


def clean(source: Path, out: Path, *extra: str) -> list[dict]:
    result = subprocess.run(
        [concord_bin(), "--quiet", "clean", str(source), "-o", str(out), *CLEAN, *extra],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    changes = out.parent / f"{out.name.split('.')[0]}.changes.csv"
    with changes.open() as f:
        return list(csv.DictReader(f))


def expected_actions(before: np.ndarray, changes: list[dict], names: list[str]) -> np.ndarray:
    after = before.astype(np.float64).copy()
    for c in changes:
        after[int(c["row"]), names.index(c["dimension"])] = float(c["new"])
    return after


def test_lerobot_v21_output_changes_only_actions(tmp_path):
    """LeRobot v2.1 output, read with pyarrow (LeRobot's own parquet reader).

    Not with `LeRobotDataset`: lerobot 0.4.4 loads only v3.0 (it raises
    BackwardCompatibilityError on v2.1), and lerobot 0.3.3, the last v2.1 reader, needs
    datasets<=3.6, which cannot read the `List` features datasets 4 writes (the fixture's
    writer). The Rust round-trip tests compare the same files byte for byte.
    """
    import pyarrow.parquet as pq

    source = FIXTURES / "lerobot_v21"
    out = tmp_path / "cleaned"
    changes = clean(source, out)
    assert changes, "the fixture's demonstrations conflict; clean should change something"
    files = sorted(p.relative_to(source) for p in source.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    parquets = [f for f in files if f.suffix == ".parquet"]
    tables = [(pq.read_table(source / f), pq.read_table(out / f)) for f in parquets]
    for (a, b), f in zip(tables, parquets):
        assert a.schema == b.schema, f
        for name in a.column_names:
            if name != "action":
                assert a.column(name).equals(b.column(name)), (f, name)
    info = json.loads((source / "meta" / "info.json").read_text())
    names = [f"action.{n}" for n in info["features"]["action"]["names"]]
    order = np.argsort(np.concatenate([a.column("index").to_numpy() for a, _ in tables]))
    old = np.concatenate([np.stack(a.column("action").to_numpy(zero_copy_only=False)) for a, _ in tables])[order]
    new = np.concatenate([np.stack(b.column("action").to_numpy(zero_copy_only=False)) for _, b in tables])[order]
    np.testing.assert_array_equal(new, expected_actions(old, changes, names).astype(np.float32))
    # v2.1 keeps statistics per episode (meta/episodes_stats.jsonl).
    episode = np.concatenate([b.column("episode_index").to_numpy() for _, b in tables])[order]
    for line in (out / "meta" / "episodes_stats.jsonl").read_text().splitlines():
        entry = json.loads(line)
        rows = new[episode == entry["episode_index"]]
        stats = entry["stats"]["action"]
        np.testing.assert_allclose(stats["min"], rows.min(axis=0), rtol=1e-6)
        np.testing.assert_allclose(stats["max"], rows.max(axis=0), rtol=1e-6)
        np.testing.assert_allclose(stats["mean"], rows.mean(axis=0), rtol=1e-5)


def test_lerobot_v30_output_loads_with_lerobot(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    source = FIXTURES / "lerobot_v30"
    out = tmp_path / "cleaned"
    changes = clean(source, out)
    assert changes, "the fixture's demonstrations conflict; clean should change something"

    original = LeRobotDataset("concord/obstacle2d", root=source)
    cleaned = LeRobotDataset("concord/obstacle2d", root=out)
    assert cleaned.meta.total_episodes == original.meta.total_episodes
    assert len(cleaned) == len(original)

    before = np.stack([np.asarray(original.hf_dataset[i]["action"]) for i in range(len(original))])
    after = np.stack([np.asarray(cleaned.hf_dataset[i]["action"]) for i in range(len(cleaned))])
    names = [f"action.{n}" for n in original.meta.features["action"]["names"]]
    np.testing.assert_array_equal(after, expected_actions(before, changes, names).astype(np.float32))
    for key in original.hf_dataset.column_names:
        if key == "action":
            continue
        a = np.asarray([np.asarray(v) for v in original.hf_dataset[key]])
        b = np.asarray([np.asarray(v) for v in cleaned.hf_dataset[key]])
        np.testing.assert_array_equal(a, b, err_msg=key)
    # A frame comes back through LeRobot's own __getitem__ with the cleaned action.
    row = int(changes[0]["row"])
    np.testing.assert_array_equal(np.asarray(cleaned[row]["action"]), after[row])

    stats = cleaned.meta.stats["action"]
    np.testing.assert_allclose(stats["min"], after.min(axis=0), rtol=1e-6)
    np.testing.assert_allclose(stats["max"], after.max(axis=0), rtol=1e-6)
    np.testing.assert_allclose(stats["mean"], after.mean(axis=0), rtol=1e-5)


def parquet_frame(root: Path, directory: str):
    """Every parquet file under root/directory, in path order, as one pandas frame."""
    import pandas as pd
    import pyarrow.parquet as pq

    files = sorted((root / directory).rglob("*.parquet"))
    return pd.concat([pq.read_table(f).to_pandas() for f in files], ignore_index=True)


def column_values(frame, name: str) -> np.ndarray:
    return np.stack([np.asarray(v) for v in frame[name]])


def drop_episodes_like_lerobot(tmp_path: Path, source: Path, *extra: str) -> list[int]:
    """Runs `clean --resolve drop-episodes` on `source` and lerobot's own `delete_episodes`
    on a copy of it with the episodes Concord dropped, and checks that the two datasets are
    the same: frame by frame, episode by episode, in their totals and in their statistics.
    Task numbers are compared through the tasks' texts: lerobot numbers the kept tasks in
    the order of a Python set of their texts, which changes from run to run. Returns the
    dropped episodes.
    """
    from lerobot.datasets.dataset_tools import delete_episodes
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = tmp_path / "cleaned"
    clean(source, out, "--resolve", "drop-episodes", *extra)
    report = json.loads((tmp_path / "cleaned.report.json").read_text())
    dropped = report["resolve"]["dropped_episodes"]
    assert dropped, "the demonstrations conflict; drop-episodes should drop some"
    copy = tmp_path / "source"
    shutil.copytree(source, copy)
    theirs_root = tmp_path / "lerobot"
    delete_episodes(
        LeRobotDataset("concord/source", root=copy),
        episode_indices=list(dropped),
        output_dir=theirs_root,
        repo_id="concord/lerobot",
    )

    ours = LeRobotDataset("concord/cleaned", root=out)
    theirs = LeRobotDataset("concord/lerobot", root=theirs_root)
    total = LeRobotDataset("concord/source", root=copy).meta.total_episodes
    assert ours.meta.total_episodes == total - len(dropped)
    for key in ("total_episodes", "total_frames", "total_tasks", "splits", "features"):
        assert ours.meta.info[key] == theirs.meta.info[key], key
    assert len(ours) == len(theirs)

    def task_texts(meta) -> dict[int, str]:
        return {int(i): str(t) for t, i in zip(meta.tasks.index, meta.tasks["task_index"])}

    ours_tasks, theirs_tasks = task_texts(ours.meta), task_texts(theirs.meta)
    assert sorted(ours_tasks.values()) == sorted(theirs_tasks.values())

    # Frames: every column (images as their encoded bytes).
    a, b = parquet_frame(out, "data"), parquet_frame(theirs_root, "data")
    assert list(a.columns) == list(b.columns)
    for name in a.columns:
        if name == "task_index":
            assert [ours_tasks[i] for i in a[name]] == [theirs_tasks[i] for i in b[name]]
        elif isinstance(a[name][0], dict):
            assert [v["bytes"] for v in a[name]] == [v["bytes"] for v in b[name]], name
        else:
            np.testing.assert_array_equal(column_values(a, name), column_values(b, name), err_msg=name)

    # Episode metadata: the columns LeRobot reads, and every per-episode statistic.
    a, b = parquet_frame(out, "meta/episodes"), parquet_frame(theirs_root, "meta/episodes")
    assert sorted(a.columns) == sorted(b.columns)
    for name in a.columns:
        if name == "tasks":
            assert [list(t) for t in a[name]] == [list(t) for t in b[name]]
        else:
            np.testing.assert_array_equal(column_values(a, name), column_values(b, name), err_msg=name)

    # Statistics: aggregated from the kept episodes' as lerobot aggregates them.
    assert sorted(ours.meta.stats) == sorted(theirs.meta.stats)
    for feature, stats in theirs.meta.stats.items():
        assert sorted(ours.meta.stats[feature]) == sorted(stats), feature
        for stat, value in stats.items():
            mine = np.asarray(ours.meta.stats[feature][stat])
            assert mine.shape == np.asarray(value).shape, f"{feature}/{stat}"
            np.testing.assert_allclose(mine, value, rtol=1e-12, atol=1e-15, err_msg=f"{feature}/{stat}")

    # LeRobot's own __getitem__ gives the same frames.
    for i in range(len(ours)):
        x, y = ours[i], theirs[i]
        assert x.keys() == y.keys()
        for key in x:
            if key == "task_index":
                assert ours_tasks[int(x[key])] == theirs_tasks[int(y[key])]
            elif key == "task":
                assert x[key] == y[key]
            else:
                np.testing.assert_array_equal(np.asarray(x[key]), np.asarray(y[key]), err_msg=f"{i} {key}")
    return dropped


# The default drops the fixture's last episode; comparing across tasks (`--group none`) drops
# one in the middle too, so that the episodes after it are renumbered.
@pytest.mark.parametrize("extra", [[], ["--group", "none"]])
def test_lerobot_v30_drop_episodes_is_lerobots_delete_episodes(tmp_path, extra):
    dropped = drop_episodes_like_lerobot(tmp_path, FIXTURES / "lerobot_v30", *extra)
    if extra:
        assert min(dropped) < 5, f"{dropped}: this case should renumber kept episodes"


def test_lerobot_image_dataset_drop_episodes_is_lerobots_delete_episodes(tmp_path):
    """An image feature: its frames are parquet structs of PNG bytes, its statistics have
    the shape (3, 1, 1). Written here with lerobot (episodes of opposite actions over the
    same random states, one task each, so that they conflict)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.state": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
        "observation.image": {"dtype": "image", "shape": (8, 8, 3), "names": ["height", "width", "channels"]},
        "action": {"dtype": "float32", "shape": (2,), "names": ["a_x", "a_y"]},
    }
    source = tmp_path / "images"
    dataset = LeRobotDataset.create("concord/images", fps=10, features=features, root=source, use_videos=False)
    rng = np.random.default_rng(0)
    for episode in range(4):
        for _ in range(12):
            dataset.add_frame(
                {
                    "observation.state": rng.random(2, dtype=np.float32),
                    "observation.image": rng.integers(0, 256, (8, 8, 3), dtype=np.uint8),
                    "action": np.array([1.0 if episode % 2 else -1.0, 0.5], dtype=np.float32),
                    "task": f"task {episode % 2}",
                }
            )
        dataset.save_episode()
    dataset.finalize()
    drop_episodes_like_lerobot(tmp_path, source, "--group", "none")


def walk(f: h5py.File) -> dict:
    """Every dataset's values and every object's attributes, by path."""
    found = {}

    def visit(name, obj):
        attrs = {k: np.asarray(v).tolist() for k, v in obj.attrs.items()}
        value = obj[()] if isinstance(obj, h5py.Dataset) else None
        found[name] = (attrs, value)

    f.visititems(visit)
    found["/"] = ({k: np.asarray(v).tolist() for k, v in f.attrs.items()}, None)
    return found


@pytest.mark.parametrize(
    "name, episode, first",
    [("robomimic.hdf5", "data/demo_{}", 0), ("minari.hdf5", "episode_{}", 0)],
)
def test_hdf5_output_opens_with_h5py_and_only_actions_change(tmp_path, name, episode, first):
    source = FIXTURES / name
    out = tmp_path / name
    changes = clean(source, out)
    assert changes
    with h5py.File(source, "r") as a, h5py.File(out, "r") as b:
        before, after = walk(a), walk(b)
        assert before.keys() == after.keys()
        action_paths = {p for p in before if p.endswith("/actions")}
        for path in before:
            assert before[path][0] == after[path][0], f"attributes of {path}"
            if path not in action_paths and before[path][1] is not None:
                np.testing.assert_array_equal(before[path][1], after[path][1], err_msg=path)
        # Rows are the episodes' actions in the order of their numbers.
        paths = sorted(action_paths, key=lambda p: int(p.split("/")[-2].split("_")[-1]))
        old = np.concatenate([a[p][()] for p in paths])
        new = np.concatenate([b[p][()] for p in paths])
        assert new.dtype == old.dtype
        names = [f"actions.{k}" for k in range(old.shape[1])]
        np.testing.assert_array_equal(new, expected_actions(old, changes, names).astype(old.dtype))


def test_lerobot_style_csv_is_a_drop_in_file(tmp_path):
    source = FIXTURES / "obstacle2d_lerobot_names.csv"
    out = tmp_path / "cleaned.csv"
    changes = clean(source, out)
    with source.open() as f:
        before = list(csv.reader(f))
    with out.open() as f:
        after = list(csv.reader(f))
    assert before[0] == after[0]
    assert len(before) == len(after)
    changed = {(int(c["row"]), c["dimension"]) for c in changes}
    for i, (a, b) in enumerate(zip(before[1:], after[1:])):
        for j, (x, y) in enumerate(zip(a, b)):
            if (i, before[0][j]) in changed:
                assert float(y) != float(x)
            else:
                assert x == y, (i, before[0][j])
