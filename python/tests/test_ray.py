"""concord.ray: one concord.clean per group on Ray Data, in a local Ray instance.

The reference is concord.clean run per group (each group's rows in (episode, step) order),
which is what the Ray path computes; concord.clean on the whole table measures the data's
scales over every group and gives other results (test_the_whole_table_is_not_per_group).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import ray

import concord
import concord.ray

ROOT = Path(__file__).resolve().parents[2]
OBSTACLE = ROOT / "fixtures" / "obstacle2d_demos.csv"
KEY = ["scene", "trajectory", "step"]


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    # One local Ray instance for the module (its start-up is most of these tests' time).
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=200 * 1024**2, ignore_reinit_error=True)
    ray.data.DataContext.get_current().enable_progress_bars = False
    yield
    ray.shutdown()


def scenes() -> pd.DataFrame:
    """Three scenes (the group column; a name concord does not take for a group by itself):
    0 the fixture's 20 demonstrators passing the obstacle left or right; 1 the same on other
    state scales, so scales measured over every scene are not one scene's; 2 only the
    demonstrators that pass on the left, so nothing conflicts. A row id, and a text column
    that must come through as it was."""
    base = concord.read(OBSTACLE)
    left = (base.groupby("trajectory")["a_x"].transform("sum") < 0).to_numpy()
    parts = [
        base.assign(scene=0),
        base.assign(scene=1, trajectory=base["trajectory"] + 100, x=base["x"] * 3.0 + 2.0, y=base["y"] * 0.5),
        base[left].assign(scene=2, trajectory=base["trajectory"][left] + 200, x=base["x"][left] - 1.0),
    ]
    df = pd.concat(parts, ignore_index=True)
    df["instruction"] = np.array(["pass the obstacle", "pass it again", "pass on the left"])[df["scene"]]
    df.insert(0, "index", np.arange(len(df), dtype=np.int64))
    return df


def as_ray(df: pd.DataFrame):
    """The rows shuffled over three blocks: nothing of the input order survives."""
    shuffled = df.sample(frac=1.0, random_state=0).reset_index(drop=True)
    return ray.data.from_pandas([shuffled.iloc[i::3].reset_index(drop=True) for i in range(3)])


def per_group(df: pd.DataFrame, **settings):
    """concord.clean on each scene alone: the cleaned rows and the changes (with the scene)."""
    cleaned, changes = [], []
    for scene, rows in df.groupby("scene", sort=True):
        rows = rows.sort_values(["trajectory", "step"]).reset_index(drop=True)
        out, report = concord.clean(rows, group="scene", progress=False, **settings)
        cleaned.append(out)
        changes.append(report.changes.drop(columns="row").assign(scene=scene))
    return pd.concat(cleaned, ignore_index=True), pd.concat(changes, ignore_index=True)


def by_index(table: pd.DataFrame) -> pd.DataFrame:
    return table.sort_values("index").reset_index(drop=True)


def assert_same_rows(got: pd.DataFrame, want: pd.DataFrame):
    assert list(got.columns) == list(want.columns)
    assert len(got) == len(want)
    got, want = by_index(got), by_index(want)
    for column in want.columns:
        assert np.array_equal(got[column].to_numpy(), want[column].to_numpy()), column


def test_each_group_is_cleaned_as_concord_clean_cleans_it_alone():
    df = scenes()
    want_rows, want_changes = per_group(df, seed=0)
    # The planted conflict is found in both scenes that have it, and nowhere else.
    assert set(want_changes["scene"]) == {0, 1}
    cleaned, changes = concord.ray.clean(as_ray(df), group_by="scene", seed=0, num_partitions=2)
    got_rows = cleaned.to_pandas()
    assert_same_rows(got_rows, want_rows)
    changed = (by_index(got_rows)[["a_x", "a_y"]].to_numpy() != by_index(df)[["a_x", "a_y"]].to_numpy()).sum()
    got_changes = changes.to_pandas()
    assert changed == len(got_changes) == len(want_changes) > 0
    assert list(got_changes.columns) == ["scene", "episode", "step", "dimension", "old", "new", "option_class"]
    order = ["scene", "episode", "step", "dimension"]
    got_changes = got_changes.sort_values(order).reset_index(drop=True)
    want_changes = want_changes.sort_values(order).reset_index(drop=True)
    for column in got_changes.columns:
        assert np.array_equal(got_changes[column].to_numpy(), want_changes[column].to_numpy()), column
    # A change names its row by (group, episode, step): its old value is the input's.
    rows = df.set_index(KEY)
    for change in got_changes.itertuples():
        assert rows.loc[(change.scene, change.episode, change.step), change.dimension] == change.old


def test_settings_reach_every_group():
    df = scenes()
    settings = dict(resolution="thesis", detector="cva", seed=3)
    want_rows, want_changes = per_group(df, **settings)
    assert len(want_changes) > 0
    cleaned, _ = concord.ray.clean(as_ray(df), group_by="scene", num_partitions=2, **settings)
    assert_same_rows(cleaned.to_pandas(), want_rows)


def test_the_whole_table_is_not_per_group():
    """What docs/python.md says: concord.clean on the whole table measures the data's scales
    (state ranges, step length, action spread, motion model) over every group. A scene that
    is a copy of another (on other episodes) changes nothing; one on other scales does."""
    base = concord.read(OBSTACLE).assign(scene=0)
    copy = base.assign(scene=1, trajectory=base["trajectory"] + 100)
    rescaled = copy.assign(x=copy["x"] * 3.0 + 2.0, y=copy["y"] * 0.5)
    for other, same in ((copy, True), (rescaled, False)):
        df = pd.concat([base, other], ignore_index=True)
        whole, report = concord.clean(df, group="scene", seed=0, progress=False)
        alone, changes = per_group(df, seed=0)
        assert len(report.changes) > 0 and len(changes) > 0
        assert np.array_equal(whole[["a_x", "a_y"]].to_numpy(), alone[["a_x", "a_y"]].to_numpy()) == same


def test_bad_input_fails_before_anything_runs():
    ds = as_ray(scenes())
    with pytest.raises(concord.InputError, match="group_by: unknown column 'task'; available: index, "):
        concord.ray.clean(ds, group_by="task")
    with pytest.raises(concord.InputError, match="group_by"):
        concord.ray.clean(ds, group_by=["scene"])
    with pytest.raises(concord.InputError, match="unknown column 'a_z'"):
        concord.ray.clean(ds, group_by="scene", actions=["a_x", "a_z"])
    with pytest.raises(concord.InputError, match="detector"):
        concord.ray.clean(ds, group_by="scene", detector="magic")
    with pytest.raises(concord.InputError, match="a step column"):
        concord.ray.clean(ds.drop_columns(["step"]), group_by="scene")
    with pytest.raises(TypeError, match="group_by names the group column"):
        concord.ray.clean(ds, group_by="scene", group="scene")
    with pytest.raises(TypeError, match="ray.data.Dataset"):
        concord.ray.clean(scenes(), group_by="scene")


def test_errors_on_a_worker_come_back_as_input_errors():
    # Raised by concord.ray on the worker: rows of a group that cannot be put in order.
    df = scenes()
    df.loc[df["scene"] == 1, "step"] = 0
    cleaned, _ = concord.ray.clean(as_ray(df), group_by="scene", num_partitions=2)
    with pytest.raises(concord.InputError, match=r"group scene=1: two rows have trajectory 100 and step 0"):
        cleaned.to_pandas()
    # Raised by the Rust core on the worker: a value only the data shows is bad.
    df = scenes()
    df.loc[df.index[df["scene"] == 2][5], "y"] = np.nan
    _, changes = concord.ray.clean(as_ray(df), group_by="scene", num_partitions=2)
    with pytest.raises(concord.InputError, match=r"column 1 \('y'\): NaN is not a finite number"):
        changes.to_pandas()


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ))


def test_concord_imports_without_ray_and_says_how_to_get_it():
    done = run_python("import sys, concord; assert 'ray' not in sys.modules, 'ray imported'")
    assert done.returncode == 0, done.stderr
    done = run_python(
        "import sys; sys.modules['ray'] = None\n"
        "import concord\n"
        "try:\n"
        "    concord.ray\n"
        "except ImportError as err:\n"
        "    print(err)\n"
    )
    assert done.returncode == 0, done.stderr
    assert 'pip install "ray[data]"' in done.stdout, done.stdout
    # With Ray installed the attribute is the module.
    assert concord.ray is sys.modules["concord.ray"]
