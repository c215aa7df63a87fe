"""Byte-reproducible output files: the same content gives the same bytes.

OpenVDB writes a random UUID (36 ASCII characters) into every file header, so two
runs that compute identical grids still write different files. ``stable_vdb_uuid``
replaces it, in place, with a UUID derived from the rest of the file's bytes
(SHA-256, formatted as a version-5-style UUID): identical grids and metadata give
identical files. OpenVDB only uses the UUID to tell files apart when caching, which
content-derived UUIDs still do.

:func:`source_date_epoch` is the one reading of ``SOURCE_DATE_EPOCH`` (the
reproducible-builds convention): it fixes the provenance date and the run's cache
folder name, and leaves wall-clock timings out of the layer.
"""
from __future__ import annotations

import hashlib
import os
import uuid

#: OpenVDB header: magic (8 bytes), file version (4), library major (4) and minor (4),
#: "has grid offsets" (1), then the UUID as 36 ASCII characters
_UUID_OFFSET = 21
_UUID_LEN = 36
_MAGIC = b" BDV\x00\x00\x00\x00"


def source_date_epoch() -> int | None:
    """``SOURCE_DATE_EPOCH`` as seconds since 1970 when set to an integer, else None."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    return int(epoch) if epoch.isdigit() else None


def stable_vdb_uuid(path: str | os.PathLike) -> str:
    """Rewrite the header UUID of the .vdb at ``path`` from its content; returns the new UUID."""
    with open(path, "r+b") as f:
        data = f.read()
        if data[:8] != _MAGIC or len(data) < _UUID_OFFSET + _UUID_LEN:
            raise ValueError(f"{path}: not an OpenVDB file (no VDB header)")
        old = data[_UUID_OFFSET:_UUID_OFFSET + _UUID_LEN]
        try:
            uuid.UUID(old.decode("ascii"))
        except ValueError:
            raise ValueError(f"{path}: unexpected OpenVDB header layout (no UUID at byte "
                             f"{_UUID_OFFSET})") from None
        digest = hashlib.sha256(data[:_UUID_OFFSET] + data[_UUID_OFFSET + _UUID_LEN:]).digest()
        new = str(uuid.UUID(bytes=digest[:16], version=5))
        f.seek(_UUID_OFFSET)
        f.write(new.encode("ascii"))
    return new
