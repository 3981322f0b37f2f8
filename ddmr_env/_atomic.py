"""Files written whole or not at all (docs/env.md "Files").

Every file the project writes that a later command reads (checkpoints, VecNormalize
statistics, models, ``policy.json``, results, leaderboards, tuned gains, suites) is
written to a temporary file in the same folder and renamed into place once it is
complete and on disk. A full disk, a crash or a kill part-way leaves the previous
version (or no file), never a truncated one: a rename within one folder replaces the
file in one step.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
from typing import IO, Any, Iterator, Union

PathLike = Union[str, "os.PathLike[str]"]


def temp_path(path: PathLike) -> str:
    """A fresh hidden name in ``path``'s folder that ends like ``path``
    (``.model.zip.3f2a9c1b.tmp.zip``): writers that add a missing extension leave it
    alone, and globs for the real files (``model_*_steps.zip``) do not match it."""
    folder, name = os.path.split(os.path.abspath(os.fspath(path)))
    ext = os.path.splitext(name)[1]
    return os.path.join(folder, f".{name}.{secrets.token_hex(4)}.tmp{ext}")


def _fsync(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: str) -> None:
    with contextlib.suppress(OSError):  # not every filesystem syncs a folder
        _fsync(folder)


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[str]:
    """A temporary path for a writer that takes a path (``model.save(tmp)``,
    ``np.savez(tmp)``, ``fig.savefig(tmp)``). When the block ends without an error, the
    file written there is synced to disk and renamed to ``path``; on an error it is
    removed and ``path`` is left as it was. The block must write the file."""
    final = os.path.abspath(os.fspath(path))
    tmp = temp_path(final)
    try:
        yield tmp
        if not os.path.exists(tmp):
            raise FileNotFoundError(f"nothing was written to {tmp} (the temporary file for {final})")
        _fsync(tmp)
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise
    _fsync_dir(os.path.dirname(final))


@contextlib.contextmanager
def atomic_open(path: PathLike, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """``open(path, mode)`` for writing (``"w"`` or ``"wb"``), through
    [`atomic_path`][ddmr_env._atomic.atomic_path]: the file appears at ``path`` only once the block has written it
    all."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes a whole new file: mode 'w' or 'wb', not {mode!r}")
    with atomic_path(path) as tmp:
        with open(tmp, mode, **kwargs) as f:
            yield f


def write_text(path: PathLike, text: str) -> None:
    """``path`` holds exactly ``text`` (UTF-8), or its old content if writing fails."""
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write(text)


def write_json(path: PathLike, obj: Any, **dump_kwargs: Any) -> None:
    """``json.dump(obj, f, **dump_kwargs)`` into ``path``, atomically; the whole document
    is serialised first, so an unserialisable value leaves ``path`` untouched."""
    write_text(path, json.dumps(obj, **dump_kwargs))


def copy_file(src: PathLike, dst: PathLike) -> None:
    """``shutil.copy(src, dst)`` (content and permission bits), atomically at ``dst``
    (``dst`` is a file path, not a folder)."""
    with atomic_path(dst) as tmp:
        shutil.copy(src, tmp)
