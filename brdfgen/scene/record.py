"""The manifest of a bake in progress: an append-only journal beside the manifest, one
line per completed output, compacted into the manifest once at the end of the bake.

Why (issue 14): rewriting and fsyncing the whole manifest after every output made a
scene's bake quadratic in its outputs; an append is O(1).  And why the order below
(issue 15): the manifest must never describe a file other than the one under its name.

The commit order of one output (:meth:`ManifestLog.publish`):

1. the new file is complete under its temporary name and its fingerprint is known (it was
   computed while the file was written, :mod:`brdfgen.tables.bake`);
2. its manifest entry — fingerprint and the file's size and mtime, which the rename keeps
   — is appended to the journal and fsynced;
3. the file is renamed over its final name;
4. a "published" line follows (not fsynced: its loss is covered by the size/mtime check).

Reading (:func:`read_manifest`, for the next bake and for ``brdfgen verify``) applies a
journal only to the manifest it was started from (the SHA-256 of its bytes is the journal's
first line), and takes an entry when it was published, or, without that line, when the
file under its name has the entry's size and mtime — the rename happened before the kill.
An entry whose rename never happened is dropped: the file under that name is still the
old one, and so is its entry.  So a kill at any point leaves a manifest that matches the
files on disk; a torn last line (a kill during the append) is ignored.

The journal is ``<manifest>.journal``; a bake that finds one left by a killed run applies
it and compacts first.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path

from ..io.atomic import atomic_write_bytes
from ..manifest import MANIFEST_VERSION, load_manifest, manifest_bytes

__all__ = ["ManifestLog", "read_manifest", "journal_path", "same_file", "compact", "replay",
           "JOURNAL_SUFFIX"]

JOURNAL_SUFFIX = ".journal"
_VERSION = 1


def journal_path(manifest_path) -> Path:
    """The journal of the manifest at ``manifest_path``."""
    return Path(str(manifest_path) + JOURNAL_SUFFIX)


def _sha(data: bytes | None) -> str | None:
    return hashlib.sha256(data).hexdigest() if data is not None else None


def same_file(path: Path, local: dict) -> bool:
    """Whether the file at ``path`` has the size and mtime recorded in ``local``."""
    try:
        st = path.stat()
    except OSError:
        return False
    return st.st_size == local.get("size") and st.st_mtime_ns == local.get("mtime_ns")


def replay(doc: dict, base: bytes | None, manifest_path: Path) -> int:
    """Apply the journal of ``manifest_path`` to ``doc`` (the manifest parsed from the
    bytes ``base``, None when there was none) in place; returns the entries applied.
    A journal started from other bytes (the manifest was compacted since) is ignored."""
    try:
        lines = journal_path(manifest_path).read_bytes().split(b"\n")
    except (FileNotFoundError, IsADirectoryError):
        return 0
    records = []
    for raw in lines:
        try:
            records.append(json.loads(raw))
        except ValueError:          # a torn last line, or not ours
            continue
    if not records or not isinstance(records[0], dict) or \
            records[0].get("brdfgen_manifest_journal") != _VERSION or \
            records[0].get("base") != _sha(base):
        return 0
    published = {r["published"] for r in records[1:]
                 if isinstance(r, dict) and isinstance(r.get("published"), int)}
    applied = 0
    for r in records[1:]:
        if not isinstance(r, dict) or not isinstance(r.get("seq"), int) or \
                not isinstance(r.get("key"), str) or not isinstance(r.get("entry"), dict):
            continue
        entry = r["entry"]
        local = entry.get("local") if isinstance(entry.get("local"), dict) else {}
        if r["seq"] in published or same_file(manifest_path.parent / r["key"], local):
            doc.setdefault("outputs", {})[r["key"]] = entry
            applied += 1
    return applied


def read_manifest(path, missing_ok: bool = True) -> tuple[dict, bool]:
    """(manifest, whether a journal is there) of the manifest at ``path``, with the
    journal of a killed bake applied (module docstring).  A missing manifest is an empty
    one with ``missing_ok`` (a scene not baked yet; its journal may hold the outputs a
    killed first bake completed).  InputError as :func:`brdfgen.manifest.load_manifest`
    for a manifest that is not one (or missing, without ``missing_ok``)."""
    path = Path(path)
    try:
        base = path.read_bytes()
    except (FileNotFoundError, IsADirectoryError, PermissionError):
        base = None
    journal = journal_path(path)
    if base is not None or not missing_ok or not journal.exists():
        if base is None and not missing_ok:
            load_manifest(path)                     # its error: missing, a folder, …
        doc = load_manifest(path) if base is not None else \
            {"brdfgen_manifest": MANIFEST_VERSION, "outputs": {}}
    else:
        doc = {"brdfgen_manifest": MANIFEST_VERSION, "outputs": {}}
    return doc, replay(doc, base, path) > 0 or journal.exists()


class ManifestLog:
    """The journal of one bake's manifest updates (module docstring).  ``base``: the
    manifest's bytes when the bake started (None: no manifest yet)."""

    def __init__(self, manifest_path, base: bytes | None):
        self.path = journal_path(manifest_path)
        self.base = base
        self.f = None
        self.seq = 0

    def _open(self):
        # a new journal replaces any left over (read_manifest applied it, and the bake
        # compacted it, before this one starts)
        self.f = open(self.path, "w")
        self._line({"brdfgen_manifest_journal": _VERSION, "base": _sha(self.base)})

    def _line(self, record: dict, sync: bool = True) -> None:
        self.f.write(json.dumps(record, sort_keys=True, separators=(",", ":")) + "\n")
        self.f.flush()
        if sync:
            os.fsync(self.f.fileno())

    def publish(self, key: str, entry: dict, staged) -> None:
        """Journal ``entry`` for ``key``, then ``staged.publish()`` (the rename), then
        note it published (the commit order of the module docstring)."""
        if self.f is None:
            self._open()
        self.seq += 1
        self._line({"seq": self.seq, "key": key, "entry": entry})
        staged.publish()
        self._line({"published": self.seq}, sync=False)

    @property
    def used(self) -> bool:
        return self.f is not None

    def close(self, remove: bool) -> None:
        """Close the journal; ``remove`` it (after the manifest was compacted)."""
        if self.f is not None:
            with contextlib.suppress(OSError):
                self.f.close()
            self.f = None
        if remove:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()


def compact(manifest_path: Path, doc: dict) -> None:
    """Write ``doc`` as the manifest (atomically) and remove its journal."""
    atomic_write_bytes(manifest_path, manifest_bytes(doc))
    with contextlib.suppress(FileNotFoundError):
        journal_path(manifest_path).unlink()
