"""Type stubs of the concord package (see the docstrings in __init__.py)."""

from os import PathLike
from typing import Any, Callable, Literal, Mapping, Sequence, TypeVar

from . import ray as ray  # imported on first use of `concord.ray`; needs ray[data]

__version__: str

class InputError(ValueError):
    """Bad input data or settings; the message names the column and row."""

class ConcordError(RuntimeError):
    """A pipeline step failed on valid input."""

Table = TypeVar("Table")  # pandas.DataFrame | polars.DataFrame | pyarrow.Table | dict
Progress = Callable[[str, int, int], Any]
Columns = str | Sequence[str] | None
Role = str | Literal[False] | None

def read(
    path: str | PathLike[str],
    *,
    states: Columns = ...,
    actions: Columns = ...,
    episode: Role = ...,
    step: Role = ...,
    group: Role = ...,
    discrete: Mapping[str, Sequence[float]] | None = ...,
    continuous: Mapping[str, tuple[float, float]] | None = ...,
    to: Literal["pandas", "polars", "pyarrow", "dict"] = ...,
) -> Any: ...

class Report:
    changes: Any
    classes: list[dict[str, Any]]
    config: dict[str, Any]
    passes: list[float]
    def to_json(self) -> str: ...

def find_conflicts(
    data: Table,
    *,
    states: Columns = ...,
    actions: Columns = ...,
    episode: Role = ...,
    step: Role = ...,
    group: Role = ...,
    discrete: Mapping[str, Sequence[float]] | None = ...,
    continuous: Mapping[str, tuple[float, float]] | None = ...,
    progress: Progress | bool | None = ...,
    resolution: Literal["joint", "thesis"] = ...,
    detector: Literal["ue", "cva", "consensus", "classifier"] = ...,
    threshold: float | None = ...,
    mf: float | None = ...,
    select: Literal["greedy", "proportional", "kde"] = ...,
    replacement: Literal["split", "single"] = ...,
    seed: int = ...,
    epochs: int | None = ...,
    cva_sigma: float | None = ...,
    warm_start: bool = ...,
) -> Table: ...

def clean(
    data: Table,
    *,
    states: Columns = ...,
    actions: Columns = ...,
    episode: Role = ...,
    step: Role = ...,
    group: Role = ...,
    discrete: Mapping[str, Sequence[float]] | None = ...,
    continuous: Mapping[str, tuple[float, float]] | None = ...,
    iterative: bool = ...,
    progress: Progress | bool | None = ...,
    resolution: Literal["joint", "thesis"] = ...,
    detector: Literal["ue", "cva", "consensus", "classifier"] = ...,
    threshold: float | None = ...,
    mf: float | None = ...,
    select: Literal["greedy", "proportional", "kde"] = ...,
    replacement: Literal["split", "single"] = ...,
    seed: int = ...,
    epochs: int | None = ...,
    cva_sigma: float | None = ...,
    warm_start: bool = ...,
) -> tuple[Table, Report]: ...

def pairwise_conflicts(
    data: Table,
    *,
    states: Columns = ...,
    actions: Columns = ...,
    episode: Role = ...,
    step: Role = ...,
    group: Role = ...,
    sigma: float = ...,
    top_k: int = ...,
    joint: bool = ...,
    pruned: float | None = ...,
    progress: Progress | bool | None = ...,
) -> dict[str, Any]: ...

def conflict_plane(
    data: Table,
    *,
    states: Columns = ...,
    actions: Columns = ...,
    episode: Role = ...,
    step: Role = ...,
    group: Role = ...,
    sigma: float = ...,
    pruned: float | None = ...,
    progress: Progress | bool | None = ...,
) -> tuple[Table, dict[str, dict[str, float]]]: ...

class IterativeCleaner:
    def __init__(
        self,
        *,
        states: Columns = ...,
        actions: Columns = ...,
        episode: Role = ...,
        step: Role = ...,
        group: Role = ...,
        discrete: Mapping[str, Sequence[float]] | None = ...,
        continuous: Mapping[str, tuple[float, float]] | None = ...,
        resolution: Literal["joint", "thesis"] = ...,
        detector: Literal["ue", "cva", "consensus", "classifier"] = ...,
        threshold: float | None = ...,
        mf: float | None = ...,
        select: Literal["greedy", "proportional", "kde"] = ...,
        replacement: Literal["split", "single"] = ...,
        seed: int = ...,
        epochs: int | None = ...,
        cva_sigma: float | None = ...,
        warm_start: bool = ...,
    ) -> None: ...
    @property
    def rows(self) -> int: ...
    def add_episode(self, episode_data: Table, *, progress: Progress | bool | None = ...) -> tuple[Table, Report]: ...
