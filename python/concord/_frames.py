"""Tables in and out: pandas, polars, pyarrow and dicts of numpy arrays.

Everything here converts; nothing computes. Inputs become float64 arrays handed to the Rust
core, and results come back as the caller's kind of table.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

import warnings

from ._concord import InputError
from ._concord import roles as roles_of

U32_MAX = 2**32 - 1


def kind_of(data: Any) -> str:
    """'pandas', 'polars', 'pyarrow' or 'dict'; a TypeError for anything else."""
    module = type(data).__module__.split(".")[0]
    name = type(data).__name__
    if module == "pandas" and name == "DataFrame":
        return "pandas"
    if module == "polars" and name == "DataFrame":
        return "polars"
    if module == "pyarrow" and name == "Table":
        return "pyarrow"
    if isinstance(data, Mapping):
        return "dict"
    raise TypeError(
        "data must be a pandas.DataFrame, a polars.DataFrame, a pyarrow.Table or a dict of "
        f"arrays, not {type(data).__module__}.{name}"
    )


def column_names(data: Any, kind: str) -> list[str]:
    if kind == "pandas":
        return [str(c) for c in data.columns]
    if kind in ("polars", "pyarrow"):
        return list(data.column_names) if kind == "pyarrow" else list(data.columns)
    return [str(c) for c in data.keys()]


def raw_column(data: Any, kind: str, name: str) -> np.ndarray:
    """One column as a numpy array (no copy where the library allows it)."""
    if kind == "pandas":
        column = data[name]
        if column.isna().any() and column.dtype.kind not in "fc":
            row = int(np.flatnonzero(column.isna().to_numpy())[0])
            raise InputError(f"column '{name}', row {row}: a missing value")
        return column.to_numpy()
    if kind == "polars":
        column = data.get_column(name)
        if column.null_count() > 0:
            row = int(np.flatnonzero(column.is_null().to_numpy())[0])
            raise InputError(f"column '{name}', row {row}: a missing value")
        return column.to_numpy()
    if kind == "pyarrow":
        column = data.column(name)
        if column.null_count > 0:
            mask = column.is_null().to_numpy(zero_copy_only=False)
            raise InputError(f"column '{name}', row {int(np.flatnonzero(mask)[0])}: a missing value")
        return column.to_numpy()
    return np.asarray(data[name])


def float_column(data: Any, kind: str, name: str) -> np.ndarray:
    values = raw_column(data, kind, name)
    if values.ndim != 1:
        raise InputError(f"column '{name}': expected one value per row, got shape {values.shape}")
    if values.dtype.kind not in "fiub":
        raise InputError(f"column '{name}': dtype {values.dtype} is not numeric")
    return values.astype(np.float64, copy=False)


def index_column(data: Any, kind: str, name: str) -> np.ndarray:
    """An episode or step column: non-negative integers below 2^32, as uint32."""
    values = raw_column(data, kind, name)
    if values.dtype.kind not in "fiu":
        raise InputError(f"column '{name}': dtype {values.dtype} is not an integer")
    if values.dtype.kind == "f":
        bad = ~np.isfinite(values) | (values != np.round(values))
    else:
        bad = np.zeros(len(values), dtype=bool)
    bad |= (values < 0) | (values > U32_MAX)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"column '{name}', row {row}: {values[row]!r} is not a non-negative integer")
    return values.astype(np.uint32)


class Layout:
    """Which columns of a table are states, actions, episode, step and group: decided by the
    Rust core exactly as for a file (the same names, the same errors, the same guesses)."""

    def __init__(self, data: Any, states=None, actions=None, episode=None, step=None, group=None):
        self.kind = kind_of(data)
        names = column_names(data, self.kind)
        numeric = [raw_column(data, self.kind, n).dtype.kind in "fiub" for n in names]
        # A guess warns the caller of the public function that made this Layout.
        self._decide(names, numeric, (states, actions, episode, step, group), stacklevel=4)

    @classmethod
    def of_schema(
        cls, names, numeric, states=None, actions=None, episode=None, step=None, group=None, *, stacklevel: int
    ) -> "Layout":
        """The layout of columns known only by name and whether they hold numbers (a
        schema, no data: ``concord.ray``); ``stacklevel`` as for ``warnings.warn`` here."""
        layout = cls.__new__(cls)
        layout.kind = None
        layout._decide(names, numeric, (states, actions, episode, step, group), stacklevel=stacklevel + 1)
        return layout

    def _decide(self, names, numeric, asked, *, stacklevel: int):
        states, actions, episode, step, group = asked
        roles, self.warnings = roles_of(
            names,
            numeric,
            states=_names(states),
            actions=_names(actions),
            trajectory=_role(episode),
            step=_role(step),
            group=_role(group),
        )
        for warning in self.warnings:
            warnings.warn(warning, stacklevel=stacklevel)
        used = lambda role: [name for name, r, _ in roles if r == role]  # noqa: E731
        self.states = used("state")
        self.actions = used("action")
        self.episode = next(iter(used("trajectory")), None)
        self.step = next(iter(used("step")), None)
        self.group = next(iter(used("group")), None)

    def arrays(self, data: Any) -> dict:
        """What the Rust core takes: C-contiguous float64 matrices, names, uint32 ids."""

        def matrix(cols):
            return np.ascontiguousarray(
                np.column_stack([float_column(data, self.kind, c) for c in cols]), dtype=np.float64
            )

        return {
            "states": matrix(self.states),
            "actions": matrix(self.actions),
            "state_names": list(self.states),
            "action_names": list(self.actions),
            "trajectory": None if self.episode is None else index_column(data, self.kind, self.episode),
            "step": None if self.step is None else index_column(data, self.kind, self.step),
            "group": None if self.group is None else group_column(data, self.kind, self.group),
        }


def group_column(data: Any, kind: str, name: str) -> np.ndarray:
    """A group (task) column: integer ids, or task names numbered by first appearance."""
    values = raw_column(data, kind, name)
    if values.dtype.kind in "fiu":
        return index_column(data, kind, name)
    _, first, inverse = np.unique(values.astype(str), return_index=True, return_inverse=True)
    # Ids in order of first appearance, as a file's text group column gets them.
    rank = np.empty(len(first), dtype=np.uint32)
    rank[np.argsort(first)] = np.arange(len(first), dtype=np.uint32)
    return rank[inverse]


def _names(value):
    """A list of column names (or a comma-separated string, or a 'prefix*') for the core."""
    if value is None:
        return None
    if isinstance(value, str):
        return [v.strip() for v in value.split(",")]
    return list(value)


def _role(value):
    """An optional column for the core: None (automatic), '' (none) or its name."""
    if value is False:
        return ""
    return value


def with_columns(data: Any, kind: str, replace: dict[str, np.ndarray]) -> Any:
    """A copy of `data` with the named columns' values replaced, in each column's dtype
    when the new values fit it (a discrete action column of integers stays integers)."""

    def cast(old_dtype, values):
        if old_dtype.kind in "iu" and np.all(values == np.round(values)):
            return values.astype(old_dtype)
        return values

    if kind == "pandas":
        out = data.copy()
        for name, values in replace.items():
            out[name] = cast(out[name].dtype, values)
        return out
    if kind == "polars":
        import polars as pl

        series = []
        for name, values in replace.items():
            old = data.get_column(name)
            new = pl.Series(name, values)
            if old.dtype.is_integer() and np.all(values == np.round(values)):
                new = new.cast(old.dtype)
            series.append(new)
        return data.with_columns(series)
    if kind == "pyarrow":
        import pyarrow as pa

        out = data
        for name, values in replace.items():
            i = out.column_names.index(name)
            old_type = out.schema.field(i).type
            new = pa.array(values)
            if pa.types.is_integer(old_type) and np.all(values == np.round(values)):
                new = new.cast(old_type)
            out = out.set_column(i, name, new)
        return out
    out = {k: np.asarray(v) for k, v in data.items()}
    for name, values in replace.items():
        out[name] = cast(out[name].dtype, values)
    return out


class Nullable(list):
    """Integers with missing values (`None`), for a column such as an option class."""


def frame(columns: dict[str, Any], kind: str) -> Any:
    """A table of `kind` from named columns: numpy arrays, lists of strings, or
    :class:`Nullable` integers."""
    if kind == "pandas":
        import pandas as pd

        return pd.DataFrame(
            {k: pd.array(v, dtype="Int64") if isinstance(v, Nullable) else v for k, v in columns.items()}
        )
    if kind == "polars":
        import polars as pl

        return pl.DataFrame(
            [pl.Series(k, list(v), dtype=pl.Int64) if isinstance(v, Nullable) else pl.Series(k, v) for k, v in columns.items()]
        )
    if kind == "pyarrow":
        import pyarrow as pa

        return pa.table({k: pa.array(list(v), type=pa.int64()) if isinstance(v, Nullable) else pa.array(v) for k, v in columns.items()})
    # A dict of numpy arrays has no missing integers: a missing option class is -1.
    return {
        k: np.array([-1 if x is None else x for x in v], dtype=np.int64) if isinstance(v, Nullable) else np.asarray(v)
        for k, v in columns.items()
    }


def concat(parts: list, kind: str) -> Any:
    """Tables of one kind stacked row-wise."""
    if kind == "pandas":
        import pandas as pd

        return pd.concat(parts, ignore_index=True)
    if kind == "polars":
        import polars as pl

        return pl.concat(parts)
    if kind == "pyarrow":
        import pyarrow as pa

        return pa.concat_tables(parts)
    return {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in parts[0]}
