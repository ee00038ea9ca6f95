"""Concord on Ray Data: every group (task) cleaned on its own, on as many workers as Ray has.

Conflicts never cross groups, so a dataset partitions by its group column and each group is
one :func:`concord.clean` call on one worker (``Dataset.groupby(group_by).map_groups``):

>>> import concord.ray, ray
>>> ds = ray.data.read_parquet("demos/")            # episode_index, frame_index, task_index, ...
>>> cleaned, changes = concord.ray.clean(ds, group_by="task_index", seed=0)
>>> cleaned.write_parquet("demos-cleaned/")         # the input's columns, corrected actions
>>> changes.to_pandas()                             # task_index, episode, step, dimension, ...

Both results are lazy ``ray.data.Dataset``\\ s. The result of a group is exactly
``concord.clean`` on that group's rows in (episode, step) order, which is not always what
``concord.clean`` on the whole table gives: the data's scales are measured per group (see
"Ray Data" in docs/python.md).

Needs Ray Data (``pip install "ray[data]"``); ``import concord`` does not.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from . import InputError, _settings
from . import clean as _clean_table
from ._frames import Layout

try:
    import pyarrow as pa
    import ray.data
except ImportError as err:
    raise ImportError(
        f'concord.ray needs Ray Data, which is not installed ({err}): pip install "ray[data]"'
    ) from err

__all__ = ["clean"]


def _layout(dataset: Any, group_by: str, states, actions, episode, step) -> Layout:
    """Every column's role, decided once on the driver from the dataset's schema by the same
    code as :func:`concord.clean` (so a guess warns once, and a bad name fails before any
    work is scheduled), then handed to every group by name."""
    if not isinstance(group_by, str) or not group_by:
        raise InputError(f"group_by={group_by!r}: expected the name of one column")
    schema = dataset.schema()
    if schema is None:
        raise InputError("the dataset has no rows and no columns")
    names = list(schema.names)
    if group_by not in names:
        raise InputError(f"group_by: unknown column '{group_by}'; available: {', '.join(names)}")
    numeric = [_numeric(t) for t in schema.types]
    # Warnings name the line that called concord.ray.clean.
    layout = Layout.of_schema(names, numeric, states, actions, episode, step, group_by, stacklevel=4)
    if layout.episode is None or layout.step is None:
        missing = "an episode" if layout.episode is None else "a step"
        raise InputError(
            f"concord.ray needs {missing} column to put each group's rows in order (Ray "
            "delivers a group's rows in no particular order); name it with episode=/step="
        )
    return layout


def _numeric(arrow_type: Any) -> bool:
    """Whether a column of this schema type holds numbers (as a pandas numeric dtype does)."""
    if isinstance(arrow_type, pa.DataType):
        return bool(
            pa.types.is_integer(arrow_type) or pa.types.is_floating(arrow_type) or pa.types.is_boolean(arrow_type)
        )
    # A pandas-backed block's schema holds numpy dtypes.
    return getattr(arrow_type, "kind", "") in ("f", "i", "u", "b")


def _in_order(batch, roles: Layout):
    """The group's rows sorted by (episode, step); an error when two share both, since their
    order (and so the result) would depend on how Ray delivered them."""
    episode = batch[roles.episode].to_numpy()
    step = batch[roles.step].to_numpy()
    order = np.lexsort((step, episode))
    episode, step = episode[order], step[order]
    same = np.flatnonzero((episode[1:] == episode[:-1]) & (step[1:] == step[:-1]))
    if len(same):
        key, e, s = (_scalar(v) for v in (batch[roles.group].iloc[0], episode[same[0]], step[same[0]]))
        raise InputError(
            f"group {roles.group}={key!r}: two rows have {roles.episode} {e!r} and {roles.step} "
            f"{s!r}; concord.ray needs (episode, step) unique within a group to order its rows"
        )
    return batch.iloc[order].reset_index(drop=True)


def _scalar(value: Any) -> Any:
    """A numpy scalar as the Python value it holds (for messages)."""
    return value.item() if isinstance(value, np.generic) else value


def _clean_group(batch, *, output: str, roles: Layout, options: dict):
    """One group's ``concord.clean``: its cleaned rows (``output="rows"``) or its changes."""
    import pandas as pd

    rows = _in_order(batch, roles)
    cleaned, report = _clean_table(
        rows,
        states=roles.states,
        actions=roles.actions,
        episode=roles.episode,
        step=roles.step,
        group=roles.group,
        progress=False,
        **options,
    )
    if output == "rows":
        return cleaned
    changes = report.changes
    return pd.DataFrame(
        {
            # The group's own values and type, one per change.
            roles.group: rows[roles.group].iloc[np.zeros(len(changes), dtype=np.int64)].to_numpy(),
            "episode": changes["episode"].to_numpy(dtype=np.int64),
            "step": changes["step"].to_numpy(dtype=np.int64),
            "dimension": pd.array(changes["dimension"].tolist(), dtype=object),
            "old": changes["old"].to_numpy(dtype=np.float64),
            "new": changes["new"].to_numpy(dtype=np.float64),
            "option_class": changes["option_class"].to_numpy(dtype=np.int64),
        }
    )


