"""Writing a run's outputs so that a failure leaves nothing half-written.

A run's files are written into a hidden scratch folder beside the output folder, then moved
into it; a file (a replay) goes to a hidden name beside it and is renamed into place. On any
error, Ctrl-C or SIGTERM (the CLI turns it into an exception) the scratch goes. A rename
that would cross filesystems is a copy. metrics.json is strict JSON: NaN and infinities
(a pose error never measured, say) are written as null.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

SCRATCH_PREFIX = ".partial-"


class OutputError(Exception):
    """The outputs could not be written (a full disk, say); the message names the path."""


def strict_json(value):
    """`value` with every non-finite float replaced by None, numpy scalars as Python's."""
    if isinstance(value, dict):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def write_metrics(path: Path, metrics: dict) -> None:
    path.write_text(json.dumps(strict_json(metrics), indent=2, allow_nan=False) + "\n")


def move_file(src: Path, dst: Path) -> None:
    """Renames src to dst; across filesystems, copies to a hidden name beside dst and renames."""
    try:
        os.replace(src, dst)
        return
    except OSError as e:
        if e.errno != errno.EXDEV:
            raise
    tmp = dst.with_name(f"{SCRATCH_PREFIX}{dst.name}-{os.getpid()}")
    try:
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
    src.unlink()


def _make_parents(folder: Path) -> list[Path]:
    """Creates folder and its missing ancestors; returns the ones it created, deepest first."""
    created = []
    for p in [folder, *folder.parents]:
        if p.exists():
            break
        created.append(p)
    folder.mkdir(parents=True, exist_ok=True)
    return created


def _remove_empty(folders: list[Path]) -> None:
    for p in folders:
        with contextlib.suppress(OSError):
            p.rmdir()


@contextlib.contextmanager
def staged_folder(out: Path):
    """Yields a scratch folder; when the block ends well its files move into `out` (created
    then). Raises OutputError for an OSError while writing; leaves nothing behind on any error."""
    out = Path(os.path.abspath(out))
    created = []
    scratch = None
    try:
        created = _make_parents(out.parent)
        scratch = Path(tempfile.mkdtemp(prefix=f"{SCRATCH_PREFIX}{out.name}-", dir=out.parent))
        yield scratch
        created[:0] = _make_parents(out)
        for item in sorted(scratch.iterdir()):
            move_file(item, out / item.name)
        created = []
    except OSError as e:
        raise OutputError(f"{out}: cannot write the outputs ({e.strerror or e})") from None
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
        _remove_empty(created)


def write_file(path: Path, write) -> Path:
    """Calls write(tmp) for a hidden file beside path, then renames it to path (nothing
    half-written at path if write fails). Raises OutputError naming path."""
    path = Path(os.path.abspath(path))
    created = []
    tmp = path.with_name(f"{SCRATCH_PREFIX}{path.name}-{os.getpid()}")
    try:
        created = _make_parents(path.parent)
        write(tmp)
        os.replace(tmp, path)
        created = []
    except OSError as e:
        raise OutputError(f"{path}: cannot write it ({e.strerror or e})") from None
    finally:
        tmp.unlink(missing_ok=True)
        _remove_empty(created)
    return path
