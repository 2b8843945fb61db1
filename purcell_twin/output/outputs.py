"""Where a run writes, and what it may replace: every folder a run writes into keeps a manifest of the files it
wrote (bytes and SHA-256); ``--force`` replaces only those, unchanged, and anything else makes the run refuse
before it starts. Every file is written whole (a temporary name, then a rename) with the user's umask."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import IO, Any

import numpy as np

from purcell_twin.settings import config
from purcell_twin.settings.params import Params
from twin.errors import ConfigError

MANIFEST = "manifest.json"  # a run folder's (--out DIR): every file the run wrote into it
LOOSE_MANIFEST = ".purcell-twin-manifest.json"  # the files runs wrote loose into a folder (--json, --rrd)
MANIFEST_FORMAT = "purcell-twin run manifest, version 1"


# -- writing files whole -----------------------------------------------------------------------------------
def _file_mode() -> int:
    """The mode a new file gets under the user's umask (0644 under the usual 022)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


class OutputAppeared(ConfigError):
    """A file appeared, while the run was writing, where the run was about to put one of its own."""

    def __init__(self, path: Path):
        super().__init__(
            f"{path}: a file appeared there while the run was writing its outputs; it is kept, and the run's "
            "file of that name is not written"
        )


def promote(tmp: Path, path: Path, replace: bool) -> Path:
    """Move a finished temporary file to ``path``: over the file there only if ``replace`` (the run's own),
    else only if nothing is there (an atomic link, then the temporary name removed): a file that appeared
    there meanwhile is kept, and the run stops."""
    if replace:
        os.replace(tmp, path)
        return path
    try:
        os.link(tmp, path)
    except FileExistsError:
        Path(tmp).unlink(missing_ok=True)
        raise OutputAppeared(path) from None
    Path(tmp).unlink()
    return path


def write_whole(path: Path, write: Callable[[IO[bytes]], object], replace: bool = True) -> Path:
    """Call ``write(file object)`` on a temporary file beside ``path``, then move it into place (over an
    existing file only if ``replace``: see :func:`promote`); the file gets the user's umask (not mkstemp's
    0600)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    try:
        os.fchmod(fd, _file_mode())
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        return promote(Path(tmp), path, replace)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: Path, text: str, replace: bool = True) -> Path:
    """Write a text file whole."""
    return write_whole(Path(path), lambda fh: fh.write(text.encode()), replace)


def strict_json(data: object) -> str:
    """Indented JSON that strict parsers accept: a NaN or an infinity is refused (ValueError), never written
    as the ``NaN``/``Infinity`` that only Python reads back."""
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def write_json(path: str | Path, data: object, replace: bool = True) -> Path:
    """Write ``data`` as strict, indented JSON, whole."""
    return write_text(Path(path), strict_json(data), replace)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def package_version() -> str:
    """The installed purcell-twin's version, or ``(not installed)``."""
    try:
        return version("purcell-twin")
    except PackageNotFoundError:
        return "(not installed)"


# -- manifests ---------------------------------------------------------------------------------------------
@dataclass
class Manifest:
    """The files (relative POSIX paths -> bytes and SHA-256) and folders a run wrote below ``folder``, saved
    as ``folder/name`` after every change, so that an interrupted run's manifest lists what it left."""

    folder: Path
    name: str
    command: list[str]
    files: dict[str, dict] = field(default_factory=dict)
    folders: list[str] = field(default_factory=list)

    @property
    def file(self) -> Path:
        return self.folder / self.name

    @classmethod
    def read(cls, folder: Path, name: str, shown: str) -> Manifest | None:
        """The manifest ``folder/name``; None if there is none, a ConfigError naming ``shown`` if that file
        is not a purcell-twin manifest."""
        file = folder / name
        if not file.exists() and not file.is_symlink():
            return None
        try:
            if file.is_symlink() or not file.is_file():
                raise ValueError
            data = json.loads(file.read_text())
            if data.get("format") != MANIFEST_FORMAT:
                raise ValueError
            files = {str(k): {"bytes": int(v["bytes"]), "sha256": str(v["sha256"])} for k, v in data["files"].items()}
            folders = [str(f) for f in data["folders"]]
            if not all(map(_inside, [*files, *folders])):
                raise ValueError
            return cls(folder, name, list(data["command"]), files, folders)
        except (OSError, ValueError, TypeError, KeyError, AttributeError):
            raise ConfigError(
                f"{shown}: {name} there is not a purcell-twin manifest, so nothing in the folder is known to be "
                "a run's; it is never replaced: choose another folder"
            ) from None

    def save(self) -> None:
        data = {
            "format": MANIFEST_FORMAT,
            "written_by": f"purcell-twin {package_version()}",
            "command": self.command,
            "folders": sorted(self.folders),
            "files": dict(sorted(self.files.items())),
        }
        write_text(self.file, strict_json(data))

    def record(self, path: Path) -> Path:
        """Enter a file a run has just written (its bytes and hash as they are now) and save the manifest."""
        relative = Path(path).relative_to(self.folder).as_posix()
        self.files[relative] = {"bytes": Path(path).stat().st_size, "sha256": _sha256(Path(path))}
        self.save()
        return Path(path)

    def unchanged(self, relative: str) -> bool:
        """Whether the file at ``relative`` is the one this manifest recorded, byte for byte."""
        entry, path = self.files.get(relative), self.folder / relative
        return (
            entry is not None
            and path.is_file()
            and not path.is_symlink()
            and path.stat().st_size == entry["bytes"]
            and _sha256(path) == entry["sha256"]
        )


