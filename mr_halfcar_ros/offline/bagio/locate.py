"""Finding the storage files of a bag: a rosbag2 directory (metadata.yaml), a directory a killed
recorder left without metadata.yaml (one .mcap file), or a bare .mcap / .db3 file.

The file kinds are told by their magic bytes: MCAP's 8-byte ``\\x89MCAP0\\r\\n`` (MCAP
specification, "Magic"), SQLite's 16-byte ``SQLite format 3\\0`` header string."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.writer import MCAP0_MAGIC

from .errors import BagError

MCAP_MAGIC = MCAP0_MAGIC
SQLITE_MAGIC = b"SQLite format 3\x00"


@dataclass(frozen=True)
class Storage:
    """Where a bag's messages are."""
    path: Path                            # what the user named
    kind: str                             # "mcap" | "sqlite3"
    files: tuple[Path, ...]
    metadata: dict | None                 # metadata.yaml's rosbag2_bagfile_information
    reader_path: Path                     # what rosbags' AnyReader opens

    @property
    def plain_mcap(self) -> bool:
        """MCAP files that are not compressed as a whole (metadata compression_mode 'file'):
        what this package reads itself, chunk by chunk."""
        if self.kind != "mcap":
            return False
        mode = (self.metadata or {}).get("compression_mode", "") or ""
        return mode.lower() in ("", "none")


def _sniff(path: Path) -> bytes:
    try:
        with path.open("rb") as fh:
            return fh.read(16)
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None


def _bare_file(path: Path) -> Storage:
    head = _sniff(path)
    if head.startswith(MCAP_MAGIC):
        if path.suffix != ".mcap":
            raise BagError(f"{path}: an MCAP file must be named *.mcap")
        return Storage(path, "mcap", (path,), None, path)
    if head.startswith(SQLITE_MAGIC) and path.suffix == ".db3":
        return Storage(path, "sqlite3", (path,), None, path)
    if not head:
        raise BagError(f"{path}: not a ROS 2 bag (empty file)")
    raise BagError(f"{path}: not a ROS 2 bag (neither a rosbag2 directory nor an "
                   f"MCAP/sqlite3 file)")


def _without_metadata(path: Path) -> Storage:
    """A recorder that was killed leaves its storage file without metadata.yaml."""
    mcaps = sorted(path.glob("*.mcap"))
    if len(mcaps) == 1:
        head = _sniff(mcaps[0])
        if head.startswith(MCAP_MAGIC):
            return Storage(path, "mcap", (mcaps[0],), None, mcaps[0])
        what = "an empty file" if not head else "bad magic"
        raise BagError(f"{mcaps[0]}: not an MCAP file ({what}; no metadata.yaml in {path})")
    if mcaps:
        raise BagError(f"{path}: no metadata.yaml and {len(mcaps)} .mcap files: which "
                       f"order? (analyse them one by one)")
    raise BagError(f"{path}: not a ROS 2 bag (no metadata.yaml, no .mcap file)")


# the fields of rosbag2_bagfile_information this package reads, and the types they must have
_FIELDS: dict[str, tuple[type, ...]] = {"storage_identifier": (str,),
                                        "relative_file_paths": (list,),
                                        "compression_mode": (str, type(None)),
                                        "custom_data": (dict, type(None))}


def read_metadata(meta_file: Path) -> dict:
    """rosbag2_bagfile_information of a metadata.yaml, the fields read here type-checked
    (:class:`BagError` naming the field, never a TypeError later)."""
    def bad(why: str) -> BagError:
        return BagError(f"{meta_file}: not a rosbag2 metadata file ({why})")
    try:
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        data = yaml.load(meta_file.read_bytes(), Loader=loader)    # noqa: S506 - a safe loader
    except OSError as exc:
        raise bad(f"cannot read: {exc.strerror or exc}") from None
    except (yaml.YAMLError, ValueError) as exc:    # binary: the reader's error, or a decoder's
        raise bad(f"not YAML text: {' '.join(str(exc).split())[:200]}") from None
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise bad("no rosbag2_bagfile_information mapping")
    for name, types in _FIELDS.items():
        if name not in info and type(None) in types:
            continue
        if name not in info:
            raise bad(f"no {name}")
        if not isinstance(info[name], types):
            raise bad(f"{name} is {type(info[name]).__name__}: {info[name]!r:.80}")
    rel = info["relative_file_paths"]
    if not rel or not all(isinstance(r, str) and r for r in rel):
        raise bad(f"relative_file_paths must be a list of file names: {rel!r:.80}")
    custom = info.get("custom_data") or {}
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in custom.items()):
        raise bad("custom_data must map names to strings")
    return info


def locate(path: Path) -> Storage:
    """The storage of the bag at `path`; :class:`BagError` if there is none."""
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.is_file():
        return _bare_file(path)
    meta_file = path / "metadata.yaml"
    if not meta_file.is_file():
        return _without_metadata(path)
    info = read_metadata(meta_file)
    storage, rel = info["storage_identifier"], info["relative_file_paths"]
    if storage not in ("mcap", "sqlite3"):
        raise BagError(f"{path}: storage {storage!r} is not supported (mcap or sqlite3)")
    files = tuple(path / Path(r).name for r in rel)
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise BagError(f"{path}: storage file(s) missing: {', '.join(missing)}")
    if str(info.get("compression_mode") or "").lower() != "file":   # else zstd-compressed files
        magic = MCAP_MAGIC if storage == "mcap" else SQLITE_MAGIC
        for f in files:
            if not _sniff(f).startswith(magic):
                raise BagError(f"{f}: not an {storage} file (bad magic)")
    return Storage(path, storage, files, info, path)
