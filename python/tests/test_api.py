"""The Python package: inputs of every kind, the CLI's results, errors, the GIL.

The CLI binary comes from CONCORD_BIN (set by `cargo xtask test`), else target/debug or
target/release of this checkout.
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl
import pyarrow as pa
import pytest

import concord

ROOT = Path(__file__).resolve().parents[2]
OBSTACLE = ROOT / "fixtures" / "obstacle2d_demos.csv"
TWOGOAL = ROOT / "fixtures" / "twogoal1d_demos.csv"
# These tests check the detector pipeline (per-dimension scores, network training), which
# only the thesis resolution runs; the joint default reads none of its settings.
# Fast settings: the CVA detector trains no network.
FAST = dict(resolution="thesis", detector="cva", seed=3)


def cli() -> Path:
    given = os.environ.get("CONCORD_BIN")
    if given:
        return Path(given)
    for profile in ("debug", "release"):
        path = ROOT / "target" / profile / "concord"
        if path.exists():
            return path
    raise FileNotFoundError("no concord binary: set CONCORD_BIN or run `cargo build -p concord-cli`")


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli()), "--quiet", *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def obstacle() -> pd.DataFrame:
    return concord.read(OBSTACLE)


def test_read_gives_the_files_columns_and_rows(obstacle):
    assert list(obstacle.columns) == ["trajectory", "step", "x", "y", "a_x", "a_y"]
    raw = pd.read_csv(OBSTACLE)
    assert len(obstacle) == len(raw)
    assert (obstacle["trajectory"].to_numpy() == raw["trajectory"].to_numpy()).all()
    for kind in ("polars", "pyarrow", "dict"):
        other = concord.read(OBSTACLE, to=kind)
        assert len(other["x"]) == len(raw)


def as_kind(df: pd.DataFrame, kind: str):
    if kind == "pandas":
        return df
    if kind == "polars":
        return pl.from_pandas(df)
    if kind == "pyarrow":
        return pa.Table.from_pandas(df, preserve_index=False)
    return {c: df[c].to_numpy() for c in df.columns}


def to_pandas(table) -> pd.DataFrame:
    if isinstance(table, pd.DataFrame):
        return table.reset_index(drop=True)
    if isinstance(table, pl.DataFrame):
        return table.to_pandas()
    if isinstance(table, pa.Table):
        return table.to_pandas()
    return pd.DataFrame({k: list(v) for k, v in table.items()})


@pytest.mark.parametrize("kind", ["polars", "pyarrow", "dict"])
def test_every_input_kind_gives_the_same_result_in_its_own_kind(obstacle, kind):
    expected_rows = concord.find_conflicts(obstacle, **FAST)
    expected_clean, expected_report = concord.clean(obstacle, **FAST)
    data = as_kind(obstacle, kind)
    rows = concord.find_conflicts(data, **FAST)
    cleaned, report = concord.clean(data, **FAST)
    assert type(rows) is type(data) and type(cleaned) is type(data)
    assert type(report.changes) is type(data)
    got = to_pandas(rows)
    for column in ["row", "episode", "step", "score_a_x", "score_a_y", "is_conflict"]:
        assert np.array_equal(got[column].to_numpy(), expected_rows[column].to_numpy()), column
    for column in ["class_a_x", "class_a_y"]:
        want = expected_rows[column].fillna(-1).to_numpy(dtype=np.int64)
        have = got[column].fillna(-1).to_numpy(dtype=np.int64) if kind != "dict" else got[column].to_numpy()
        assert np.array_equal(have, want), column
    assert np.array_equal(to_pandas(cleaned)[["a_x", "a_y"]].to_numpy(), expected_clean[["a_x", "a_y"]].to_numpy())
    assert list(to_pandas(cleaned).columns) == list(obstacle.columns)
    assert report.to_json() == expected_report.to_json()


def test_find_conflicts_has_one_row_per_input_row_in_input_order(obstacle):
    shuffled = obstacle.sample(frac=1.0, random_state=0).reset_index(drop=True)
    rows = concord.find_conflicts(shuffled, **FAST)
    assert len(rows) == len(shuffled)
    assert (rows["episode"].to_numpy() == shuffled["trajectory"].to_numpy()).all()
    assert (rows["step"].to_numpy() == shuffled["step"].to_numpy()).all()
    assert rows["is_conflict"].any() and not rows["is_conflict"].all()
    in_class = rows["class_a_x"].notna() | rows["class_a_y"].notna()
    assert (in_class == rows["is_conflict"]).all()
    # A pass is a function of the rows, not their order: the same rows conflict.
    original = concord.find_conflicts(obstacle, **FAST)
    key = ["episode", "step"]
    merged = original.merge(rows, on=key, suffixes=("", "_shuffled"))
    assert (merged["is_conflict"] == merged["is_conflict_shuffled"]).all()


def test_clean_changes_only_action_values_and_reports_each_change(obstacle):
    cleaned, report = concord.clean(obstacle, **FAST)
    assert cleaned.shape == obstacle.shape
    assert (cleaned[["trajectory", "step", "x", "y"]] == obstacle[["trajectory", "step", "x", "y"]]).all().all()
    changed = (cleaned[["a_x", "a_y"]] != obstacle[["a_x", "a_y"]]).to_numpy().sum()
    assert changed == len(report.changes) > 0
    for change in report.changes.itertuples():
        assert obstacle.loc[change.row, change.dimension] == change.old
        assert cleaned.loc[change.row, change.dimension] == change.new
        assert obstacle.loc[change.row, "trajectory"] == change.episode
    assert report.classes and report.config["seed"] == 3
    doc = json.loads(report.to_json())
    assert doc["schema_version"] == 1
    # The recorded settings reproduce the report.
    again_clean, again = concord.clean(obstacle, **report.config)
    assert again.to_json() == report.to_json()


def cli_clean(tmp_path: Path, *flags: str):
    out = tmp_path / "cleaned.csv"
    done = run_cli("clean", OBSTACLE, "-o", out, "--resolution", "thesis", *flags)
    assert done.returncode == 0, done.stderr
    return (
        # pandas' default float parser is not round-trip exact; concord's is.
        concord.read(out),
        (tmp_path / "cleaned.report.json").read_text(),
        list(csv.DictReader((tmp_path / "cleaned.changes.csv").open())),
    )


def assert_same_as_cli(obstacle, cleaned, report, cli_out):
    cli_data, cli_report, cli_changes = cli_out
    # The CLI's report.json adds what only the CLI computes: its --resolve summary, the
    # per-episode conflict table of its before/after metric, and the output-set manifest.
    cli_doc = {k: v for k, v in json.loads(cli_report).items() if k not in ("resolve", "episode_conflicts", "output_set")}
    assert json.loads(report.to_json()) == cli_doc
    # The CLI writes numbers in their shortest round-trip form: parsing gives the same bits.
    assert np.array_equal(cleaned[["a_x", "a_y"]].to_numpy(), cli_data[["a_x", "a_y"]].to_numpy())
    assert len(cli_changes) == len(report.changes)
    for mine, theirs in zip(report.changes.itertuples(), cli_changes):
        assert (mine.row, mine.dimension, mine.option_class) == (
            int(theirs["row"]),
            theirs["dimension"],
            int(theirs["cluster"]),
        )
        assert mine.old == float(theirs["old"]) and mine.new == float(theirs["new"])


def test_results_equal_the_clis_for_the_same_file_and_seed(obstacle, tmp_path):
    cleaned, report = concord.clean(obstacle, **FAST)
    assert_same_as_cli(obstacle, cleaned, report, cli_clean(tmp_path, "--detector", "cva", "--seed", "3"))


def test_split_network_results_equal_the_clis_bit_for_bit(obstacle, tmp_path):
    cleaned, report = concord.clean(obstacle, resolution="thesis", detector="ue", epochs=20, seed=5)
    cli_out = cli_clean(tmp_path, "--detector", "ue", "--epochs", "20", "--seed", "5")
    assert_same_as_cli(obstacle, cleaned, report, cli_out)


def test_iterative_cleaning_equals_the_clis(obstacle, tmp_path):
    cleaned, report = concord.clean(obstacle, iterative=True, **FAST)
    assert len(report.passes) == obstacle["trajectory"].nunique()
    cli_out = cli_clean(tmp_path, "--detector", "cva", "--seed", "3", "--iterative")
    assert_same_as_cli(obstacle, cleaned, report, cli_out)


def test_iterative_cleaner_adds_episodes_and_corrects_the_aggregate(obstacle):
    session = concord.IterativeCleaner(continuous={"a_x": (-1, 1), "a_y": (-1, 1)}, **FAST)
    episodes = [g for _, g in obstacle.groupby("trajectory", sort=False)]
    for k, episode in enumerate(episodes[:4]):
        cleaned, report = session.add_episode(episode.reset_index(drop=True))
        assert len(cleaned) == sum(len(e) for e in episodes[: k + 1])
        assert session.rows == len(cleaned)
    # Row ids are positions in the aggregate.
    assert (report.changes["row"] < len(cleaned)).all()
    for change in report.changes.itertuples():
        assert cleaned.loc[change.row, change.dimension] == change.new


@pytest.mark.parametrize("kind", ["pandas", "polars", "pyarrow", "dict"])
def test_nan_and_inf_raise_naming_column_and_row(obstacle, kind):
    for bad in (np.nan, np.inf):
        df = obstacle.copy()
        df.loc[7, "y"] = bad
        with pytest.raises(concord.InputError) as err:
            concord.find_conflicts(as_kind(df, kind), **FAST)
        assert isinstance(err.value, ValueError)
        # polars and pyarrow hold pandas' NaN as a missing value.
        assert "row 7" in str(err.value) and "'y'" in str(err.value), err.value


def test_missing_column_and_wrong_dtype_raise_naming_the_column(obstacle):
    with pytest.raises(concord.InputError, match="unknown column 'a_z'"):
        concord.clean(obstacle, actions=["a_x", "a_z"], **FAST)
    with pytest.raises(concord.InputError, match="unknown column 'ep'"):
        concord.clean(obstacle, episode="ep", **FAST)
    # A text column has no role by default (as in a file); named as a state, it is an error.
    text = obstacle.astype({"x": str})
    with pytest.raises(concord.InputError, match="column 'x'"):
        concord.clean(text, states=["x", "y"], **FAST)
    negative = obstacle.astype({"trajectory": "int64"})
    negative.loc[3, "trajectory"] = -1
    with pytest.raises(concord.InputError, match=r"column 'trajectory', row 3"):
        concord.clean(negative, **FAST)
    nullable = pl.from_pandas(obstacle).with_columns(
        pl.when(pl.int_range(pl.len()) == 5).then(None).otherwise(pl.col("a_x")).alias("a_x")
    )
    with pytest.raises(concord.InputError, match=r"column 'a_x', row 5"):
        concord.clean(nullable, **FAST)


def test_lerobot_names_get_the_files_roles_and_tasks_never_conflict(obstacle):
    """A DataFrame with LeRobot's column names gets the roles a file with them gets (the
    same Rust code decides), and rows of different tasks are never compared."""
    df = pd.DataFrame(
        {
            "index": np.arange(len(obstacle)),
            "episode_index": obstacle["trajectory"],
            "frame_index": obstacle["step"],
            "timestamp": obstacle["step"] / 10.0,
            "task_index": np.zeros(len(obstacle), dtype=np.int64),
            "observation.state.x": obstacle["x"],
            "observation.state.y": obstacle["y"],
            "action.a_x": obstacle["a_x"],
            "action.a_y": obstacle["a_y"],
            "next.done": np.zeros(len(obstacle), dtype=bool),
        }
    )
    one_task = concord.find_conflicts(df, seed=3)
    assert one_task["episode"].tolist() == obstacle["trajectory"].tolist()
    assert {"class_action.a_x", "class_action.a_y"} <= set(one_task.columns)
    cleaned, report = concord.clean(df, seed=3)
    assert len(report.changes) > 0, "the fixture conflicts"
    assert set(report.changes["dimension"]) <= {"action.a_x", "action.a_y"}
    assert list(cleaned.columns) == list(df.columns)
    # The same rows and the same cleaning as the file's own column names give.
    plain, plain_report = concord.clean(obstacle, seed=3)
    assert len(report.changes) == len(plain_report.changes)
    # Every episode its own task: nothing conflicts, nothing changes.
    apart = df.assign(task_index=df["episode_index"])
    cleaned, report = concord.clean(apart, seed=3)
    assert len(report.changes) == 0
    cleaned, report = concord.clean(apart, group=False, seed=3)
    assert len(report.changes) > 0


def test_errors_come_back_as_themselves_from_another_process():
    # What multiprocessing and Ray do with an error raised in a worker: pickle it.
    for error in (concord.InputError("column 'x', row 3: NaN"), concord.ConcordError("training failed")):
        back = pickle.loads(pickle.dumps(error))
        assert type(back) is type(error) and str(back) == str(error)
    assert concord.InputError.__module__ == "concord"


def test_bad_settings_raise_value_errors():
    df = concord.read(TWOGOAL)
    with pytest.raises(concord.InputError, match="threshold"):
        concord.clean(df, threshold=1.5, **FAST)
    with pytest.raises(concord.InputError, match="detector"):
        concord.clean(df, detector="magic")
    with pytest.raises(concord.InputError, match="seed"):
        concord.clean(df, detector="cva", seed=-1)
    with pytest.raises(TypeError):
        concord.clean([[1, 2]], **FAST)


def test_file_errors_are_the_clis_messages(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("x,a_x\n0.1,0.5\n0.2,nan\n0.3,0.1\n")
    done = run_cli("inspect", bad)
    assert done.returncode == 2
    with pytest.raises(concord.InputError) as err:
        concord.read(bad)
    assert done.stderr.strip() == f"concord: error: {err.value}"


def test_progress_reaches_the_callback(obstacle):
    seen = []
    concord.find_conflicts(obstacle, resolution="thesis", detector="ue", epochs=5, progress=lambda *a: seen.append(a))
    assert seen, "no progress reported"
    task, done, total = seen[-1]
    assert isinstance(task, str) and 0 <= done <= total


def test_the_gil_is_released_during_a_call(obstacle):
    # While a worker thread is inside Rust, the main thread keeps running Python: with
    # the GIL held it would not get a single turn until the call returned.
    turns = 0
    started = threading.Event()

    def work():
        started.set()
        concord.clean(obstacle, resolution="thesis", detector="ue", epochs=40, seed=1, progress=False)

    worker = threading.Thread(target=work)
    worker.start()
    started.wait()
    while worker.is_alive():
        turns += 1
        time.sleep(0.001)
    worker.join()
    assert turns > 50, f"the main thread ran only {turns} times while the worker ran"


def test_two_threads_run_concurrently_and_agree(obstacle):
    results = [None, None]

    def work(i):
        results[i] = concord.clean(obstacle, resolution="thesis", detector="ue", epochs=20, seed=2, progress=False)[1].to_json()

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    alone = concord.clean(obstacle, resolution="thesis", detector="ue", epochs=20, seed=2, progress=False)[1].to_json()
    assert results[0] == results[1] == alone


def test_pairwise_conflicts_equal_the_clis_conflict_json(obstacle):
    done = run_cli("conflict", OBSTACLE, "--json", "--top", "4", "--joint")
    assert done.returncode == 0, done.stderr
    theirs = json.loads(done.stdout)
    mine = concord.pairwise_conflicts(obstacle, top_k=4, joint=True)
    # The same published document, but for the file name.
    del theirs["file"]
    assert mine == theirs
    assert mine["schema_version"] == 1
    assert mine["evaluated_pairs"] == theirs["evaluated_pairs"]
    for a, b in zip(mine["dimensions"] + [mine["joint"]], theirs["dimensions"] + [theirs["joint"]]):
        for key in ("name", "matrix_mean", "point_max", "point_partner", "point_mean", "top_pairs"):
            assert a[key] == b[key], key


def test_conflict_plane_draws_wide_states_across_the_conflict(obstacle):
    # Two more state columns in front, a clock and the episode's context: the first two
    # columns no longer see the lateral conflict; the plane does.
    wide = obstacle.assign(clock=obstacle["step"] / 100.0, context=0.01 * obstacle["trajectory"])
    states = ["clock", "context", "x", "y"]
    coordinates, axes = concord.conflict_plane(wide, states=states, actions=["a_x", "a_y"], progress=False)
    assert list(coordinates.columns) == ["row", "across", "along"]
    assert (coordinates["row"].to_numpy() == np.arange(len(wide))).all()
    # The state columns in the table's order (as every result has them), not the argument's.
    states = ["x", "y", "clock", "context"]
    assert list(axes["across"]) == states and list(axes["along"]) == states
    assert axes["across"]["x"] > 0.9, axes
    assert abs(axes["across"]["context"]) < 1e-9, axes
    for axis in ("across", "along"):
        assert abs(sum(w * w for w in axes[axis].values()) - 1.0) < 1e-9
    # A row's coordinate is the weighted sum of its min-max normalised states.
    low, high = wide[states].min(), wide[states].max()
    unit = ((wide[states] - low) / (high - low)).to_numpy()
    expected = unit @ np.array([axes["across"][c] for c in states])
    assert np.allclose(coordinates["across"].to_numpy(), expected, atol=1e-12)
    # Where the two sides have parted, they sit apart across.
    parted = wide["y"].between(0.55, 0.7)
    left = wide["trajectory"].map(wide.groupby("trajectory")["a_x"].min() < -0.5)
    sides = coordinates["across"][parted & left], coordinates["across"][parted & ~left]
    assert len(sides[0]) > 0 and len(sides[1]) > 0
    assert abs(sides[0].mean() - sides[1].mean()) > 0.1
    with pytest.raises(concord.InputError):
        concord.conflict_plane(wide, states=["x"], actions=["a_x", "a_y"], progress=False)


def test_the_audit_rows_read_as_a_data_frame(tmp_path, obstacle):
    """`concord audit`'s points.csv is a table pandas reads: a row per input row, the
    documented columns, and the class memberships audit.json lists."""
    report = tmp_path / "audit"
    done = run_cli(
        "audit", OBSTACLE, "--report", report, "--epochs", "50",
        "--continuous", "a_x=-1,1", "--continuous", "a_y=-1,1",
    )
    assert done.returncode == 0, done.stderr
    points = pd.read_csv(report / "points.csv")
    fields = ["max_conflict", "conflict_partner", "mean", "variance", "class"]
    assert list(points.columns) == ["row", "trajectory", "step"] + [
        f"{f}.{a}" for f in fields for a in ("a_x", "a_y")
    ]
    assert (points["row"].to_numpy() == np.arange(len(obstacle))).all()
    assert (points["trajectory"].to_numpy() == obstacle["trajectory"].to_numpy()).all()
    classes = json.loads((report / "audit.json").read_text())["option_classes"]["classes"]
    assert classes, "the fixture's lateral conflict forms a class"
    for c in classes:
        members = points.loc[points["class.a_x"] == c["id"], "row"].tolist()
        assert members == c["rows"]