def _inside(relative: str) -> bool:
    """Whether a manifest's entry names a path inside its folder, as a run writes it (``figures/a.png``; not
    ``../a``, ``/a``, ``a/./b`` or ``.``)."""
    path = Path(relative)
    return bool(relative) and not path.is_absolute() and path.as_posix() == relative and ".." not in path.parts


def _manifests(folder: Path, shown: str) -> list[Manifest]:
    return [m for name in (MANIFEST, LOOSE_MANIFEST) if (m := Manifest.read(folder, name, shown)) is not None]


@dataclass(frozen=True)
class Survey:
    """What a folder holds against its manifests: the run's files and folders found in it (relative POSIX
    paths), and why the first other entry may not be replaced (None if every entry is a run's, unchanged)."""

    files: list[str]
    folders: list[str]
    foreign: str | None


def survey(folder: Path, manifests: list[Manifest]) -> Survey:
    """Walk ``folder`` (not following links): each file must be in a manifest and unchanged, each folder one
    a run made; the first entry that is not says why."""
    own_files = {f: m for m in manifests for f in m.files}
    own_folders = {f for m in manifests for f in m.folders}
    names = {m.name for m in manifests}
    files: list[str] = []
    folders: list[str] = []
    for root, dirs, found in os.walk(folder):
        dirs.sort()
        base = Path(root).relative_to(folder)
        for name in sorted(found):
            relative = (base / name).as_posix()
            if relative in names:
                continue
            if relative not in own_files:
                return Survey(files, folders, f"{relative}, which no purcell-twin run wrote (it is in no manifest)")
            if not own_files[relative].unchanged(relative):
                return Survey(files, folders, f"{relative}, changed since the run that wrote it")
            files.append(relative)
        for name in dirs:
            relative = (base / name).as_posix()
            if (Path(root) / name).is_symlink():
                return Survey(files, folders, f"{relative}, a link")
            if relative not in own_folders:
                return Survey(files, folders, f"{relative}/, a folder no purcell-twin run made")
            folders.append(relative)
    return Survey(files, folders, None)


def _protected(path: Path) -> str | None:
    """Why ``path`` may never be replaced, or None: a filesystem root, the home folder, the current folder
    or one of its parents, a checkout."""
    real, cwd = path.resolve(), Path.cwd().resolve()
    if real == Path(real.anchor):
        return "is a filesystem root"
    if real == Path.home().resolve():
        return "is the home folder"
    if real == cwd or real in cwd.parents:
        return "is the current folder or one of its parents"
    if (real / ".git").exists():
        return "is a checkout (it holds .git)"
    return None


def _remove_runs_files(folder: Path, found: Survey, manifests: list[Manifest]) -> None:
    """Remove the run's files and folders the survey found (each checked unchanged just then), then the
    manifests: never a path a manifest names but the walk of the folder did not find."""
    for relative in found.files:
        (folder / relative).unlink()
    for relative in sorted(found.folders, key=lambda f: -f.count("/")):
        if not any((folder / relative).iterdir()):
            (folder / relative).rmdir()
    for manifest in manifests:
        manifest.file.unlink(missing_ok=True)


def _make_folder(path: Path, option: str) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{option} {path}: cannot create the folder ({exc.strerror or exc})") from None


def _probe_writable(folder: Path, option: str, shown: Path) -> None:
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".purcell-twin-probe-"):
            pass
    except OSError as exc:
        raise ConfigError(f"{option} {shown}: cannot write there ({exc.strerror or exc})") from None


