"""Where the command line writes: an output folder written whole or not at all, and single output files.

A command computes into a staging folder inside ``--out`` (:data:`STAGING`) and, only when every file
is written, moves them into ``--out`` (one rename each, on the same file system). A command that fails
or is interrupted leaves ``--out`` as it was: a folder it created is removed again, and the files of an
earlier run stay untouched, never half replaced (no new ``report.json`` beside an old ``report.md``).
A resumable job (a streamed sweep) keeps its staging folder when it is interrupted, so that the same
command with ``resume`` continues from it.

Single files (``rudderjax campaign --out FILE.csv``) are written beside their name and renamed into
place. An existing file is replaced only with ``--force``, and an output never replaces one of the
command's own inputs.

Every ordinary mistake here is a :class:`rudderjax.io.InputError` naming the option and the path.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..io import InputError

__all__ = ["STAGING", "Interrupted", "check_folder", "check_file", "output_folder", "output_file"]

STAGING = ".rudderjax-partial"


class Interrupted(KeyboardInterrupt):
    """An interrupted command (Ctrl-C); its message says what was kept and how to resume."""


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _missing_parents(path: Path) -> list[Path]:
    """The folders ``path.mkdir(parents=True)`` would create, deepest first (to remove them again)."""
    missing = []
    p = path
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    return missing


def _remove_created(created: list[Path]) -> None:
    for p in created:  # deepest first; only folders this command created, and only while empty
        with contextlib.suppress(OSError):
            p.rmdir()


def check_folder(out, *, option: str = "--out", inputs: Iterable = (), names: Iterable[str] = (), force: bool = False) -> Path:
    """The output folder ``out`` as a Path, or an :class:`InputError` naming ``option``.

    Args:
        out: the folder (need not exist).
        option: the option or key that named it, for messages.
        inputs: the command's input files: an output of ``names`` that is one of them is an error.
        names: the files the command will write into the folder (checked against ``inputs``).
        force: allow replacing an input file (the inputs are read before anything is written).
    """
    if out is None or not str(out).strip():
        raise InputError(f"{option}: empty path (name the output folder)")
    path = Path(out).expanduser()
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {out}: exists and is not a folder")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise InputError(f"{option} {out}: {parent} is not a folder")
    if not force:
        for name in names:
            target = path / name
            for source in inputs:
                if source is not None and _same_file(target, Path(source)):
                    raise InputError(
                        f"{option} {out}: would overwrite the input file {source} ({name}); choose another folder or add --force"
                    )
    return path


def check_file(out, *, option: str = "--out", force: bool = False, inputs: Iterable = ()) -> Path:
    """The output file ``out`` as a Path, or an :class:`InputError` naming ``option``: an empty path, a
    folder, a path below a file, one of ``inputs``, or (without ``force``) an existing file."""
    if out is None or not str(out).strip():
        raise InputError(f"{option}: empty path (name the output file)")
    path = Path(out).expanduser()
    if path.is_dir() or str(out).endswith(("/", os.sep)):
        raise InputError(f"{option} {out}: is a folder; name a file")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise InputError(f"{option} {out}: {parent} is not a folder")
    for source in inputs:
        if source is not None and _same_file(path, Path(source)):
            raise InputError(f"{option} {out}: is the input file {source}; name another file")
    if path.exists() and not force:
        raise InputError(f"{option} {out}: the file exists; add --force to replace it")
    return path


@contextlib.contextmanager
def output_folder(
    out, *, option: str = "--out", inputs: Iterable = (), names: Iterable[str] = (), force: bool = False, resumable: bool = False
) -> Iterator[Path]:
    """Write a command's files into a staging folder and move them into ``out`` when all are written.

    Use as ``with output_folder(args.out) as staging: ...write files into staging...``. On an exception
    (or Ctrl-C) the staging folder is removed, and ``out`` too if this call created it; with
    ``resumable=True`` an interruption keeps the staging folder, and the next call with
    ``resumable=True`` reuses it (a call without removes it first).

    Args:
        out, option, inputs, names, force: as :func:`check_folder`; ``inputs`` are also checked against
            every file moved in at the end.
        resumable: keep the staging folder when interrupted (a streamed, resumable job).

    Yields:
        The staging folder (``out/.rudderjax-partial``).

    Raises:
        InputError: ``out`` is not usable (see :func:`check_folder`), cannot be created, or a file
            would replace an input.
    """
    target = check_folder(out, option=option, inputs=inputs, names=names, force=force)
    created = _missing_parents(target)
    staging = target / STAGING
    try:
        target.mkdir(parents=True, exist_ok=True)
        if staging.exists() and not resumable:
            shutil.rmtree(staging)
        staging.mkdir(exist_ok=True)
    except OSError as e:
        _remove_created(created)
        raise InputError(f"{option} {out}: cannot create the folder ({e.strerror or e})") from None
    try:
        yield staging
        _commit(staging, target, inputs=() if force else inputs, option=option)
    except BaseException as e:
        if not (resumable and isinstance(e, KeyboardInterrupt) and any(staging.iterdir())):
            shutil.rmtree(staging, ignore_errors=True)
            _remove_created(created)
        raise


def _commit(staging: Path, target: Path, *, inputs, option: str) -> None:
    entries = sorted(staging.iterdir())
    for entry in entries:
        dest = target / entry.name
        for source in inputs:
            if source is not None and _same_file(dest, Path(source)):
                raise InputError(f"{option} {target}: would overwrite the input file {source}; add --force")
    for entry in entries:
        dest = target / entry.name
        if dest.is_dir() and not dest.is_symlink():  # a folder output (a Zarr store): replace it whole
            old = staging / f".old-{entry.name}"
            os.replace(dest, old)
            os.replace(entry, dest)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(entry, dest)
    staging.rmdir()


@contextlib.contextmanager
def output_file(out, *, option: str = "--out", force: bool = False, inputs: Iterable = ()) -> Iterator[Path]:
    """Write one output file beside ``out`` and rename it into place when it is complete.

    Yields:
        The temporary path to write (``.NAME.partial`` in the same folder).

    Raises:
        InputError: see :func:`check_file`, or the folder cannot be created.
    """
    path = check_file(out, option=option, force=force, inputs=inputs)
    created = _missing_parents(path.parent)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        _remove_created(created)
        raise InputError(f"{option} {out}: cannot create the folder {path.parent} ({e.strerror or e})") from None
    partial = path.with_name(f".{path.name}.partial")
    try:
        yield partial
        os.replace(partial, path)
    except BaseException:
        with contextlib.suppress(OSError):
            partial.unlink()
        _remove_created(created)
        raise
