"""The native module (PyO3). Use the functions of `concord` instead."""

from typing import Any, Callable

__version__: str
REPORT_VERSION: int

class InputError(ValueError): ...
class ConcordError(RuntimeError): ...

def read(
    path: str,
    states: list[str] | None = ...,
    actions: list[str] | None = ...,
    trajectory: str | None = ...,
    step: str | None = ...,
    group: str | None = ...,
    discrete: dict[str, list[float]] = ...,
    continuous: dict[str, tuple[float, float]] = ...,
) -> dict[str, Any]: ...
def roles(
    names: list[str],
    numeric: list[bool],
    states: list[str] | None = ...,
    actions: list[str] | None = ...,
    trajectory: str | None = ...,
    step: str | None = ...,
    group: str | None = ...,
) -> tuple[list[tuple[str, str, str]], list[str]]: ...
def clean(
    columns: dict[str, Any],
    params_json: str,
    iterative: bool = ...,
    discrete: dict[str, list[float]] = ...,
    continuous: dict[str, tuple[float, float]] = ...,
    progress: Callable[[str, int, int], Any] | None = ...,
) -> dict[str, Any]: ...
def pairwise_conflicts(
    columns: dict[str, Any], params_json: str, progress: Callable[[str, int, int], Any] | None = ...
) -> str: ...
def conflict_plane(
    columns: dict[str, Any], params_json: str, progress: Callable[[str, int, int], Any] | None = ...
) -> dict[str, Any]: ...
def default_params() -> str: ...

class Session:
    def __init__(
        self,
        params_json: str,
        discrete: dict[str, list[float]] = ...,
        continuous: dict[str, tuple[float, float]] = ...,
    ) -> None: ...
    def add(self, columns: dict[str, Any], progress: Callable[[str, int, int], Any] | None = ...) -> dict[str, Any]: ...
    @property
    def rows(self) -> int: ...
