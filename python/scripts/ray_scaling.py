"""The single-machine figures behind concord.ray's plan (docs/python.md, "Ray Data").

    python python/scripts/ray_scaling.py            # needs concord and ray[data] installed

1. ``concord.clean`` (defaults) on one group of ``n`` rows, single-threaded
   (``RAYON_NUM_THREADS=1``, set below before concord loads): the cost of one group on one
   core, at several sizes, to see how it grows with a group's rows, and the peak memory the
   call adds to the process (Linux: ``VmHWM`` after resetting it through
   ``/proc/self/clear_refs``, minus the resident size before the call).
2. Whole table against per group, on two groups: the fixture, and a copy of it on new
   episodes either on the same state scales or on other ones (``x * 3 + 2``, ``y * 0.5``):
   how many action values ``concord.clean`` on the whole table sets differently from
   ``concord.clean`` on each group alone (what ``concord.ray.clean`` computes).
3. ``concord.ray.clean`` over ``G`` equal groups on a local Ray instance with every core,
   against the same groups cleaned one after another in this process: what Ray's shuffle
   and scheduling add on one machine.

The data: copies of the Obstacle2D fixture (20 demonstrators passing an obstacle left or
right), each copy new episodes with its states and actions jittered (seeded), so a group of
``n`` rows holds about ``n / 51`` demonstrations of the same conflict.
"""

from __future__ import annotations

import os

os.environ.setdefault("RAYON_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import concord  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BASE = concord.read(ROOT / "fixtures" / "obstacle2d_demos.csv")


def group(rows: int, key: int, seed: int) -> pd.DataFrame:
    """About `rows` rows of jittered fixture copies, with group `key`."""
    rng = np.random.default_rng(seed)
    copies = max(1, round(rows / len(BASE)))
    parts = []
    for c in range(copies):
        noise = lambda: rng.normal(0.0, 0.005, len(BASE))  # noqa: E731
        parts.append(
            BASE.assign(
                trajectory=BASE["trajectory"] + 1000 * c,
                x=BASE["x"] + noise(),
                y=BASE["y"] + noise(),
                a_x=np.clip(BASE["a_x"] + noise(), -1, 1),
                a_y=np.clip(BASE["a_y"] + noise(), -1, 1),
            )
        )
    return pd.concat(parts, ignore_index=True).assign(task_index=key)


def _status(key: str) -> int:
    """A ``/proc/self/status`` figure in bytes (``VmRSS``, ``VmHWM``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024
    raise KeyError(key)


def peak_added(f):
    """``f()`` and the peak resident memory it added to the process, in bytes."""
    Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to the current VmRSS
    before = _status("VmRSS")
    out = f()
    return out, _status("VmHWM") - before


def timed(f):
    start = time.perf_counter()
    out = f()
    return time.perf_counter() - start, out


def main():
    print(f"python {sys.version.split()[0]}, concord {concord.__version__}, load {os.getloadavg()[0]:.1f}")
    print("1. one group, one core (RAYON_NUM_THREADS=1), concord.clean defaults")
    for rows in (1_000, 4_000, 16_000, 64_000):
        df = group(rows, 0, seed=rows)
        (seconds, (_, report)), memory = peak_added(lambda: timed(lambda: concord.clean(df, progress=False)))
        print(
            f"   {len(df):>7,} rows: {seconds:7.2f} s  {len(df) / seconds:>9,.0f} rows/s  "
            f"peak +{memory / 2**20:6.1f} MiB  {len(report.classes)} classes, {len(report.changes)} changes"
        )

    print("2. two groups: concord.clean on the whole table against each group alone, defaults")
    base = BASE.assign(scene=0)
    copy = base.assign(scene=1, trajectory=base["trajectory"] + 100)
    rescaled = copy.assign(x=copy["x"] * 3.0 + 2.0, y=copy["y"] * 0.5)
    for name, other in (("same scales", copy), ("other scales", rescaled)):
        df = pd.concat([base, other], ignore_index=True)
        whole, report = concord.clean(df, group="scene", progress=False)
        alone = [concord.clean(rows, group="scene", progress=False) for _, rows in df.groupby("scene", sort=True)]
        per_group = pd.concat([cleaned for cleaned, _ in alone], ignore_index=True)
        actions = ["a_x", "a_y"]
        differ = int((whole[actions].to_numpy() != per_group[actions].to_numpy()).sum())
        print(
            f"   {name}: {len(df):,} rows; whole table {len(report.changes)} changes, per group "
            f"{sum(len(r.changes) for _, r in alone)}; {differ} of {len(df) * len(actions):,} action values differ"
        )

    import ray

    from concord import ray as concord_ray

    cpus = os.cpu_count()
    seconds, _ = timed(
        lambda: ray.init(
            num_cpus=cpus,
            include_dashboard=False,
            # Every worker single-threaded, as the sequential runs: the speed-up is Ray's alone.
            runtime_env={"env_vars": {"RAYON_NUM_THREADS": "1"}},
            logging_level="warning",
        )
    )
    ray.data.DataContext.get_current().enable_progress_bars = False
    print(f"3. concord.ray.clean on a local Ray instance, {cpus} CPUs (ray.init {seconds:.1f} s), defaults")
    # Workers start and import concord on the first run; not part of the figures.
    concord_ray.clean(ray.data.from_pandas(group(1_000, 0, seed=0)), group_by="task_index")[0].materialize()
    for groups, rows in ((32, 2_000), (8, 16_000)):
        df = pd.concat([group(rows, g, seed=g) for g in range(groups)], ignore_index=True)
        seconds, _ = timed(lambda: [concord.clean(g, progress=False) for _, g in df.groupby("task_index", sort=True)])
        print(f"   {groups} groups of {rows:,} rows ({len(df):,} rows): one after another here {seconds:7.2f} s")
        ds = ray.data.from_pandas(df).repartition(cpus * 2).materialize()
        for partitions in (None, cpus * 2):
            cleaned, _ = concord_ray.clean(ds, group_by="task_index", num_partitions=partitions)
            seconds, out = timed(lambda: cleaned.materialize())
            assert out.count() == len(df)
            print(f"      concord.ray.clean, num_partitions={partitions}: {seconds:7.2f} s")
    ray.shutdown()
    print(f"load {os.getloadavg()[0]:.1f}")

if __name__ == "__main__":
    main()