# -- a run's folder ----------------------------------------------------------------------------------------
class RunFolder:
    """A run's ``--out`` folder: every file written through it, or recorded after another library wrote it
    (a figure, a recording), is in its manifest.json, which a later ``--force`` trusts."""

    def __init__(self, path: Path, command: list[str], manifest: Manifest | None = None):
        self.path = path
        self.manifest = manifest or Manifest(path, MANIFEST, command)

    def file(self, relative: str) -> Path:
        """The path of a file the run is about to write (its folders made and recorded as the run's); refused
        if a file it did not write appeared there."""
        path = self.path / relative
        for parent in reversed(Path(relative).parents[:-1]):
            if not (self.path / parent).is_dir():
                (self.path / parent).mkdir()
                self.manifest.folders.append(parent.as_posix())
        if (path.exists() or path.is_symlink()) and relative not in self.manifest.files:
            raise OutputAppeared(path)
        return path

    def record(self, path: Path) -> Path:
        """Enter a file written into the folder by another library."""
        return self.manifest.record(path)

    def write_whole(self, relative: str, write: Callable[[IO[bytes]], object]) -> Path:
        """Write a file whole: over one of the run's own only (a file that appeared meanwhile is kept)."""
        return self.record(write_whole(self.file(relative), write, replace=relative in self.manifest.files))

    def write_bytes(self, relative: str, data: bytes) -> Path:
        return self.write_whole(relative, lambda fh: fh.write(data))

    def write_text(self, relative: str, text: str) -> Path:
        return self.write_bytes(relative, text.encode())

    def write_json(self, relative: str, data: object) -> Path:
        return self.write_text(relative, strict_json(data))

    def write_run(self, params: Params, summary: Mapping[str, Any], series: dict[str, np.ndarray]) -> list[Path]:
        """params.toml, summary.json and series.npz (flat arrays keyed by name)."""
        return [
            self.write_text("params.toml", config.dumps(params, "toml")),
            self.write_json("summary.json", summary),
            self.write_whole("series.npz", lambda fh: np.savez_compressed(fh, allow_pickle=False, **series)),
        ]


def _checked_folder(directory: str | Path, option: str) -> Path:
    if str(directory).strip() == "":
        raise ConfigError(f"{option} '': give a folder name")
    path = Path(directory).expanduser()
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path}: exists and is not a folder")
    if path.is_symlink():
        raise ConfigError(f"{option} {path}: is a symbolic link; give the folder itself ({path.resolve()})")
    return path


@dataclass(frozen=True)
class FolderPlan:
    """A run folder checked and not yet touched: what :meth:`apply` removes (a previous run's own files)."""

    path: Path
    option: str
    found: Survey | None = None
    manifests: tuple[Manifest, ...] = ()

    def apply(self, command: list[str]) -> RunFolder:
        """Remove the previous run's files, make the folder and write the new run's manifest at once."""
        if self.found is not None:
            _remove_runs_files(self.path, self.found, list(self.manifests))
        _make_folder(self.path, self.option)
        folder = RunFolder(self.path, command)
        try:
            folder.manifest.save()
        except OSError as exc:
            raise ConfigError(f"{self.option} {self.path}: cannot write there ({exc.strerror or exc})") from None
        return folder


def prepare(directory: str | Path, force: bool, command: list[str], option: str = "--out") -> RunFolder:
    """Check and create a run folder before the run (:func:`plan_folder`, then its ``apply``)."""
    return plan_folder(directory, force, option).apply(command)


def plan_folder(directory: str | Path, force: bool, option: str = "--out") -> FolderPlan:
    """Check a run folder before the run, changing nothing. An existing folder must be empty; with ``force``
    it may hold a previous run's files as its manifest lists them, unchanged (nothing else), which ``apply``
    removes."""
    path = _checked_folder(directory, option)
    if path.is_dir() and any(path.iterdir()):
        if not force:
            raise ConfigError(
                f"{option} {path}: the folder exists and is not empty (use --force to replace a previous run's "
                "outputs in it)"
            )
        reason = _protected(path)
        if reason:
            raise ConfigError(f"{option} {path}: {reason}; --force never replaces anything there")
        manifests = _manifests(path, f"{option} {path}")
        if not manifests:
            first = sorted(entry.name for entry in path.iterdir())[0]
            raise ConfigError(
                f"{option} {path}: holds {first} and no {MANIFEST}, so no purcell-twin run is known to have "
                "written it; --force never replaces such files: choose another folder"
            )
        found = survey(path, manifests)
        if found.foreign:
            raise ConfigError(
                f"{option} {path}: holds {found.foreign}; --force replaces only a previous run's own unchanged "
                "files: move it away or choose another folder"
            )
        return FolderPlan(path, option, found, tuple(manifests))
    return FolderPlan(path, option)


