"""Where an experiment's durable results live: Tune's ``storage_path`` and everything written beside it.

The *storage root* is the first of ``--storage`` on ``rlpomcp experiment``, ``RLPOMCP_STORAGE`` (it beats
the YAML, which is shared and checked in), ``run.storage`` in the experiment YAML, and ``<root>/runs``. It
is a local or shared-filesystem folder (relative: under the project root) or a ``pyarrow.fs`` URI
(``s3://``, ``gs://``, ``file://``) that every node of a cluster can reach. Experiment ``NAME`` lives at
:func:`experiment_uri`, its evaluation at :func:`eval_uri`. Evaluation code writes with :func:`write_bytes`
/ :func:`upload_dir` and reads with :func:`read_bytes`; :func:`local_copy` copies a remote checkpoint to a
local folder before an RLModule is loaded from it."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from urllib.parse import urlsplit

import pyarrow.fs as pafs

from rlpomcp.errors import UsageError
from rlpomcp.roots import project_root

#: Environment variable holding the storage root (beats ``run.storage``, loses to ``--storage``).
STORAGE_ENV = "RLPOMCP_STORAGE"

#: URI schemes ``pyarrow.fs.FileSystem.from_uri`` understands (checked without contacting the store).
SCHEMES = ("file", "local", "s3", "gs", "gcs", "hdfs", "viewfs", "abfs", "abfss")


def is_uri(location: str) -> bool:
    """Whether ``location`` is a URI (``scheme://...``) rather than a filesystem path."""
    return "://" in location


def storage_root(configured: str = "", root: Path | None = None, override: str | None = None) -> str:
    """The storage root: ``override`` (``--storage``), else ``$RLPOMCP_STORAGE``, else ``configured``
    (``run.storage``), else ``<root>/runs``; a relative path is taken under ``root`` (default: cwd).

    A URI is returned as given (without a trailing ``/``); a path is made absolute, since Tune and pyarrow
    need absolute paths.
    """
    base = project_root(root)
    chosen = override or os.environ.get(STORAGE_ENV, "").strip() or configured or str(base / "runs")
    if is_uri(chosen):
        scheme = urlsplit(chosen).scheme
        if scheme not in SCHEMES:  # fail now, rather than inside Tune (no network: s3 would ask its region)
            raise UsageError(
                f"storage {chosen!r}: unknown URI scheme {scheme!r}; give a folder or a pyarrow.fs URI "
                f"({', '.join(s + '://' for s in SCHEMES)}), e.g. s3://bucket/prefix"
            )
        return chosen.rstrip("/")
    path = Path(chosen).expanduser()
    return str(path if path.is_absolute() else (base / path).resolve())


def experiment_uri(exp: object, root: Path | None = None, override: str | None = None) -> str:
    """``<storage root>/<exp.name>``: the Tune experiment directory of ``exp`` (an
    :class:`~rlpomcp.experiments.config.ExperimentConfig`), as a path or URI.

    This is where evaluation reads checkpoints from (``<trial>/checkpoint_*``) and where
    ``eval/`` (:func:`eval_uri`) holds the evaluation rows and the report.
    """
    return join(storage_root(exp.run.storage, root, override), exp.name)  # type: ignore[attr-defined]


def eval_uri(exp: object, root: Path | None = None, override: str | None = None) -> str:
    """``<storage root>/<exp.name>/eval``: where evaluation rows and the report are written."""
    return join(experiment_uri(exp, root, override), "eval")


def join(location: str, *parts: str) -> str:
    """``location/part/...`` for a path or a URI (always ``/``-separated)."""
    return "/".join([location.rstrip("/"), *(p.strip("/") for p in parts)])


def filesystem(location: str) -> tuple[pafs.FileSystem, str]:
    """The ``pyarrow.fs`` filesystem of ``location`` and the path inside it (UsageError if unusable)."""
    if not is_uri(location):
        return pafs.LocalFileSystem(), str(Path(location).expanduser().resolve())
    try:
        return pafs.FileSystem.from_uri(location)
    except (ValueError, OSError) as err:  # pyarrow's ArrowInvalid / ArrowIOError
        raise UsageError(
            f"storage {location!r} is not a usable pyarrow.fs URI ({err}); give a folder or e.g. "
            "s3://bucket/prefix, gs://bucket/prefix, file:///abs/path"
        ) from err


def to_uri(fs: pafs.FileSystem, path: str) -> str:
    """A durable reference to ``path`` on ``fs``: the plain path on a local filesystem, else a URI."""
    if isinstance(fs, pafs.SubTreeFileSystem):
        return to_uri(fs.base_fs, join(fs.base_path, path))
    if isinstance(fs, pafs.LocalFileSystem):
        return path
    scheme = {"gcs": "gs"}.get(fs.type_name, fs.type_name)
    return f"{scheme}://{path.lstrip('/')}"


def is_local(location: str) -> bool:
    """Whether ``location`` is on this machine's filesystem (a path or a ``file://`` URI)."""
    return isinstance(filesystem(location)[0], pafs.LocalFileSystem)


def local_path(location: str) -> Path | None:
    """``location`` as a local :class:`Path` if it is on the local filesystem, else None."""
    fs, path = filesystem(location)
    return Path(path) if isinstance(fs, pafs.LocalFileSystem) else None


def write_bytes(location: str, data: bytes) -> str:
    """Write ``data`` to the file ``location`` (path or URI), creating its parents; returns ``location``."""
    fs, path = filesystem(location)
    fs.create_dir(path.rsplit("/", 1)[0], recursive=True)
    with fs.open_output_stream(path) as out:
        out.write(data)
    return location


def read_bytes(location: str) -> bytes:
    """The contents of the file ``location`` (path or URI)."""
    fs, path = filesystem(location)
    with fs.open_input_stream(path) as src:
        return src.read()


def exists(location: str) -> bool:
    """Whether a file or folder exists at ``location``."""
    fs, path = filesystem(location)
    return fs.get_file_info(path).type != pafs.FileType.NotFound


def list_files(location: str) -> list[str]:
    """Every file under the folder ``location``, as paths relative to it (sorted)."""
    fs, path = filesystem(location)
    if fs.get_file_info(path).type == pafs.FileType.NotFound:
        return []
    infos = fs.get_file_info(pafs.FileSelector(path, recursive=True))
    return sorted(i.path[len(path) :].lstrip("/") for i in infos if i.type == pafs.FileType.File)


def upload_files(files: Iterable[Path], location: str) -> list[str]:
    """Copy local ``files`` into the folder ``location``; returns where each went. A file already at its
    destination (a local root) is left alone."""
    out = []
    for f in files:
        dest = join(location, Path(f).name)
        target = local_path(dest)
        if target is None or target.resolve() != Path(f).resolve():
            write_bytes(dest, Path(f).read_bytes())
        out.append(dest)
    return out


def upload_dir(local_dir: Path, location: str) -> list[str]:
    """Copy every file under ``local_dir`` into the folder ``location``, keeping relative paths; returns
    where each went (nothing is copied when ``local_dir`` already is ``location``, a local root)."""
    local_dir = Path(local_dir)
    if not local_dir.is_dir():
        return []
    target = local_path(location)
    files = sorted(p for p in local_dir.rglob("*") if p.is_file())
    if target is not None and target.resolve() == local_dir.resolve():
        return [str(p) for p in files]
    out = []
    for f in files:
        dest = join(location, f.relative_to(local_dir).as_posix())
        write_bytes(dest, f.read_bytes())
        out.append(dest)
    return out


def local_copy(location: str, cache: Path) -> Path:
    """A local folder holding ``location`` (a checkpoint folder): itself if local, else a copy under
    ``cache`` (reused when already there)."""
    here = local_path(location)
    if here is not None:
        return here
    fs, path = filesystem(location)
    dest = cache / path.strip("/").replace("/", "__")
    if not dest.exists():
        tmp = dest.with_name(dest.name + ".partial")
        tmp.mkdir(parents=True, exist_ok=True)
        pafs.copy_files(path, str(tmp), source_filesystem=fs, destination_filesystem=pafs.LocalFileSystem())
        tmp.rename(dest)
    return dest
