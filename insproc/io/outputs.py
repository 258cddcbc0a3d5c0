"""An output folder whose files appear all at once, or not at all.

Every output of a command is written to a hidden temporary name inside the output folder and
renamed onto its final name only when the whole command has succeeded.  On any failure the
temporary files are removed (and the folder too, when this command created it and it is
empty), so a failed run never leaves a half-written result behind.  Existing outputs are not
replaced unless ``overwrite`` is set.
"""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

from insproc.errors import InsprocError

__all__ = ["OutputDir"]


class OutputDir:
    """Staged writes into one folder.

    Parameters
    ----------
    root : str or Path
        The output folder (created if missing).
    overwrite : bool
        Replace existing files of the same names.

    Examples
    --------
    >>> with OutputDir("out", overwrite=True) as out:          # doctest: +SKIP
    ...     write_trajectory(traj, out.stage("trajectory.csv"))
    """

    def __init__(self, root: str | Path, overwrite: bool = False) -> None:
        self.root = Path(root)
        self.overwrite = overwrite
        self._staged: dict[Path, Path] = {}
        self._removals: list[Path] = []
        self._created = False
        self._token = uuid.uuid4().hex[:8]

    def __enter__(self) -> "OutputDir":
        if self.root.exists() and not self.root.is_dir():
            raise InsprocError("output path exists and is not a folder", source=str(self.root))
        if not self.root.exists():
            try:
                self.root.mkdir(parents=True)
            except OSError as exc:
                raise InsprocError(f"cannot create the output folder: {exc.strerror}",
                                   source=str(self.root)) from None
            self._created = True
        return self

    def final_path(self, name: str) -> Path:
        """The final path of output ``name``; refuses names that leave the folder."""
        p = Path(name)
        if p.is_absolute() or ".." in p.parts or len(p.parts) != 1:
            raise InsprocError(f"output name {name!r} must be a plain file name inside the output folder")
        return self.root / p

    def stage(self, name: str) -> Path:
        """A temporary path to write output ``name`` to (a file, or a folder the caller
        creates); it becomes ``root/name`` on success."""
        final = self.final_path(name)
        if final.exists() and not self.overwrite:
            raise InsprocError("output exists", source=str(final), hint="use --overwrite to replace it")
        tmp = self.root / f".{final.name}.{self._token}.tmp"
        self._staged[final] = tmp
        return tmp

    def scratch(self, name: str) -> Path:
        """A hidden path inside the folder for working files that are never an output."""
        return self.root / f".{self.final_path(name).name}.{self._token}.scratch"

    def remove_stale(self, *names: str) -> None:
        """On commit, delete these outputs of an earlier run (they would not match this one)."""
        self._removals.extend(self.final_path(name) for name in names)

    def check_free(self, *names: str) -> None:
        """Raise before any work is done when an output exists and overwrite is off."""
        for name in names:
            final = self.final_path(name)
            if final.exists() and not self.overwrite:
                raise InsprocError("output exists", source=str(final), hint="use --overwrite to replace it")

    def commit(self) -> list[Path]:
        """Rename every staged file onto its final name; returns the final paths."""
        done = []
        for final, tmp in self._staged.items():
            if not tmp.exists():
                raise InsprocError("internal: staged output was not written", source=str(final))
            if tmp.is_dir() and final.is_dir():
                shutil.rmtree(final)
            os.replace(tmp, final)
            done.append(final)
        self._staged.clear()
        for path in self._removals:
            if path not in done:
                try:
                    if path.is_dir():
                        shutil.rmtree(path)
                    else:
                        path.unlink()
                except FileNotFoundError:
                    pass
        self._removals.clear()
        return done

    def abort(self) -> None:
        """Remove every staged file (and the folder, if created here and left empty)."""
        for tmp in self._staged.values():
            try:
                if tmp.is_dir():
                    shutil.rmtree(tmp)
                else:
                    tmp.unlink()
            except FileNotFoundError:
                pass
        self._staged.clear()
        if self._created:
            try:
                self.root.rmdir()
            except OSError:
                pass

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()
