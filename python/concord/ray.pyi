"""Type stubs of concord.ray (see the docstrings in ray.py)."""

from typing import Any, Literal, Mapping, Sequence

from ray.data import Dataset

Columns = str | Sequence[str] | None

def clean(
    dataset: Dataset,
    *,
    group_by: str,
    states: Columns = ...,
    actions: Columns = ...,
    episode: str | None = ...,
    step: str | None = ...,
    discrete: Mapping[str, Sequence[float]] | None = ...,
    continuous: Mapping[str, tuple[float, float]] | None = ...,
    iterative: bool = ...,
    num_partitions: int | None = ...,
    map_groups_args: Mapping[str, Any] | None = ...,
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
) -> tuple[Dataset, Dataset]: ...
