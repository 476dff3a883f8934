"""Atomic file writes: a reader (or a run killed half-way) never sees a half-written file.

Each function writes to a temporary file in the target's folder, flushes it to disk and then
renames it over the target (``os.replace`` is atomic on POSIX and Windows).

:func:`check_output_paths` checks, before a long run, that its outputs can be written (every
``medrob`` command calls it first), so a bad path fails at once instead of after the work.
:func:`closed_stdout` ends a command whose stdout reader quit early (``| head``) quietly.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from medrob_gym.errors import InvalidArgumentError

__all__ = [
    "EXIT_BROKEN_PIPE",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_output_path",
    "check_output_paths",
    "closed_stdout",
    "file_argument",
]


def _file_mode() -> int:
    # os.umask can only be read by setting it; done once at import, before any threads start
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


_FILE_MODE = _file_mode()


@contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``.

    Use it for libraries that want a file name (``fig.savefig``, ``model.save``)::

        with atomic_path("plot.png", suffix=".png") as tmp:
            fig.savefig(tmp)

    A target that cannot be written (a file where its folder should be, no permission) raises
    :class:`~medrob_gym.errors.InvalidArgumentError` naming it.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=suffix or ".tmp", dir=target.parent
        )
    except OSError as exc:  # a file where a folder should be, no permission, ...
        raise InvalidArgumentError(
            f"{target}: cannot write here ({exc.strerror}: {exc.filename}); choose another path"
        ) from exc
    os.close(fd)
    tmp = Path(tmp_name)
    # mkstemp creates the file 0600; give the result the permissions open() would
    os.chmod(tmp, _FILE_MODE)
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    _write(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    _write(path, data)


def _finite_or_null(obj: Any) -> Any:
    """``obj`` with every NaN or ±inf float (Python or NumPy) replaced by None."""
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: _finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_or_null(v) for v in obj]
    return obj


def atomic_write_json(path: str | os.PathLike[str], obj: Any, *, indent: int = 2) -> None:
    """Write ``obj`` as JSON (sorted keys, trailing newline) to ``path`` atomically.

    JSON has no NaN or infinity: such a float (a metric of a diverged run, a ratio to a zero
    reference) is written as ``null``, so the file stays strict JSON that every reader parses,
    and the missing number is visible instead of crashing the write after the work is done.
    NumPy floats are written as numbers; other objects JSON cannot hold raise ``TypeError``.
    """
    text = json.dumps(_finite_or_null(obj), indent=indent, sort_keys=True, allow_nan=False)
    atomic_write_text(path, text + "\n")


def _nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (as anything: a file stops the walk too)."""
    p = path
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def _probe_writable(folder: Path, name: str, target: Path) -> None:
    """InvalidArgumentError unless a file can be created in ``folder``.

    Creating one is the only reliable test: ``os.access`` says yes to root everywhere and
    knows nothing of read-only mounts or /proc.
    """
    try:
        fd, tmp = tempfile.mkstemp(prefix=".medrob-write-check.", dir=folder)
    except OSError as exc:
        raise InvalidArgumentError(
            f"{name}: cannot write {target}: no new file can be created in {folder} "
            f"({exc.strerror}); choose another path"
        ) from None
    os.close(fd)
    os.unlink(tmp)