def prepare_resume(directory: str | Path, own: tuple[str, ...], command: list[str], option: str = "--out") -> RunFolder:
    """An existing run folder a run continues in: its manifest lists every file in it, each unchanged and
    named in ``own``; nothing is removed, and the manifest goes on recording."""
    path = _checked_folder(directory, option)
    manifests = _manifests(path, f"{option} {path}")
    manifest = next((m for m in manifests if m.name == MANIFEST), None)
    if manifest is None:
        raise ConfigError(f"{option} {path}: holds no {MANIFEST}, so it is no run's to continue; give a new folder")
    strays = sorted(set(manifest.files) - set(own))
    foreign = survey(path, manifests).foreign or (
        f"{strays[0]}, which the run it continues does not write" if strays else None
    )
    if foreign:
        raise ConfigError(
            f"{option} {path}: holds {foreign}; a run continues only in a folder of its own: give a new folder"
        )
    _probe_writable(path, option, path)
    manifest.command = command
    return RunFolder(path, command, manifest)


# -- a file written loose (--json, --rrd) ------------------------------------------------------------------
@dataclass(frozen=True)
class OutputFile:
    """A file a run writes outside a run folder; recorded, once written, in its folder's loose manifest.
    ``replaces``: a previous run's file is there (unchanged), which this one replaces; else nothing may be."""

    path: Path
    option: str
    command: list[str]
    replaces: bool

    @property
    def partial(self) -> Path:
        """Where a file written over the run (a recording) grows until it is whole."""
        return self.path.with_name(f".{self.path.name}.partial")

    def create(self) -> OutputFile:
        """Make the file's folder (after every output was checked) and check it can be written."""
        _make_folder(self.path.parent, self.option)
        _probe_writable(self.path.parent, self.option, self.path)
        return self

    def record(self) -> Path:
        """Enter the file as it is now in its folder's manifest of loose files (after the run wrote it), the
        folder locked meanwhile: runs writing into one folder at once each keep their entry."""
        folder = self.path.parent
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX)
            manifest = Manifest.read(folder, LOOSE_MANIFEST, f"{self.option} {self.path}")
            manifest = manifest or Manifest(folder, LOOSE_MANIFEST, self.command)
            manifest.command = self.command
            return manifest.record(self.path)
        finally:
            os.close(descriptor)  # and the lock with it

    def write_json(self, data: object) -> Path:
        write_json(self.path, data, replace=self.replaces)
        return self.record()

    def finish(self) -> Path | None:
        """Move the grown file (:attr:`partial`) into place and record it; None if the run made none."""
        if not self.partial.is_file():
            return None
        promote(self.partial, self.path, self.replaces)
        return self.record()


def prepare_file(file: str, option: str, command: list[str]) -> OutputFile:
    """Check an output file path before the run, changing nothing (``create`` makes its folder): not empty,
    not a folder, and, if it exists, a file a previous run wrote there, unchanged (its folder's manifest of
    loose files says so); anything else is refused."""
    if file.strip() == "":
        raise ConfigError(f"{option} '': give a file name")
    if file == "-":
        raise ConfigError(f"{option} -: standard output takes the JSON summary (--json -); give a file name")
    path = Path(file).expanduser()
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a folder; give a file name")
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise ConfigError(f"{option} {path}: is not a regular file")
    if path.name in (MANIFEST, LOOSE_MANIFEST):
        raise ConfigError(f"{option} {path}: {path.name} is the name of a run's manifest; choose another name")
    if path.parent.exists() and not path.parent.is_dir():
        raise ConfigError(f"{option} {path}: {path.parent} is not a folder")
    if path.exists():
        manifest = Manifest.read(path.parent, LOOSE_MANIFEST, f"{option} {path}")
        if manifest is None or not manifest.unchanged(path.name):
            why = (
                "no purcell-twin run wrote it"
                if manifest is None or path.name not in manifest.files
                else ("it changed since the run that wrote it")
            )
            raise ConfigError(f"{option} {path}: exists and {why}; it is never replaced: choose another name")
    return OutputFile(path, option, command, replaces=path.exists())


def refuse_collisions(out: str | None, files: dict[str, str | None]) -> None:
    """Refuse output paths that would overwrite each other: two options naming one file, or a loose file
    inside the ``--out`` folder (whose files are the run's own)."""
    given = {
        option: Path(f).expanduser().resolve() for option, f in files.items() if f is not None and f not in ("-", "")
    }
    seen: dict[Path, str] = {}
    for option, path in given.items():
        if path in seen:
            raise ConfigError(f"{option} {files[option]}: is also {seen[path]}'s file; give each output its own name")
        seen[path] = option
    if out is None or str(out).strip() == "":
        return
    folder = Path(out).expanduser().resolve()
    for option, path in given.items():
        if path == folder or folder in path.parents:
            raise ConfigError(
                f"{option} {files[option]}: lies in --out {out}, whose files are the run's own; give a path outside it"
            )
