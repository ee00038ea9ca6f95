"""Concord: find and resolve conflicting demonstrations in robot Learning-from-Demonstration
datasets.

When two demonstrators answer the same situation differently (one steers left around an
obstacle, the other right), a policy trained on both learns the average: straight into the
obstacle. Concord finds those conflicts, groups them into option classes and gives each
class one consistent action.

>>> import concord, pandas as pd
>>> df = concord.read("demos.csv")                       # or any DataFrame / Table / dict
>>> rows = concord.find_conflicts(df, seed=0)            # one row per input row
>>> cleaned, report = concord.clean(df, seed=0)          # same type and columns as df
>>> report.changes                                       # every changed value

Data may be a ``pandas.DataFrame``, a ``polars.DataFrame``, a ``pyarrow.Table`` or a dict of
numpy arrays; results come back as the same kind. Columns get their roles exactly as a file's
do on the command line (the Rust core decides: LeRobot's ``episode_index``, ``frame_index``,
``task_index``, ``observation.state*`` and ``action*`` names included; ids, time stamps and
done flags are never states; a guess is a ``UserWarning``), or are named with ``states=``,
``actions=``, ``episode=``, ``step=``, ``group=``. Rows of different groups (tasks) never
conflict.

The work runs in Rust with the GIL released. The same data, settings and seed give the
command line's results bit for bit.
"""

from __future__ import annotations

import json
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import _concord
from ._concord import ConcordError, InputError, __version__
from ._frames import Layout, Nullable, _names, _role, concat, frame, with_columns

__all__ = [
    "ConcordError",
    "InputError",
    "IterativeCleaner",
    "Report",
    "clean",
    "conflict_plane",
    "find_conflicts",
    "pairwise_conflicts",
    "read",
    "__version__",
]

Progress = Callable[[str, int, int], Any]


