"""The smoother's store on disk: the forward filter's per-epoch history in chunk files.

A store folder holds ``store.json`` (format, number of epochs and states, epochs and
updated epochs per chunk, and the run facts the smoother needs) and, per chunk, one ``.npy``
file per field (``c00000_Phi.npy`` ...; fields of :mod:`insproc.estimation.history`;
``P_post`` has rows for the updated epochs only).  :class:`DiskStore`
keeps chunks in memory until they exceed ``spill_bytes`` and then writes every chunk to disk,
so a short run never touches the disk (64 MB: about 20 min of a 15-state run at 10 Hz filter epochs) and a long one holds a chunk or two at a time.
The chunk files are written on a writer thread (NumPy releases the interpreter lock while
writing), so the forward filter does not wait for the disk; at most ``_MAX_PENDING`` chunks
wait to be written, and every read, ``save`` and ``discard`` first waits for the writes.

Reading a stored folder (:func:`open_store`) treats it as untrusted: the JSON is checked
field by field, every ``.npy`` header is read and compared with the declared shapes and the
file size before any array is loaded (no pickles), so a forged header cannot make it
allocate more than the file holds.  The matrices are read back into buffers that are reused
from chunk to chunk (no fresh memory per chunk).
"""

from __future__ import annotations

import json
import os
import shutil
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

from insproc.errors import DataError
from insproc.estimation.history import HEAVY_FIELDS, LIGHT_FIELDS, NOMINAL_SIZE, check_chunk

__all__ = ["DiskStore", "open_store", "STORE_FORMAT"]

_MAX_PENDING = 1          # chunks in flight to the writer thread before append waits

STORE_FORMAT = "insproc-rts-store-3"
_DTYPES = {"time": "<f8", "index": "<i8", "nominal": "<f8", "dx": "<f8", "updated": "|b1",
           "Phi": "<f8", "P_prior": "<f8", "P_post": "<f8"}


def _shape(name: str, m: int, n: int, u: int) -> tuple[int, ...]:
    """Shape of field ``name`` in a chunk of m epochs, u of them updated, n states."""
    return {"time": (m,), "index": (m,), "nominal": (m, NOMINAL_SIZE), "dx": (m, n),
            "updated": (m,), "P_post": (u, n, n)}.get(name, (m, n, n))


class DiskStore:
    """A history store that spills to ``folder`` once it holds more than ``spill_bytes``.

    Parameters
    ----------
    folder : Path
        Created when the first chunk is written to disk.
    spill_bytes : int
        Memory held before spilling (0: write every chunk to disk at once).
    """

    def __init__(self, folder: str | Path, spill_bytes: int = 64 * 2**20) -> None:
        self.folder = Path(folder)
        self.spill_bytes = int(spill_bytes)
        self.meta: dict = {}
        self.n_epochs = 0
        self.n_states = 0
        self._sizes: list[int] = []
        self._updates: list[int] = []
        self._memory: dict[int, dict] = {}
        self._held = 0
        self._on_disk = False
        self._writer: ThreadPoolExecutor | None = None
        self._pending: list[Future] = []

    def append(self, chunk: dict) -> None:
        """Keep a chunk (in memory until ``spill_bytes``, then on disk); the store takes its
        arrays as they are, so the caller must not change them afterwards."""
        check_chunk(chunk)
        k = len(self._sizes)
        m = len(chunk["time"])
        self.n_states = chunk["dx"].shape[1]
        self._sizes.append(m)
        self._updates.append(int(np.count_nonzero(chunk["updated"])))
        self.n_epochs += m
        c = {name: np.asarray(chunk[name], dtype=_DTYPES[name]) for name in LIGHT_FIELDS + HEAVY_FIELDS}
        if not self._on_disk:
            self._memory[k] = c
            self._held += sum(a.nbytes for a in c.values())
            if self._held > self.spill_bytes:
                self._spill()
        else:
            self._write(k, c)

    def _spill(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        for k, c in self._memory.items():
            self._write(k, c)
        self._memory.clear()
        self._held = 0
        self._on_disk = True

    def _write(self, k: int, c: dict) -> None:
        """Hand chunk ``k`` to the writer thread (waiting while _MAX_PENDING are queued)."""
        if self._writer is None:
            self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="insproc-store")
        while len(self._pending) >= _MAX_PENDING:
            self._pending.pop(0).result()
        self._pending.append(self._writer.submit(_write_chunk, self.folder, k, c))

    def _drain(self) -> None:
        """Wait for every queued write; the first failure is raised here."""
        pending, self._pending = self._pending, []
        for f in pending:
            f.result()

    def _stop_writer(self) -> None:
        try:
            self._drain()
        finally:
            if self._writer is not None:
                self._writer.shutdown(wait=True)
                self._writer = None

    def light(self) -> dict:
        self._drain()
        out = {name: [] for name in LIGHT_FIELDS}
        for k in range(len(self._sizes)):
            c = self._chunk(k, LIGHT_FIELDS)
            if int(np.count_nonzero(c["updated"])) != self._updates[k]:
                raise DataError(f"chunk {k} has {np.count_nonzero(c['updated'])} updated epochs, "
                                f"the store declares {self._updates[k]}", source=str(self.folder))
            for name in LIGHT_FIELDS:
                out[name].append(c[name])
        return {name: np.concatenate(parts) for name, parts in out.items()}

    def reversed_chunks(self):
        """The matrices chunk by chunk, last first.  Chunks read from disk land in buffers
        reused for the next chunk: use each before asking for the next."""
        self._drain()
        buffers: dict = {}
        for k in range(len(self._sizes) - 1, -1, -1):
            yield self._chunk(k, HEAVY_FIELDS, buffers)

    def _chunk(self, k: int, names, buffers: dict | None = None) -> dict:
        if k in self._memory:
            return {name: self._memory[k][name] for name in names}
        m, u, n = self._sizes[k], self._updates[k], self.n_states
        out = {}
        for name in names:
            shape = _shape(name, m, n, u)
            buf = None
            if buffers is not None:
                buf = buffers.get(name)
                if buf is None or buf.shape[0] < shape[0]:
                    buf = buffers[name] = np.empty((max(self._sizes),) + shape[1:], _DTYPES[name])
            out[name] = _load(self.folder / f"c{k:05d}_{name}.npy", shape, _DTYPES[name], buf)
        return out

    def save(self) -> Path:
        """Write everything (and store.json) to the folder, for ``insproc smooth`` later."""
        if not self._on_disk:
            self._spill()
        self._stop_writer()
        record = {"format": STORE_FORMAT, "epochs": self.n_epochs, "states": self.n_states,
                  "chunks": self._sizes, "updates": self._updates, "meta": self.meta}
        tmp = self.folder / ".store.json.tmp"
        tmp.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, self.folder / "store.json")
        return self.folder

    def discard(self) -> None:
        """Drop the chunks and remove the folder's chunk files."""
        try:
            self._stop_writer()
        except OSError:
            pass                            # the files go anyway
        self._memory.clear()
        if self._on_disk and self.folder.exists():
            shutil.rmtree(self.folder, ignore_errors=True)

    def close(self) -> None:
        self._stop_writer()
        self._memory.clear()


