"""On-disk state of a long run: a manifest, one file per finished chunk, the dataset.

Layout of an output folder::

    DIR/manifest.json           what is being computed (spec, points, chunking, fingerprint)
    DIR/chunks/chunk-000012.npz results of points 12*c .. 13*c - 1 (plain arrays)
    DIR/<name>.nc               the assembled labelled dataset (netCDF-4, via h5netcdf)

Every file is written to a temporary name in the same folder, flushed to disk and moved
into place with :func:`os.replace`, so a reader -- or a run resumed after a crash or a
``kill -9`` -- sees either the complete file or none.  Chunk files are read with
``allow_pickle=False`` and carry the run's fingerprint, so a chunk of another run is
refused instead of mixed in.  Resuming requires the same fingerprint:
the same plant, controller, parameter points, chunking and accuracy settings.
Errors name the argument of :meth:`ChunkStore.open` (``directory``, ``resume``).
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from periodic.errors import InvalidArgumentError

__all__ = ["ChunkStore", "atomic_path"]

_FORMAT = "periodic-studio chunked run, version 1"
_CHUNK = re.compile(r"^chunk-(\d{6})\.npz$")


@contextmanager
def atomic_path(path: Path):
    """Yield a temporary path next to ``path``; on success fsync it and move it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


class ChunkStore:
    """The chunk files and manifest of one run in ``directory``.

    Use :meth:`open`; then :meth:`finished` lists the chunks already on disk,
    :meth:`write` adds one, :meth:`read` loads one.
    """

    def __init__(self, directory: Path, manifest: dict):
        self.directory = Path(directory)
        self.manifest = manifest
        self.chunk_dir = self.directory / "chunks"

    @property
    def fingerprint(self) -> str:
        return self.manifest["fingerprint"]

    @property
    def n_chunks(self) -> int:
        return int(self.manifest["n_chunks"])

    @classmethod
    def open(cls, directory, manifest: dict, *, resume: bool) -> "ChunkStore":
        """Prepare ``directory`` for the run described by ``manifest``.

        ``manifest`` must hold ``fingerprint`` and ``n_chunks`` (and anything else worth
        recording, JSON-ready).  With ``resume``, an existing run of the same fingerprint
        is continued (its chunks are kept), a different one is an error.  Without it, a
        finished run (or a folder without a run) is replaced, but an unfinished run is
        kept and reported, so that hours of work are not discarded by a missing flag.

        Raises
        ------
        InvalidArgumentError
            Naming ``resume`` (a different run is to be resumed) or ``directory`` (an
            unfinished run would be overwritten, or the manifest is unreadable).
        """
        directory = Path(directory)
        manifest = {"format": _FORMAT, **manifest}
        store = cls(directory, manifest)
        path = directory / "manifest.json"
        old = None
        if path.is_file():
            try:
                old = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise InvalidArgumentError("directory", f"{path} is not a readable manifest ({exc})") from None
        existing = store.finished()
        if resume and old is not None and old.get("fingerprint") != manifest["fingerprint"]:
            raise InvalidArgumentError(
                "resume", f"{directory} holds a different run (other plant, controller, grid or settings)"
            )
        if not resume and existing:
            total = int(old["n_chunks"]) if old and "n_chunks" in old else None
            if total is not None and len(existing) < total:
                raise InvalidArgumentError(
                    "directory",
                    f"{directory} holds an unfinished run ({len(existing)} of {total} chunks): "
                    "resume it, or choose another output folder",
                )
            for index in existing:
                store._chunk_path(index).unlink()
        store.chunk_dir.mkdir(parents=True, exist_ok=True)
        for stale in store.chunk_dir.glob(".chunk-*.tmp"):
            stale.unlink()
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))
        return store

    def _chunk_path(self, index: int) -> Path:
        return self.chunk_dir / f"chunk-{index:06d}.npz"

    def finished(self) -> list[int]:
        """Indices of the chunks on disk, sorted."""
        if not self.chunk_dir.is_dir():
            return []
        found = (_CHUNK.match(p.name) for p in self.chunk_dir.iterdir())
        return sorted(int(m.group(1)) for m in found if m)

    def write(self, index: int, arrays: dict[str, np.ndarray]) -> Path:
        """Write chunk ``index`` atomically (with the run's fingerprint)."""
        path = self._chunk_path(index)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, _fingerprint=np.array(self.fingerprint), _index=np.array(index), **arrays)
        return path

    def read(self, index: int) -> dict[str, np.ndarray]:
        """Load chunk ``index`` (no pickles), checking that it belongs to this run."""
        path = self._chunk_path(index)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError) as exc:
            raise InvalidArgumentError("directory", f"{path} is not a readable chunk file ({exc})") from None
        if str(arrays.pop("_fingerprint", "")) != self.fingerprint or int(arrays.pop("_index", -1)) != index:
            raise InvalidArgumentError("directory", f"{path} belongs to another run")
        return arrays

    def write_dataset(self, dataset, name: str) -> Path:
        """Write an ``xarray.Dataset`` to ``directory/name`` (netCDF-4 via h5netcdf), atomically."""
        path = self.directory / name
        with atomic_path(path) as tmp:
            dataset.to_netcdf(tmp, engine="h5netcdf")
        return path
