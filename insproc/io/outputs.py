"""An output folder whose files appear all at once, or not at all.

Modes of :class:`OutputDir`
---------------------------
``folder`` (the default): the outputs of a command are written into a hidden staging folder
beside the output folder, ``<parent>/.<name>.insproc-<pid>-<token>/`` (same file system), and
the staging folder is swapped in for the output folder in one step
(:func:`insproc.io.atomic.exchange`, Linux ``renameat2(RENAME_EXCHANGE)``; elsewhere the old
folder is renamed away to ``.<name>.insproc-<pid>-<token>.old`` and the new one renamed in).  A
reader therefore sees the complete old set or the complete new set (with the fallback rename,
for an instant, no folder), never a mix.  What the old folder holds that this command neither
writes nor removes (:meth:`OutputDir.remove_stale`) -- a user's files, the outputs of another
command such as the run's files when ``insproc smooth RUN_DIR`` writes into it -- is carried
into the staging folder with hard links (a copy where a link fails) before the swap, so that
no crash can strand it.

``files``: every output is written to ``.<name>.insproc-<pid>-<token>.tmp`` inside the
output folder and renamed onto its name at commit, one atomic rename per file.  Commands
writing one file into a folder they do not own (``insproc allan -o spec.yaml`` into the
current folder) use it; the ``folder`` mode falls back to it when the staging folder cannot
be made or the folder cannot be swapped: an unwritable parent, an output folder that is (or
holds) the current working folder such as ``-o .``, a mount point, or old contents that cannot
be carried (a special file, an unreadable file).  In this mode the manifest of the old set is
removed first and the new one renamed last, so a folder caught in the middle has none.

The manifest (``run.json`` of ``insproc run``) is written last, with the names and SHA-256 of
the command's outputs (key ``outputs``) when the command did not give them: a folder without
it is incomplete.

Left-overs of dead runs (staging folders, ``.tmp`` files, ``.scratch`` stores; their names
carry the pid of their process) are removed by the next command writing into the folder,
with one ``insproc: info:`` line on stderr (:func:`remove_leftovers`); never those of a live
process.  Names of an earlier scheme without a pid are removed when older than a day.

Existing outputs are not replaced unless ``overwrite`` is set, and an input of the command
that an output would replace is refused (:meth:`OutputDir.refuse_inputs`).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import stat
import sys
import time
import uuid
from pathlib import Path

from insproc.errors import InsprocError
from insproc.pipeline.lifetime import deferred_signals

__all__ = ["OutputDir", "remove_leftovers", "deferred_signals", "process_alive", "config_inputs",
           "manifest_problems", "remove_dead_temps"]

#: A temporary name of this scheme: ``.<name>.insproc-<pid>-<token>[.tmp|.scratch|.old]``, or
#: the ``atomic_write`` temporary ``.<name>.tmp-insproc-<pid>-<random>``.
_TEMP = re.compile(r"^\.(?P<name>.+?)\.(?:tmp-)?insproc-(?P<pid>\d+)-(?P<token>[A-Za-z0-9_]+)"
                   r"(?P<kind>\.tmp|\.scratch|\.old)?$")
#: Temporary names of the earlier scheme (no pid): removed when older than :data:`LEGACY_AGE_S`.
_LEGACY = re.compile(r"^\.(?P<name>.+)\.(?:[0-9a-f]{8}\.(?:tmp|scratch)|tmp-[A-Za-z0-9_]{8})$")
LEGACY_AGE_S = 86400.0


# ---------------------------------------------------------------------------------------------
# processes and signals

def _boot_time() -> float | None:
    try:
        with open("/proc/stat", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("btime "):
                    return float(line.split()[1])
    except OSError:
        pass
    return None


def _process_stat(pid: int) -> tuple[str | None, float | None]:
    """State letter (``Z``: a zombie, dead but not reaped) and start time [Unix s] of process
    ``pid`` (Linux /proc), None where unknown."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None, None
    state = fields[0] if fields else None
    try:
        boot = _boot_time()
        start = None if boot is None else boot + int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (IndexError, ValueError, OSError):
        start = None
    return state, start


