"""Read the channel list of an OpenEXR file's header (name → pixel type), by the
file format itself, independently of the writer: magic, version, then
attributes (name, type, size, value) up to an empty name; ``channels`` is a
``chlist`` of (name, int32 pixel type, uint8 pLinear, 3 reserved, int32 x/y
sampling) ended by an empty name. Pixel types: 0 uint, 1 half, 2 float."""
from __future__ import annotations

import struct

PIXEL_TYPES = {0: "uint", 1: "half", 2: "float"}


def _cstr(buf: bytes, i: int) -> tuple[str, int]:
    j = buf.index(b"\0", i)
    return buf[i:j].decode("ascii"), j + 1


def exr_channels(path: str) -> dict[str, str]:
    buf = open(path, "rb").read(1 << 16)
    if buf[:4] != b"\x76\x2f\x31\x01":
        raise ValueError(f"{path}: not an OpenEXR file")
    i = 8
    while True:
        name, i = _cstr(buf, i)
        if not name:
            raise ValueError(f"{path}: no channels attribute")
        typ, i = _cstr(buf, i)
        (size,) = struct.unpack_from("<i", buf, i)
        i += 4
        if name == "channels" and typ == "chlist":
            out, k = {}, i
            while True:
                ch, k = _cstr(buf, k)
                if not ch:
                    return out
                (ptype,) = struct.unpack_from("<i", buf, k)
                out[ch] = PIXEL_TYPES.get(ptype, str(ptype))
                k += 16
        i += size
