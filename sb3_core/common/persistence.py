"""Saving and loading models safely: atomic saves, and one clear error for a damaged or mismatched file."""

from __future__ import annotations

import io
import os
import pathlib
import pickle
import zipfile
import zlib
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


class CheckpointError(ValueError):
    """A saved model cannot be read (truncated or corrupted file)."""


def describe(path: str | pathlib.Path | io.BufferedIOBase) -> str:
    return os.fspath(path) if not isinstance(path, io.BufferedIOBase) else repr(path)


def atomic_save(save: Callable[[str | pathlib.Path | io.BufferedIOBase], None], path: str | pathlib.Path) -> None:
    """Run ``save`` on a temporary file in the target's folder, flush it to disk, then rename it over ``path``
    (``.zip`` added when ``path`` has no suffix, as SB3 does). A save interrupted half-way leaves the previous
    file intact."""
    target = pathlib.Path(path)
    if target.suffix == "":
        target = target.with_suffix(".zip")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp.zip")
    try:
        save(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
        folder = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(folder)
        finally:
            os.close(folder)
    finally:
        tmp.unlink(missing_ok=True)


#: What SB3's ``load`` raises for a damaged file (among other things)
LOAD_ERRORS = (ValueError, zipfile.BadZipFile, EOFError, pickle.UnpicklingError, zlib.error, RuntimeError)


def checked_load(load: Callable[[], T], path: str | pathlib.Path | io.BufferedIOBase) -> T:
    """Run SB3's ``load``; a truncated or corrupted file raises one :class:`CheckpointError` naming it, an env
    whose spaces differ from the model's a ValueError that says what to pass instead."""
    try:
        return load()
    except LOAD_ERRORS as error:
        if isinstance(error, ValueError) and "spaces do not match" in str(error):
            # SB3's check_for_correct_spaces: "Observation spaces do not match: <saved> != <given>"
            raise ValueError(
                f"cannot load {describe(path)} with this env: {error} (the model's space comes first). Pass an "
                "env with the spaces the model was trained on: the same env id and the same wrappers (velocity "
                "removal, frame stacking, action rescaling)"
            ) from error
        # SB3 turns a damaged zip into ValueError(...) from BadZipFile; other ValueErrors are not about the file
        if isinstance(error, ValueError) and not isinstance(error.__cause__, zipfile.BadZipFile):
            raise
        raise CheckpointError(
            f"cannot load {describe(path)}: the checkpoint is truncated or corrupted ({type(error).__name__}: {error})"
        ) from error