def process_alive(pid: int, since: float | None = None) -> bool:
    """Whether process ``pid`` lives (a zombie does not) and could have made a file last
    changed at ``since`` [Unix s]: a process started after that time has the pid of a dead
    one."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    except OSError:
        return False
    state, start = _process_stat(pid)
    if state in ("Z", "X"):
        return False
    if since is not None and start is not None and start > since + 2.0:
        return False
    return True




# ---------------------------------------------------------------------------------------------
# left-overs of dead runs

def _size(path: Path) -> int:
    try:
        if path.is_dir() and not path.is_symlink():
            return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink())
        return path.lstat().st_size
    except OSError:
        return 0


def _remove(path: Path) -> None:
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()
    except FileNotFoundError:
        pass


def _dead(entry: Path, now: float) -> bool:
    """Whether a hidden temporary entry belongs to no live process."""
    try:
        mtime = entry.lstat().st_mtime
    except OSError:
        return False
    m = _TEMP.match(entry.name)
    if m is not None:
        return not process_alive(int(m["pid"]), since=mtime)
    return _LEGACY.match(entry.name) is not None and now - mtime > LEGACY_AGE_S


def _leftovers_in(folder: Path, names: set[str] | None = None) -> list[Path]:
    """Dead entries in ``folder`` (of output ``names`` only, when given)."""
    try:
        entries = [e for e in folder.iterdir() if e.name.startswith(".")]
    except OSError:
        return []
    now = time.time()
    out = []
    for entry in sorted(entries):
        m = _TEMP.match(entry.name) or _LEGACY.match(entry.name)
        if m is None or (names is not None and m["name"] not in names):
            continue
        if _dead(entry, now):
            out.append(entry)
    return out


def remove_leftovers(folder: str | Path, *, siblings: bool = True, say: bool = True) -> tuple[int, int]:
    """Remove the temporary files and folders of dead runs in ``folder``, and (``siblings``)
    the staging folders of dead runs beside it; an old folder a dead run had renamed away in
    its last step (``.<name>.insproc-<pid>-<token>.old``) is put back when ``<name>`` is missing.

    Returns
    -------
    (entries, bytes) : (int, int)
        What was removed; said on stderr in one ``insproc: info:`` line when ``say``.
    """
    folder = Path(folder)
    found = _leftovers_in(folder) if folder.is_dir() else []
    real = folder.resolve()
    if siblings and real.parent != real:
        found += _leftovers_in(real.parent, {real.name})
    count = size = 0
    for entry in found:
        m = _TEMP.match(entry.name)
        if m is not None and m["kind"] == ".old" and entry.is_dir():
            final = entry.parent / m["name"]
            if not final.exists() and not final.is_symlink():
                try:
                    os.rename(entry, final)
                    continue
                except OSError:
                    pass
        size += _size(entry)
        _remove(entry)
        count += 1
    if count and say:
        sys.stderr.write(f"insproc: info: {folder}: removed {count} left-over"
                         f"{'s' if count != 1 else ''} of interrupted runs "
                         f"({size / 1e6:.1f} MB)\n")
        sys.stderr.flush()
    return count, size


def remove_dead_temps(target: str | Path) -> int:
    """Remove the ``atomic_write`` temporaries of ``target`` that dead processes left beside
    it (one ``insproc: info:`` line when there were any); returns how many."""
    target = Path(target)
    found = [e for e in _leftovers_in(target.parent if str(target.parent) else Path("."),
                                      {target.name})
             if e.name.startswith(f".{target.name}.tmp-insproc-") and not e.is_dir()]
    size = sum(_size(e) for e in found)
    for entry in found:
        _remove(entry)
    if found:
        sys.stderr.write(f"insproc: info: {target.parent}: removed {len(found)} left-over"
                         f"{'s' if len(found) != 1 else ''} of interrupted runs "
                         f"({size / 1e6:.1f} MB)\n")
        sys.stderr.flush()
    return len(found)


def _is_temp(name: str) -> bool:
    return _TEMP.match(name) is not None or _LEGACY.match(name) is not None


# ---------------------------------------------------------------------------------------------
# carrying the old folder's other contents into the new set

def _carry(src: Path, dst: Path) -> None:
    """``dst`` becomes a copy of ``src`` made of hard links (copies where a link fails);
    OSError for what cannot be carried (a special file, an unreadable file)."""
    st = src.lstat()
    if stat.S_ISLNK(st.st_mode):
        os.symlink(os.readlink(src), dst)
    elif stat.S_ISDIR(st.st_mode):
        os.mkdir(dst)
        for child in sorted(os.listdir(src)):
            _carry(src / child, dst / child)
        shutil.copystat(src, dst)
    elif stat.S_ISREG(st.st_mode):
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)
    else:
        raise OSError(errno.EPERM, "not a regular file, folder or link", str(src))


def _fsync(path: Path) -> None:
    from insproc.io.atomic import _fsync_directory

    _fsync_directory(path)


#: The manifests an insproc command writes last into its output folder.
MANIFESTS = ("run.json", "smooth.json")


def _contains(outer: Path, inner: Path) -> bool:
    return inner == outer or outer in inner.parents


def manifest_problems(folder: str | Path, manifest: str = "run.json") -> list[str]:
    """What keeps ``folder`` from being a complete set: no manifest, a manifest without
    ``outputs``, an output missing or not matching its SHA-256.  Empty: complete."""
    from insproc.io.manifest import sha256_file

    folder = Path(folder)
    try:
        record = json.loads((folder / manifest).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return [f"no {manifest}"]
    except (OSError, ValueError) as exc:
        return [f"{manifest} unreadable: {exc}"]
    outputs = record.get("outputs") if isinstance(record, dict) else None
    if not isinstance(outputs, dict):
        return [f"{manifest} names no outputs"]
    problems = []
    for name, digest in outputs.items():
        path = folder / str(name)
        if not path.is_file():
            problems.append(f"{name} missing")
        elif sha256_file(path) != digest:
            problems.append(f"{name} differs from its SHA-256 in {manifest}")
    return problems


def config_inputs(cfg) -> list:
    """The input files a run config names (``imu.file``, ``gnss.file``, ``mag.file``,
    ``odometry.file``), for :meth:`OutputDir.refuse_inputs`."""
    files = [getattr(getattr(cfg, name, None), "file", None) for name in ("imu", "gnss", "mag")]
    try:
        files.append(cfg["odometry.file"])
    except (KeyError, TypeError):
        pass
    return files


class OutputDir:
    """Staged writes into one folder, committed whole.

    Parameters
    ----------
    root : str or Path
        The output folder (created if missing).
    overwrite : bool
        Replace existing files of the same names.
    mode : {"folder", "files"}
        ``folder``: staged in a sibling folder and swapped in (falls back to ``files`` where
        that cannot be done, see the module's docstring); ``files``: one atomic rename per
        file, for a folder the command does not own.
    manifest : str, optional
        The output written last and given the names and SHA-256 of the outputs (``outputs``
        key of its JSON object) when it has none.

    Examples
    --------
    >>> with OutputDir("out", overwrite=True, manifest="run.json") as out:   # doctest: +SKIP
    ...     write_trajectory(traj, out.stage("trajectory.csv"))
    """

    def __init__(self, root: str | Path, overwrite: bool = False, *, mode: str = "folder",
                 manifest: str | None = None) -> None:
        if mode not in ("folder", "files"):
            raise ValueError(f"mode must be 'folder' or 'files', not {mode!r}")
        self.root = Path(root)
        self.overwrite = overwrite
        self.mode = mode
        self.manifest = manifest
        self._staged: dict[Path, Path] = {}
        self._removals: list[Path] = []
        self._scratch: list[Path] = []
        self._claimed: set[str] = set()
        self._created = False
        self._token = uuid.uuid4().hex[:8]
        self._tag = f"insproc-{os.getpid()}-{self._token}"
        self._staging: Path | None = None
        self._entered = False

    # -- set-up ---------------------------------------------------------------------------

    def __enter__(self) -> "OutputDir":
        if self.root.exists() and not self.root.is_dir():
            raise InsprocError("output path exists and is not a folder", source=str(self.root))
        remove_leftovers(self.root)
        if self.mode == "folder":
            self._staging = self._make_staging()
        if self._staging is None:
            self.mode = "files"
            if not self.root.exists():
                try:
                    self.root.mkdir(parents=True)
                except OSError as exc:
                    raise InsprocError(f"cannot create the output folder: {exc.strerror}",
                                       source=str(self.root)) from None
                self._created = True
        self._entered = True
        return self

    def _make_staging(self) -> Path | None:
        """The sibling staging folder, or None where the folder cannot be swapped."""
        real = self.root.resolve()
        if real.parent == real or os.path.ismount(real):
            return None
        try:
            cwd = Path.cwd().resolve()
        except OSError:
            cwd = None
        if cwd is not None and _contains(real, cwd):
            return None
        if not real.parent.exists():
            try:
                real.parent.mkdir(parents=True)
            except OSError as exc:
                raise InsprocError(f"cannot create the output folder: {exc.strerror}",
                                   source=str(self.root)) from None
        staging = real.parent / f".{real.name}.{self._tag}"
        try:
            staging.mkdir()
        except OSError:
            return None
        return staging

    @property
    def staging(self) -> Path | None:
        """The staging folder (``folder`` mode, once entered), else None."""
        return self._staging

    def final_path(self, name: str) -> Path:
        """The final path of output ``name``; refuses names that leave the folder."""
        p = Path(name)
        if p.is_absolute() or ".." in p.parts or len(p.parts) != 1:
            raise InsprocError(f"output name {name!r} must be a plain file name inside the output folder")
        return self.root / p

    def _refuse_existing(self, final: Path) -> None:
        if (final.exists() or final.is_symlink()) and not self.overwrite:
            raise InsprocError("output exists", source=str(final), hint="use --overwrite to replace it")

    def stage(self, name: str) -> Path:
        """A temporary path to write output ``name`` to (a file, or a folder the caller
        creates); it becomes ``root/name`` on success."""
        if not self._entered:
            raise InsprocError("internal: OutputDir.stage before the output folder was entered")
        final = self.final_path(name)
        self._refuse_existing(final)
        self._claimed.add(final.name)
        if self._staging is not None:
            tmp = self._staging / final.name
        else:
            tmp = self.root / f".{final.name}.{self._tag}.tmp"
        self._staged[final] = tmp
        return tmp

    def scratch(self, name: str) -> Path:
        """A hidden path for working files that are never an output (removed at commit and
        abort; recognised as a left-over when its process died)."""
        if self._staging is not None:
            path = self._staging / f".{self.final_path(name).name}.scratch"
        else:
            path = self.root / f".{self.final_path(name).name}.{self._tag}.scratch"
        self._scratch.append(path)
        return path

    def remove_stale(self, *names: str) -> None:
        """On commit, delete these outputs of an earlier run (they would not match this one)."""
        for name in names:
            final = self.final_path(name)
            self._claimed.add(final.name)
            self._removals.append(final)

    def check_free(self, *names: str) -> None:
        """Raise before any work is done when an output exists and overwrite is off.  The
        names are those this command may write (see :meth:`refuse_inputs`)."""
        for name in names:
            final = self.final_path(name)
            self._claimed.add(final.name)
            self._refuse_existing(final)

    def _products(self, real: Path) -> set[Path]:
        """The files earlier insproc commands wrote into the folder: the ``outputs`` of its
        manifests (``run.json``, ``smooth.json``) and the manifests themselves."""
        found: set[Path] = set()
        for name in MANIFESTS:
            try:
                data = json.loads((real / name).read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            found.add(real / name)
            outputs = data.get("outputs") if isinstance(data, dict) else None
            if isinstance(outputs, dict):
                found.update((real / str(rel)).resolve() for rel in outputs)
        return found

    def refuse_inputs(self, *paths) -> None:
        """Refuse (InsprocError, before any work) an input the outputs would replace or
        remove: a file among the names of :meth:`check_free`, :meth:`stage` or
        :meth:`remove_stale`, or inside such a folder (``figures/``, ``store/``); and, with
        ``overwrite``, any input inside the output folder that is not a product of an earlier
        insproc command there (:meth:`_products`: a run's trajectory for ``insproc report``,
        its store for ``insproc smooth``): a user's log inside a folder being overwritten.
        ``None`` and ``-`` (standard input) are skipped."""
        try:
            real = self.root.resolve()
        except OSError:
            return
        products = None
        for path in paths:
            if path is None or str(path) in ("", "-"):
                continue
            try:
                p = Path(path).resolve()
            except OSError:
                continue
            for name in self._claimed:
                if _contains(real / name, p):
                    raise InsprocError(f"is an input inside the output folder that {name} "
                                       "would replace", source=str(path),
                                       hint="move it out of the output folder or write the "
                                            "outputs elsewhere")
            if self.overwrite and real in p.parents:
                products = self._products(real) if products is None else products
                if p not in products and not any(q in products for q in p.parents):
                    raise InsprocError("is an input inside the output folder, which --overwrite "
                                       "replaces", source=str(path),
                                       hint="move the inputs out of the output folder or write "
                                            "the outputs elsewhere")

    # -- commit ---------------------------------------------------------------------------

    def _check_staged(self) -> None:
        for final, tmp in self._staged.items():
            if not tmp.exists():
                raise InsprocError("internal: staged output was not written", source=str(final))
            if (final.exists() and not final.is_symlink()) and final.is_dir() != tmp.is_dir():
                kind = "folder" if final.is_dir() else "file"
                raise InsprocError(f"cannot replace it: it is a {kind}", source=str(final),
                                   hint="remove it or choose another output folder")

    def _drop_scratch(self) -> None:
        for path in self._scratch:
            _remove(path)
        self._scratch.clear()

    def _write_manifest(self) -> None:
        """Add ``outputs`` (name -> SHA-256 of every staged file) to the manifest."""
        if self.manifest is None:
            return
        final = self.final_path(self.manifest)
        tmp = self._staged.get(final)
        if tmp is None or not tmp.is_file():
            return
        try:
            record = json.loads(tmp.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return
        if not isinstance(record, dict) or "outputs" in record:
            return
        from insproc.io.manifest import sha256_file

        outputs = {}
        for f, t in sorted(self._staged.items()):
            if f == final:
                continue
            if t.is_dir():
                for p in sorted(t.rglob("*")):
                    if p.is_file() and not p.is_symlink() and not p.name.startswith("."):
                        outputs[(Path(f.name) / p.relative_to(t)).as_posix()] = sha256_file(p)
            else:
                outputs[f.name] = sha256_file(t)
        record["outputs"] = outputs
        text = json.dumps(record, indent=2, allow_nan=False, default=str) + "\n"
        fresh = tmp.with_name(f".{tmp.name}.{self._tag}.tmp")
        with open(fresh, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(fresh, tmp)

    def commit(self) -> list[Path]:
        """Swap the staged set in (``folder`` mode) or rename every staged file onto its name
        (``files`` mode); returns the final paths."""
        self._check_staged()
        self._drop_scratch()
        if self._staging is None:
            return self._commit_files()
        with deferred_signals():
            try:
                self._carry_old()
            except OSError:         # what the old folder holds cannot be carried: file by file
                return self._commit_files()
            self._write_manifest()
            _fsync(self._staging)
            self._swap()
        done = list(self._staged)
        self._staged.clear()
        self._removals.clear()
        return done

    def _carry_old(self) -> None:
        """Hard-link what the old folder holds and this command does not replace or remove
        into the staging folder; the staging folder takes the old folder's permissions."""
        if not self.root.is_dir():
            return
        real = self.root.resolve()
        skip = {f.name for f in self._staged} | {p.name for p in self._removals}
        for entry in sorted(os.listdir(real)):
            if entry in skip or _is_temp(entry):
                continue
            _carry(real / entry, self._staging / entry)
        shutil.copymode(real, self._staging)

    def _swap(self) -> None:
        from insproc.io.atomic import exchange

        staging = self._staging
        real = self.root.resolve()
        if not real.exists():
            try:
                os.rename(staging, real)
                self._staging = None
                _fsync(real.parent)
                return
            except OSError as exc:
                if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                    raise
        if exchange(staging, real):
            old = staging
        else:
            old = real.parent / f".{real.name}.{self._tag}.old"
            os.rename(real, old)
            try:
                os.rename(staging, real)
            except OSError:
                os.rename(old, real)
                raise
        _fsync(real.parent)
        self._staging = None
        self._adopt_late(old, real)
        shutil.rmtree(old, ignore_errors=True)

    def _adopt_late(self, old: Path, new: Path) -> None:
        """Files another process put in the old folder after it was carried: moved over."""
        skip = {f.name for f in self._staged} | {p.name for p in self._removals}
        try:
            entries = os.listdir(old)
        except OSError:
            return
        for entry in entries:
            if entry in skip or os.path.lexists(new / entry):
                continue
            try:
                os.rename(old / entry, new / entry)
            except OSError:
                pass

    def _commit_files(self) -> list[Path]:
        """One atomic rename per output; the old manifest removed first, the new one last."""
        manifest = None if self.manifest is None else self.final_path(self.manifest)
        with deferred_signals():
            if manifest is not None and manifest in self._staged:
                self._write_manifest()
                with contextlib.suppress(FileNotFoundError):
                    manifest.unlink()
            done = []
            order = [f for f in self._staged if f != manifest] + \
                [f for f in self._staged if f == manifest]
            for final in order:
                tmp = self._staged[final]
                if tmp.is_dir() and final.is_dir() and not final.is_symlink():
                    aside = final.with_name(f".{final.name}.{self._tag}.old")
                    os.rename(final, aside)
                    os.replace(tmp, final)
                    shutil.rmtree(aside, ignore_errors=True)
                else:
                    os.replace(tmp, final)
                done.append(final)
            self._staged.clear()
            for path in self._removals:
                if path not in done:
                    _remove(path)
            self._removals.clear()
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None
        _fsync(self.root)
        return done

    def abort(self) -> None:
        """Remove every staged file and the staging folder (and the output folder, if made
        here and left empty)."""
        self._drop_scratch()
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None
        for tmp in self._staged.values():
            _remove(tmp)
        self._staged.clear()
        if self._created:
            try:
                self.root.rmdir()
            except OSError:
                pass

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()
            return
        try:
            self.commit()
        except BaseException:
            self.abort()
            raise