def clean(
    dataset: Any,
    *,
    group_by: str,
    states: str | Sequence[str] | None = None,
    actions: str | Sequence[str] | None = None,
    episode: str | None = None,
    step: str | None = None,
    discrete: Mapping[str, Sequence[float]] | None = None,
    continuous: Mapping[str, tuple[float, float]] | None = None,
    iterative: bool = False,
    num_partitions: int | None = None,
    map_groups_args: Mapping[str, Any] | None = None,
    **settings,
) -> tuple[Any, Any]:
    """Cleans a ``ray.data.Dataset`` one group at a time: ``concord.clean`` on each group's
    rows, through ``dataset.groupby(group_by).map_groups(..., batch_format="pandas")``.

    Returns ``(cleaned, changes)``, two lazy ``ray.data.Dataset``\\ s:

    - ``cleaned``: the input's columns and rows, only action values changed, group by group
      (each group's rows together, in (episode, step) order; the groups in the order Ray's
      shuffle gives them);
    - ``changes``: one row per changed value: ``group_by`` (the group's key), ``episode``,
      ``step``, ``dimension``, ``old``, ``new``, ``option_class`` (numbered within its
      group). ``(group_by, episode, step)`` is the changed row.

    Each runs the cleaning when it is consumed (``write_parquet``, ``to_pandas``, ...), so
    consuming both runs it twice, with the same result (the cleaning is deterministic);
    consume only ``cleaned`` and the changes cost nothing.

    ``group_by`` names the group (task) column: the partitioning key, never a state. Column
    roles (``states``, ``actions``, ``episode``, ``step``), ``discrete``/``continuous``,
    ``iterative`` and the settings (``resolution``, ``detector``, ``threshold``, ``mf``,
    ``select``, ``replacement``, ``seed``, ``epochs``, ``cva_sigma``, ``warm_start``) are
    those of :func:`concord.clean`; roles are decided once from the schema. An episode and a
    step column are required: they put each group's rows in order. ``num_partitions``: Ray's
    ``groupby(..., num_partitions=)`` (how many shuffle partitions the groups are hashed
    into; Ray's default is ``DataContext.default_hash_shuffle_parallelism``, 200 in Ray 2.61,
    one task each: give about the number of CPUs on a small cluster); ``map_groups_args``: more
    keywords for Ray's ``map_groups`` (``num_cpus=``, ``memory=``, ``concurrency=``). Each
    group must fit in one worker's memory.

    Raises ``InputError`` (a ``ValueError``) for a missing group column, an unknown column
    name or a bad setting before anything runs, and, when the data is read, for bad values
    and for two rows of a group with the same episode and step.
    """
    for key in ("group", "progress"):
        if key in settings:
            raise TypeError(
                f"concord.ray.clean() takes no {key}= ("
                + ("group_by names the group column" if key == "group" else "Ray shows its own progress")
                + ")"
            )
    if not isinstance(dataset, ray.data.Dataset):
        raise TypeError(f"dataset must be a ray.data.Dataset, not {type(dataset).__module__}.{type(dataset).__name__}")
    _settings(**settings)  # every setting checked now, not on a worker
    roles = _layout(dataset, group_by, states, actions, episode, step)
    options = dict(
        discrete=dict(discrete or {}), continuous=dict(continuous or {}), iterative=iterative, **settings
    )
    extra = dict(map_groups_args or {})
    grouped = dataset.groupby(group_by, num_partitions=num_partitions)

    def stage(output: str):
        return grouped.map_groups(
            _clean_group,
            batch_format="pandas",
            fn_kwargs={"output": output, "roles": roles, "options": options},
            **extra,
        )

    return stage("rows"), stage("changes")
