"""Datasets shipped inside the package.

``load_dataset("extmarker")`` returns the 18 traces of the ExtMarker recordings (six
recordings of healthy volunteers, three chest/abdomen markers each, 3-D, ~10 Hz, 117-222 s;
CC BY 4.0, see ``medrob_gym/signals/data/extmarker/README.md`` for the attribution). Each file
is one trace of one marker. The axis with the largest breathing excursion differs between
recordings: use :func:`~medrob_gym.signals.principal_axis` / :func:`~medrob_gym.signals.project_1d`
for a 1-D signal. The repairs the loader makes to these files (sentinel rows, timestamps in
another unit) are documented in that README and kept in ``Trace.repairs``; they are not
re-announced as warnings every time the bundled dataset is loaded.

:func:`load_data` is what a user's ``--data`` means everywhere: a built-in dataset name
(``"extmarker"``, as the envs' ``dataset="extmarker"``) or trace files and folders, mixed.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cache
from importlib import resources
from pathlib import Path

from medrob_gym._validation import check_choice
from medrob_gym.errors import DataError
from medrob_gym.signals.loaders import MAX_GAP_PERIODS, _load_files, load_traces
from medrob_gym.signals.trace import Trace

__all__ = ["DATASETS", "dataset_path", "load_data", "load_dataset", "recording_of"]

#: names accepted by :func:`load_dataset`
DATASETS: tuple[str, ...] = ("extmarker",)


def dataset_path(name: str) -> Path:
    """The folder of a bundled dataset (inside the installed package)."""
    check_choice(name, "name", DATASETS)
    return Path(str(resources.files("medrob_gym.signals").joinpath("data", name)))


@cache
def _load_cached(name: str) -> tuple[Trace, ...]:
    return tuple(load_traces(dataset_path(name), warn=False))


def load_dataset(name: str = "extmarker") -> tuple[Trace, ...]:
    """The traces of a bundled dataset, sorted by file name (traces are immutable; cached)."""
    check_choice(name, "name", DATASETS)
    return _load_cached(name)


def load_data(
    sources: str | Path | Iterable[str | Path],
    *,
    warn: bool = True,
    max_gap_periods: float = MAX_GAP_PERIODS,
) -> list[Trace]:
    """The traces of ``sources``: built-in dataset names (:data:`DATASETS`) and trace files or
    folders (:func:`~medrob_gym.signals.load_traces`), mixed, in the given order.

    A string spelled as a dataset name is that dataset, as for the envs' ``dataset=`` (write
    ``./extmarker`` for a folder of that name). The bundled files' repairs are documented in
    their README and not announced again; other files' repairs are (``warn``). Names are
    distinct across all sources and a file given twice (by name and by path) is an error.
    Raises :class:`~medrob_gym.errors.DataError` for a path that does not exist (the message
    lists the dataset names) or a file that cannot be read.
    """
    items = [sources] if isinstance(sources, str | Path) else list(sources)
    paths: list[str | Path] = []
    for item in items:
        if isinstance(item, str) and item in DATASETS:
            paths.append(dataset_path(item))
        elif not Path(item).exists():
            raise DataError(
                f"{item}: no such file or folder, nor a built-in dataset "
                f"({', '.join(map(repr, DATASETS))})"
            )
        else:
            paths.append(item)
    bundled = {dataset_path(name).resolve() for name in DATASETS}
    return _load_files(paths, lambda f: warn and f.resolve().parent not in bundled, max_gap_periods)


def recording_of(trace: Trace) -> str:
    """The recording id of an ExtMarker trace: the ``YYYYMMDDhhmm`` prefix of its name.

    The three markers of one recording share it; split train/test by recording, not by file,
    or the test set leaks (the markers of one breath are strongly correlated).
    """
    return trace.name.split("-", 1)[0]
