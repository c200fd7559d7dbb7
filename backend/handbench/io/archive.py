"""Reading a session out of a ``.zip`` without trusting the archive.

A zip's headers are the sender's claims: sizes, names, compression and flags may all lie.  So:

* member names are checked before anything is written — no absolute path, drive, ``..``, NUL or
  backslash; each part at most :data:`MAX_PART_BYTES` bytes, at most :data:`MAX_DEPTH` folders
  deep; no name given twice, and no name that is both a file and a folder;
* at most :data:`MAX_MEMBERS` entries and :data:`MAX_DIRECTORY_BYTES` of central directory —
  read from the archive's end record before the directory is parsed (a million empty entries took
  7 s and 680 MB to parse); encrypted members
  and compression methods other than stored and deflate are refused with their name;
* only ``session.json`` (the shallowest one) and the files it names are extracted — everything
  else in the archive is never decompressed, so junk members and zip bombs beside the session
  cost nothing;
* what is extracted is counted as it streams, against the member's declared size, the
  :data:`MAX_EXTRACT_BYTES` total and :data:`MAX_RATIO` times the member's compressed size (past
  :data:`RATIO_FREE_BYTES`), never trusting the headers; ``session.json`` is refused past
  ``MAX_MANIFEST_BYTES`` before a byte of it is inflated; a corrupt stream or a bad CRC is
  reported with the member's name.

Every problem is a :class:`~handbench.io.session.SessionIssue` naming the archive as the user
called it (never a server path).
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path, PurePosixPath

__all__ = ["MAX_DEPTH", "MAX_EXTRACT_BYTES", "MAX_MEMBERS", "MAX_PART_BYTES", "MAX_RATIO", "ArchiveError",
           "check_name", "extract_session", "file_and_folder", "short_name"]

MAX_MEMBERS = 2000
MAX_DEPTH = 8
MAX_PART_BYTES = 200
MAX_EXTRACT_BYTES = 2 * 1024**3
#: a member may expand at most this many times its compressed size (past :data:`RATIO_FREE_BYTES`):
#: a recording's tables deflate 1.1× (Parquet) to 3× (CSV) — the simulator's sessions, measured —
#: and even a table of zeros in a glove's layout 100–210×, where a zip bomb's rows of "0" deflate
#: 1000× (a 195 kB upload was 200 MB of CSV and 3.4 GB of memory to parse).  Apache POI's
#: ZipSecureFile refuses the same ratio by default (its minimum inflate ratio, 0.01).
MAX_RATIO = 100
RATIO_FREE_BYTES = 16 * 1024**2
#: stored and deflate only: Python's zipfile inflates a bzip2 or LZMA read with no limit on its
#: output (a 1.4 kB bzip2 member reached 3.0 GB before any check could see it)
_METHODS = {zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED}
#: the central directory's bytes at most (2,000 entries of ≈ 100–300 bytes each); zipfile parses it
#: whole, whatever the entry count claims
MAX_DIRECTORY_BYTES = 4 * 1024**2
_CHUNK = 1 << 20


class ArchiveError(ValueError):
    """``(field, problem)``: what is wrong with the archive."""

    def __init__(self, field: str, problem: str):
        self.field, self.problem = field, problem
        super().__init__(f"{field}: {problem}")


def check_name(name: str) -> str | None:
    """Why ``name`` (a relative, ``/``-separated path from an upload) is unsafe, or None."""
    if not name:
        return "an empty name"
    if "\x00" in name or any(ord(c) < 32 for c in name):
        return "a control character in the name"
    if "\\" in name:
        return "a backslash in the name"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "an absolute path"
    parts = [p for p in name.split("/") if p not in ("", ".")]
    if not parts:
        return "an empty name"
    if ".." in parts:
        return "'..' in the path"
    if len(parts) > MAX_DEPTH + 1:
        return f"more than {MAX_DEPTH} folders deep"
    if any(len(p.encode("utf-8", "surrogatepass")) > MAX_PART_BYTES for p in parts):
        return f"a name part longer than {MAX_PART_BYTES} bytes"
    return None


def short_name(name: str) -> str:
    """A file name from an upload, cut to 80 characters for a message (its end kept: the extension)."""
    return name if len(name) <= 80 else name[:60] + "…" + name[-10:]


def file_and_folder(names) -> str | None:
    """A name among the normalised relative paths ``names`` that is also another's folder, or None."""
    names = set(names)
    folders = {n[:i] for n in names for i in range(len(n)) if n[i] == "/"}
    clash = sorted(folders & names)
    return clash[0] if clash else None


