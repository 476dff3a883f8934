"""Datasets shipped inside the package.

``load_dataset("extmarker")`` returns the 18 traces of the ExtMarker recordings (six
recordings of healthy volunteers, three chest/abdomen markers each, 3-D, ~10 Hz, 117-222 s;
CC BY 4.0, see ``medrob_gym/signals/data/extmarker/README.md`` for the attribution). Each file
is one trace of one marker. The axis with the largest breathing excursion differs between
recordings: use :func:`~medrob_gym.signals.principal_axis` / :func:`~medrob_gym.signals.project_1d`
for a 1-D signal. The repairs the loader makes to these files (sentinel rows, timestamps in
another unit) are documented in that README and kept in ``Trace.repairs``; they are not
re-announced as warnings every time the bundled dataset is loaded.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

from medrob_gym._validation import check_choice
from medrob_gym.signals.loaders import load_traces
from medrob_gym.signals.trace import Trace

__all__ = ["DATASETS", "dataset_path", "load_dataset", "recording_of"]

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


def recording_of(trace: Trace) -> str:
    """The recording id of an ExtMarker trace: the ``YYYYMMDDhhmm`` prefix of its name.

    The three markers of one recording share it; split train/test by recording, not by file,
    or the test set leaks (the markers of one breath are strongly correlated).
    """
    return trace.name.split("-", 1)[0]