def _write_chunk(folder: Path, k: int, c: dict) -> None:
    for name, a in c.items():
        np.save(folder / f"c{k:05d}_{name}.npy", a, allow_pickle=False)


def _load(path: Path, shape: tuple[int, ...], dtype: str, out: np.ndarray | None = None) -> np.ndarray:
    """Load one .npy after checking its header against the expected shape and dtype.

    With ``out`` (C-contiguous, at least ``shape[0]`` rows of the same trailing shape and
    dtype) the data are read into its first rows, which are returned.
    """
    try:
        with open(path, "rb") as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                hdr = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                hdr = np.lib.format.read_array_header_2_0(fh)
            else:
                raise DataError(f"unsupported .npy version {version}", source=str(path))
            got_shape, fortran, got_dtype = hdr
            if tuple(got_shape) != tuple(shape) or got_dtype != np.dtype(dtype) or fortran:
                raise DataError(f"holds {got_dtype}{list(got_shape)}, the store declares "
                                f"{np.dtype(dtype)}{list(shape)}", source=str(path))
            need = int(np.prod(shape)) * np.dtype(dtype).itemsize
            if os.fstat(fh.fileno()).st_size - fh.tell() != need:
                raise DataError("file size does not match its header", source=str(path))
            if out is None:
                a = np.fromfile(fh, dtype=dtype, count=int(np.prod(shape)))
            else:
                a = out[:shape[0]]
                if need and fh.readinto(memoryview(a).cast("B")) != need:
                    raise DataError("file shorter than its header says", source=str(path))
    except FileNotFoundError:
        raise DataError("store chunk missing", source=str(path)) from None
    except ValueError as exc:
        raise DataError(f"not a valid .npy file ({exc})", source=str(path)) from None
    return a.reshape(shape)


def open_store(folder: str | Path) -> DiskStore:
    """Open a store folder written by :meth:`DiskStore.save`, validating its description."""
    folder = Path(folder)
    path = folder / "store.json"
    try:
        if path.stat().st_size > 16 * 2**20:
            raise DataError("store.json is implausibly large", source=str(path))
        record = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError("no store here (run with --keep-store to write one)", source=str(path)) from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise DataError(f"not valid JSON ({exc})", source=str(path)) from None
    if not isinstance(record, dict) or record.get("format") != STORE_FORMAT:
        raise DataError(f"not an insproc store (format is not {STORE_FORMAT!r})", source=str(path))
    chunks, n, N = record.get("chunks"), record.get("states"), record.get("epochs")
    if not (isinstance(n, int) and 15 <= n <= 200 and isinstance(chunks, list) and chunks
            and all(isinstance(m, int) and m > 0 for m in chunks) and N == sum(chunks)):
        raise DataError("inconsistent store description (states, epochs, chunks)", source=str(path))
    updates = record.get("updates")
    if not (isinstance(updates, list) and len(updates) == len(chunks)
            and all(isinstance(u, int) and 0 <= u <= m for u, m in zip(updates, chunks))):
        raise DataError("inconsistent store description (updated epochs per chunk)", source=str(path))
    if not isinstance(record.get("meta"), dict):
        raise DataError("store description has no meta", source=str(path))
    store = DiskStore(folder)
    store._sizes = list(chunks)
    store._updates = list(updates)
    store.n_epochs, store.n_states = N, n
    store.meta = record["meta"]
    store._on_disk = True
    return store