def _declared_directory(path: Path) -> tuple[int, int] | None:
    """``(entries, directory bytes)`` the zip's end-of-central-directory record declares (its Zip64
    record's where that one is used, read where zipfile reads it: right before its locator), before
    the directory is parsed; None when there is no such record (not a zip)."""
    import struct

    with open(path, "rb") as f:
        f.seek(0, 2)
        size = f.tell()
        tail_at = max(0, size - (22 + 0xFFFF + 76))  # the record, its comment of ≤ 64 KiB, Zip64's two
        f.seek(tail_at)
        tail = f.read()
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or len(tail) - at < 22:
        return None
    count, cd_size = struct.unpack_from("<HI", tail, at + 10)
    loc = at - 20  # a Zip64 locator sits right before the record, and the Zip64 record before it
    if loc >= 56 and tail[loc:loc + 4] == b"PK\x06\x07" and tail[loc - 56:loc - 52] == b"PK\x06\x06":
        count, cd_size = struct.unpack_from("<QQ", tail, loc - 56 + 32)
    return count, cd_size


def _rooms(z: zipfile.ZipFile) -> dict[int, int]:
    """Each member's bytes in the archive by its header's offset: from its local header to the next
    member's, or to the central directory (members do not overlap: zipfile refuses overlapped
    entries)."""
    starts = sorted({i.header_offset for i in z.infolist()})
    ends = starts[1:] + [z.start_dir]
    return {a: max(0, b - a) for a, b in zip(starts, ends)}


def _members(z: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    infos = z.infolist()
    if len(infos) > MAX_MEMBERS:
        raise ArchiveError("entries", f"{len(infos)} entries; at most {MAX_MEMBERS}")
    files: dict[str, zipfile.ZipInfo] = {}
    folders: set[str] = set()
    for info in infos:
        why = check_name(info.filename)
        if why:
            raise ArchiveError(short_name(info.filename), f"unsafe entry: {why}")
        norm = "/".join(p for p in info.filename.split("/") if p not in ("", "."))
        parents = norm.split("/")[:-1]
        folders.update("/".join(parents[:i + 1]) for i in range(len(parents)))
        if info.is_dir():
            folders.add(norm)
            continue
        if norm in files:
            raise ArchiveError(short_name(norm), "the archive holds this name twice")
        files[norm] = info
    clash = sorted(folders & set(files))
    if clash:
        raise ArchiveError(short_name(clash[0]), "both a file and a folder in the archive")
    return files


def _extract(z: zipfile.ZipFile, info: zipfile.ZipInfo, name: str, dest: Path, budget: list[int], room: int) -> Path:
    """``name`` written under ``dest``, counted against ``budget[0]`` (bytes left) as it inflates;
    ``room``: the archive's bytes from the member's header to the next one's (:func:`_rooms`)."""
    if info.flag_bits & 0x1:
        raise ArchiveError(short_name(name), "encrypted; send the archive without a password")
    if info.compress_type not in _METHODS:
        raise ArchiveError(short_name(name), f"compression method {info.compress_type} is not supported "
                                         f"(use stored or deflate)")
    target = dest.joinpath(*name.split("/"))
    target.parent.mkdir(parents=True, exist_ok=True)
    written = 0
    # the stream is read from within the member's declared compressed size, and that size is at most
    # the room its bytes have before the next member's header (or the directory): a claim of more
    # cannot lend it another member's bytes as room to expand
    most = max(RATIO_FREE_BYTES, MAX_RATIO * min(info.compress_size, room))
    try:
        with z.open(info) as src, open(target, "wb") as out:
            while chunk := src.read(_CHUNK):
                written += len(chunk)
                budget[0] -= len(chunk)
                if written > info.file_size:
                    raise ArchiveError(short_name(name), f"holds more than the {info.file_size} bytes its header "
                                                     f"declares")
                if budget[0] < 0:
                    raise ArchiveError("size", f"the session's files expand to more than "
                                               f"{MAX_EXTRACT_BYTES // 1024**3} GiB")
                if written > most:
                    raise ArchiveError(short_name(name), f"expands more than {MAX_RATIO}× its compressed size "
                                                     f"({min(info.compress_size, room)} bytes): not a recording's table (a zip "
                                                     f"bomb?)")
                out.write(chunk)
    except ArchiveError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, RuntimeError, NotImplementedError, ValueError,
            OSError) as e:
        import errno

        if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EFBIG):
            raise  # the server's storage, not the archive: the caller answers it
        if isinstance(e, (zipfile.BadZipFile,)) and "CRC" in str(e):
            raise ArchiveError(short_name(name), "corrupt: its checksum (CRC-32) does not match") from None
        raise ArchiveError(short_name(name), "corrupt: its compressed data cannot be read") from None
    if written != info.file_size:
        raise ArchiveError(short_name(name), f"holds {written} bytes, its header declares {info.file_size}")
    return target