def __getattr__(name: str) -> Any:
    # `concord.ray` (Ray Data) is imported on first use: `import concord` never needs ray.
    if name == "ray":
        import importlib

        return importlib.import_module(".ray", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def read(
    path,
    *,
    states: str | Sequence[str] | None = None,
    actions: str | Sequence[str] | None = None,
    episode: str | bool | None = None,
    step: str | bool | None = None,
    group: str | bool | None = None,
    discrete: Mapping[str, Sequence[float]] | None = None,
    continuous: Mapping[str, tuple[float, float]] | None = None,
    to: str = "pandas",
):
    """Reads a demonstration file (every format ``concord`` reads: CSV, Concord JSON,
    ``.npy``, ``.npz``, a LeRobot dataset directory, a robomimic or Minari HDF5 file) into a
    table with the columns ``trajectory``, ``step``, ``group`` (when the file has several
    tasks), the state columns and the action columns, one row per file row in file order.

    ``states``/``actions``: column names (a list or a comma-separated string) or a prefix
    ending in ``*``; ``episode``/``step``/``group``: a column name, or ``False`` for none;
    ``discrete={"a": [-1, 0, 1]}`` / ``continuous={"a": (-1, 1)}`` fix an action column's
    kind. ``to``: ``"pandas"``, ``"polars"``, ``"pyarrow"`` or ``"dict"``.

    Raises ``InputError`` (a ``ValueError``) naming the file, line and column of bad data.
    """
    columns = _concord.read(
        str(path),
        states=_names(states),
        actions=_names(actions),
        trajectory=_role(episode),
        step=_role(step),
        group=_role(group),
        discrete=dict(discrete or {}),
        continuous=dict(continuous or {}),
    )
    table = {"trajectory": columns["trajectory"], "step": columns["step"]}
    if len(np.unique(columns["group"])) > 1:
        table["group"] = columns["group"]
    for j, name in enumerate(columns["state_names"]):
        table[name] = columns["states"][:, j]
    for j, name in enumerate(columns["action_names"]):
        table[name] = columns["actions"][:, j]
    if to not in ("pandas", "polars", "pyarrow", "dict"):
        raise InputError(f"to={to!r}: expected 'pandas', 'polars', 'pyarrow' or 'dict'")
    return frame(table, to)


def _settings(
    resolution="joint",
    detector="ue",
    threshold=None,
    mf=None,
    select="kde",
    replacement="split",
    seed=0,
    epochs=None,
    cva_sigma=None,
    warm_start=True,
) -> str:
    """The Rust core's `CleanParams` as JSON; it checks every value."""
    params = json.loads(_concord.default_params())
    given = {
        "resolution": resolution,
        "detector": detector,
        "threshold": threshold,
        "select": select,
        "replacement": replacement,
        "seed": seed,
        "epochs": epochs,
        "warm_start": warm_start,
    }
    if mf is not None:
        given["mf"] = mf
    if cva_sigma is not None:
        given["cva_sigma"] = cva_sigma
    choices = {
        "resolution": ("joint", "thesis"),
        "detector": ("ue", "cva", "consensus", "classifier"),
        "select": ("greedy", "proportional", "kde"),
        "replacement": ("split", "single"),
    }
    for key, allowed in choices.items():
        if given[key] not in allowed:
            raise InputError(f"{key}={given[key]!r}: expected one of {', '.join(map(repr, allowed))}")
    for key, value in given.items():
        if key in ("seed", "epochs") and value is not None and (
            not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0
        ):
            raise InputError(f"{key}={value!r}: expected a non-negative integer")
        params[key] = value.item() if isinstance(value, np.generic) else value
    return json.dumps(params)


def _progress(progress):
    """A callable `(task, done, total)`: the caller's, a tqdm bar when tqdm is installed and
    `progress` is None, or nothing for `progress=False`."""
    if callable(progress):
        return progress
    if progress is False:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    bars = {}

    def update(task, done, total):
        bar = bars.get("bar")
        if bar is None or bars.get("task") != task:
            if bar is not None:
                bar.close()
            bar = bars["bar"] = tqdm(total=total, desc=task, leave=False)
            bars["task"] = task
        bar.update(done - bar.n)
        if done >= total:
            bar.close()
            bars.pop("bar")

    return update


class Report:
    """How a cleaning went.

    Attributes:
        changes: a table (the input's kind) with one row per changed value: ``row`` (the
            row's id: its 0-based position in the input), ``episode``, ``step``,
            ``dimension``, ``old``, ``new``, ``option_class``.
        classes: the option classes, as dicts (``id``, ``dimensions``, ``rows``, ``label``,
            ``rejected``, ``reason``, ...: the ``classes`` of ``report.json``).
        config: the settings that produced it; ``concord.clean(data, **report.config)``
            reproduces it.
        passes: seconds per pass of an iterative cleaning (empty for one pass).
    """

    def __init__(self, result: dict, kind: str):
        self._json = result["report_json"]
        doc = json.loads(self._json)
        self.classes: list[dict] = doc["classes"]
        self.config: dict = doc["config"]
        self.passes: list[float] = list(result["passes"])
        changes = result["changes"]
        position = np.asarray(changes["position"], dtype=np.int64)
        self.changes = frame(
            {
                "row": np.asarray(result["row"], dtype=np.int64)[position],
                "episode": np.asarray(result["trajectory"])[position],
                "step": np.asarray(result["step"])[position],
                "dimension": list(changes["dimension"]),
                "old": np.asarray(changes["old"], dtype=np.float64),
                "new": np.asarray(changes["new"], dtype=np.float64),
                "option_class": np.asarray(changes["class"], dtype=np.int64),
            },
            kind,
        )

    def to_json(self) -> str:
        """``report.json`` exactly as ``concord clean`` writes it (``schema_version`` 1)."""
        return self._json

    def __repr__(self) -> str:
        return f"<concord.Report: {len(self.classes)} option classes, {len(self.changes)} changes>"


def _conflicts_frame(result: dict, layout: Layout) -> Any:
    table = {
        "row": np.asarray(result["row"], dtype=np.int64),
        "episode": np.asarray(result["trajectory"]),
        "step": np.asarray(result["step"]),
    }
    for j, channel in enumerate(result["channels"]):
        table[f"score_{channel}"] = result["score"][:, j]
    table["is_conflict"] = np.asarray(result["is_conflict"], dtype=bool)
    for j, name in enumerate(layout.actions):
        table[f"class_{name}"] = Nullable(None if c < 0 else int(c) for c in result["class"][:, j])
    return frame(table, layout.kind)


def _run(data, *, states, actions, episode, step, group, discrete, continuous, progress, iterative, settings):
    layout = Layout(data, states, actions, episode, step, group)
    result = _concord.clean(
        layout.arrays(data),
        _settings(**settings),
        iterative=iterative,
        discrete=dict(discrete or {}),
        continuous=dict(continuous or {}),
        progress=_progress(progress),
    )
    return layout, result


def find_conflicts(
    data,
    *,
    states=None,
    actions=None,
    episode=None,
    step=None,
    group=None,
    discrete=None,
    continuous=None,
    progress: Progress | bool | None = None,
    **settings,
):
    """Scores every row and finds the option classes, changing nothing.

    Returns a table of the input's kind with one row per input row, in input order:
    ``row`` (0-based position), ``episode``, ``step``, ``score_<action>`` (the detector's
    score normalised to [0, 1]) per action column, ``is_conflict`` (the row is in an option
    class) and ``class_<action>`` (the option class of that action column, or missing).

    Settings (keywords, the ``concord clean`` options): ``resolution`` (``"joint"``, the
    default, or ``"thesis"``: the thesis' per-dimension rule, which alone reads the rest),
    ``detector`` (``"ue"``, ``"cva"``,
    ``"consensus"``, ``"classifier"``), ``threshold`` (``None``: automatic), ``mf``,
    ``select`` (``"greedy"``, ``"proportional"``, ``"kde"``), ``replacement``
    (``"split"``, ``"single"``), ``seed``, ``epochs``, ``cva_sigma``.

    ``progress``: a callable ``(task, done, total)``, ``False`` for none; by default a tqdm
    bar when tqdm is installed.
    """
    layout, result = _run(
        data,
        states=states,
        actions=actions,
        episode=episode,
        step=step,
        group=group,
        discrete=discrete,
        continuous=continuous,
        progress=progress,
        iterative=False,
        settings=settings,
    )
    return _conflicts_frame(result, layout)


def pairwise_conflicts(
    data,
    *,
    states=None,
    actions=None,
    episode=None,
    step=None,
    group=None,
    sigma: float = 0.1,
    top_k: int = 5,
    joint: bool = False,
    pruned: float | None = None,
    progress: Progress | bool | None = None,
) -> dict:
    """The Conflict Value Algorithm alone: ``concord conflict --json``'s document (without
    its ``file``), a dict with ``schema_version``, ``sigma``, ``rows``, ``mode``,
    ``evaluated_pairs``, per action column (``dimensions``; ``joint`` with ``joint=True``)
    the ``matrix_mean``, ``max``, per-row ``point_max``/``point_partner``/``point_mean`` and
    the ``top_pairs``, and ``episode_conflicts`` (which episodes meet head-on, within one
    task). ``pruned``: skip pairs whose state weight is below this tolerance (then every
    value carries its ``error_bound``).
    """
    layout = Layout(data, states, actions, episode, step, group)
    params = json.dumps({"sigma": sigma, "top_k": top_k, "joint": joint, "pruned": pruned})
    return json.loads(_concord.pairwise_conflicts(layout.arrays(data), params, progress=_progress(progress)))


def conflict_plane(
    data,
    *,
    states=None,
    actions=None,
    episode=None,
    step=None,
    group=None,
    sigma: float = 0.1,
    pruned: float | None = None,
    progress: Progress | bool | None = None,
):
    """Two directions to plot wide states on that show their conflicts (the plane of
    ``concord audit``'s plots for more than two state columns).

    The first two state columns need not see a conflict at all. This plane is built from how
    two rows that conflict (the Conflict Value Algorithm with ``sigma``, ``pruned`` as for
    :func:`pairwise_conflicts`) move apart: each row's motion over its episode's next ten
    steps less that of the row it conflicts with most, weighted by the square of the
    conflict. ``across`` is where two options part; ``along`` is the conflicting rows' mean
    motion without that direction.

    Returns ``(coordinates, axes)``: ``coordinates`` is a table of the input's kind with
    ``row`` (0-based position), ``across`` and ``along`` per input row, in input order;
    ``axes`` is ``{"across": {column: weight}, "along": {column: weight}}`` over the state
    columns min-max normalised to [0, 1] (a row's coordinate is the weighted sum). Needs at
    least two state columns.
    """
    layout = Layout(data, states, actions, episode, step, group)
    params = json.dumps({"sigma": sigma, "pruned": pruned})
    result = _concord.conflict_plane(layout.arrays(data), params, progress=_progress(progress))
    names = result["state_names"]
    axes = {
        "across": dict(zip(names, result["across_weights"])),
        "along": dict(zip(names, result["along_weights"])),
    }
    table = {
        "row": np.asarray(result["row"], dtype=np.int64),
        "across": result["across"],
        "along": result["along"],
    }
    return frame(table, layout.kind), axes


def clean(
    data,
    *,
    states=None,
    actions=None,
    episode=None,
    step=None,
    group=None,
    discrete=None,
    continuous=None,
    iterative: bool = False,
    progress: Progress | bool | None = None,
    **settings,
):
    """Finds the option classes and gives each one consistent label.

    Returns ``(cleaned, report)``: ``cleaned`` is the input's kind of table with the
    input's columns and rows, only action values changed; ``report`` is a :class:`Report`.
    ``iterative=True`` runs one pass after each episode (as an interactive loop would) and
    returns the last. Settings and ``progress`` as for :func:`find_conflicts`.
    """
    layout, result = _run(
        data,
        states=states,
        actions=actions,
        episode=episode,
        step=step,
        group=group,
        discrete=discrete,
        continuous=continuous,
        progress=progress,
        iterative=iterative,
        settings=settings,
    )
    cleaned = with_columns(
        data, layout.kind, {name: result["actions"][:, j] for j, name in enumerate(layout.actions)}
    )
    return cleaned, Report(result, layout.kind)


class IterativeCleaner:
    """Interactive correction (HG-DAgger-style loops): add one episode at a time; every
    :meth:`add_episode` corrects the *original* labels of everything added so far, with
    the detector network warm-started from the previous pass.

    Give ``continuous=``/``discrete=`` for the action columns when you can: otherwise their
    kinds and ranges are inferred from the first episode and kept for the rest.
    """

    def __init__(
        self,
        *,
        states=None,
        actions=None,
        episode=None,
        step=None,
        group=None,
        discrete=None,
        continuous=None,
        **settings,
    ):
        self._roles = dict(states=states, actions=actions, episode=episode, step=step, group=group)
        self._session = _concord.Session(
            _settings(**settings), discrete=dict(discrete or {}), continuous=dict(continuous or {})
        )
        self._episodes: list = []

    @property
    def rows(self) -> int:
        """Rows added so far."""
        return self._session.rows

    def add_episode(self, episode_data, *, progress: Progress | bool | None = None):
        """Adds one episode (a table like the others) and cleans the aggregate.

        Returns ``(cleaned, report)`` for everything added so far, in the order added:
        ``cleaned`` is the episodes stacked, in their kind of table, with corrected actions.
        """
        layout = Layout(episode_data, **self._roles)
        if self._episodes and layout.kind != self._kind:
            raise InputError(f"episode is a {layout.kind} table, the earlier ones {self._kind}")
        result = self._session.add(layout.arrays(episode_data), progress=_progress(progress))
        self._kind = layout.kind
        self._episodes.append(episode_data)
        aggregate = concat(self._episodes, layout.kind)
        cleaned = with_columns(
            aggregate, layout.kind, {name: result["actions"][:, j] for j, name in enumerate(layout.actions)}
        )
        return cleaned, Report(result, layout.kind)