def check_output_path(path: str | os.PathLike[str], name: str, *, folder: bool = False) -> Path:
    """Check that ``path`` can be written (a file, or with ``folder=True`` a folder); return it.

    Call it before the work whose result goes there. Raises
    :class:`~medrob_gym.errors.InvalidArgumentError` (message starting with ``name``, e.g.
    ``"--json"``) if ``path``

    * is a folder where a file is wanted, or exists and is no folder where a folder is wanted;
    * exists and is not a regular file (``/dev/null``, a FIFO: the atomic rename would
      replace the device node, not write into it);
    * lies under a regular file (``results.json/out.png``);
    * is in a place where this process cannot create files (no permission, a read-only
      file system), tested by creating and deleting one empty temporary file there.

    Missing folders on the way are fine (the writers create them); nothing is left behind.
    """
    target = Path(path)
    if os.path.lexists(target):
        mode = os.stat(target).st_mode if target.exists() else 0
        if folder:
            if not stat.S_ISDIR(mode):
                raise InvalidArgumentError(f"{name}: {target} exists and is not a folder")
            _probe_writable(target, name, target)
            return target
        if stat.S_ISDIR(mode):
            raise InvalidArgumentError(f"{name}: {target} is a folder; give a file name")
        if not stat.S_ISREG(mode):
            raise InvalidArgumentError(
                f"{name}: {target} is not a regular file (a device, pipe or broken link); "
                "give a file name, or leave the option out to write nothing"
            )
    base = _nearest_existing(target.parent if not folder else target)
    if not base.is_dir():
        raise InvalidArgumentError(f"{name}: cannot write {target}: {base} is a file, not a folder")
    _probe_writable(base, name, target)
    return target


def file_argument(text: str) -> Path:
    """An argparse ``type=`` for an output *file*: a name that ends with ``/`` is refused.

    ``Path("out/")`` drops the slash, so ``--json out/`` would write a file named ``out``
    where the user meant a folder; argparse reports the error as ``argument --json: ...``.
    """
    if text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(
            f"{text!r} ends with '/', a folder; give a file name (e.g. {text}results.json)"
        )
    return Path(text)


def check_output_paths(
    outputs: Mapping[str, str | os.PathLike[str] | None], *, folders: tuple[str, ...] = ()
) -> None:
    """:func:`check_output_path` for each ``{option name: path}`` (None: not given; names in
    ``folders`` are folders), and no two options naming the same file."""
    seen: dict[Path, str] = {}
    for name, path in outputs.items():
        if path is None:
            continue
        target = check_output_path(path, name, folder=name in folders)
        key = target.resolve()
        if key in seen:
            raise InvalidArgumentError(
                f"{name}: {target} is also the {seen[key]} path; one would overwrite the other"
            )
        seen[key] = name


def check_outputs_not_inputs(
    outputs: Mapping[str, str | os.PathLike[str] | None],
    inputs: Iterable[str | os.PathLike[str]],
    input_option: str,
    read_suffixes: Iterable[str] = (),
) -> None:
    """Refuse an output file that is one of the input files, or that lies in an input folder
    and has a suffix in ``read_suffixes`` (a later run would read it as input): writing it would
    destroy a recording, or mix results into the data. Inputs that are not existing paths (a
    built-in dataset's name) are ignored."""
    suffixes = {x.lower() for x in read_suffixes}
    files: set[Path] = set()
    folders: set[Path] = set()
    for raw in inputs:
        path = Path(raw)
        if path.is_dir():
            folders.add(path.resolve())
        elif path.exists():
            files.add(path.resolve())
    for name, out in outputs.items():
        if out is None:
            continue
        target = Path(out).resolve()
        if target in files:
            raise InvalidArgumentError(
                f"{name}: {out} is one of the {input_option} files; writing it would destroy "
                "that data: choose another path"
            )
        if target.parent in folders and target.suffix.lower() in suffixes:
            raise InvalidArgumentError(
                f"{name}: {out} lies in the {input_option} folder {target.parent} and ends in "
                f"{target.suffix}: the next run would read it as data; write it elsewhere"
            )


#: exit status when the reader of stdout quit early (``| head``): 128 + SIGPIPE, as a shell
#: reports a command ended by that signal
EXIT_BROKEN_PIPE = 128 + 13


def closed_stdout() -> int:
    """After a ``BrokenPipeError``: the reader of stdout has quit, not an error of the command.

    Points stdout at ``os.devnull``, so that Python's flush at exit does not raise a second
    time (the advice of the Python docs, signal module, "Note on SIGPIPE"), and returns
    :data:`EXIT_BROKEN_PIPE`.
    """
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is no file (replaced, e.g. in tests): nothing to do
        pass
    return EXIT_BROKEN_PIPE