def extract_session(path: Path, dest: Path, *, read_manifest) -> Path:
    """Extract the session in the zip at ``path`` into ``dest``; the folder holding its
    ``session.json``.  ``read_manifest(bytes) -> list[str]`` parses the manifest (raising
    ``ValueError`` for a bad one) and returns the files it names, relative to its folder; only
    those are extracted (a named file missing from the archive is left for the loader to report)."""
    from handbench.io.limits import MAX_MANIFEST_BYTES

    try:
        declared = _declared_directory(path)
    except OSError:
        declared = None
    if declared is not None:
        if declared[0] > MAX_MEMBERS:
            raise ArchiveError("entries", f"{declared[0]} entries; at most {MAX_MEMBERS}")
        if declared[1] > MAX_DIRECTORY_BYTES:
            raise ArchiveError("entries", f"a central directory of {declared[1]:,} bytes; at most "
                                          f"{MAX_DIRECTORY_BYTES // 1024**2} MiB (≈ {MAX_MEMBERS} entries)")
    try:
        z = zipfile.ZipFile(path)
    except Exception:  # zipfile raises many kinds on a broken archive (NotImplementedError for a bad version field)
        raise ArchiveError("file", "not a readable .zip file") from None
    with z:
        try:
            files = _members(z)
        except ArchiveError:
            raise
        except Exception:  # a central directory that decodes to nonsense
            raise ArchiveError("file", "not a readable .zip file") from None
        manifests = sorted((n for n in files if PurePosixPath(n).name == "session.json"),
                           key=lambda n: (n.count("/"), n))
        if not manifests:
            raise ArchiveError("session.json", "no session.json in the archive")
        mname = manifests[0]
        base = mname.rsplit("/", 1)[0] + "/" if "/" in mname else ""
        if files[mname].file_size > MAX_MANIFEST_BYTES:  # refused before it is inflated (and re-checked as it is)
            raise ArchiveError(short_name(mname), f"{files[mname].file_size / 1e6:.1f} MB; a manifest may have at "
                                                  f"most {MAX_MANIFEST_BYTES // 1024**2} MiB")
        rooms = _rooms(z)
        mpath = _extract(z, files[mname], mname, dest, [MAX_MANIFEST_BYTES], rooms[files[mname].header_offset])
        budget = [MAX_EXTRACT_BYTES - mpath.stat().st_size]
        named = read_manifest(mpath.read_bytes())
        for rel in dict.fromkeys(named):
            if check_name(rel) is not None:
                continue  # the loader reports the unsafe name
            norm = base + "/".join(p for p in rel.split("/") if p not in ("", "."))
            if norm in files:
                _extract(z, files[norm], norm, dest, budget, rooms[files[norm].header_offset])
    return mpath.parent
