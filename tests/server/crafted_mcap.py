"""Crafted MCAP files: a valid studio recording with one field of its first chunk rewritten.

MCAP layout (mcap.dev spec): 8 magic bytes, then records ``opcode u8, length u64,
body``; a Chunk (opcode 0x06) body is ``message_start_time u64, message_end_time
u64, uncompressed_size u64, uncompressed_crc u32, compression (u32 length +
str), records (u64 length + bytes)``.
"""

from __future__ import annotations

import struct

MAGIC = b"\x89MCAP0\r\n"
CHUNK = 0x06


def first_chunk(data: bytes) -> int:
    """Offset of the first Chunk record's body."""
    pos = len(MAGIC)
    while pos < len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == CHUNK:
            return pos + 9
        pos += 9 + length
    raise ValueError("no chunk")


def with_chunk_field(data: bytes, field: str, value: int) -> bytes:
    """``data`` with ``uncompressed_size`` or ``records_length`` of its first chunk set."""
    body = first_chunk(data)
    if field == "uncompressed_size":
        at, fmt = body + 16, "<Q"
    elif field == "records_length":
        (clen,) = struct.unpack_from("<I", data, body + 28)
        at, fmt = body + 32 + clen, "<Q"
    else:
        raise ValueError(field)
    out = bytearray(data)
    struct.pack_into(fmt, out, at, value)
    return bytes(out)


def crafted(valid: bytes) -> dict[str, bytes]:
    """The damaged variants of a valid recording the hardening tests send."""
    return {
        "records-length-2^40": with_chunk_field(valid, "records_length", 2**40),
        "uncompressed-size-2^44": with_chunk_field(valid, "uncompressed_size", 2**44),
        "truncated": valid[: len(valid) // 2],
        "garbage": MAGIC + bytes(range(256)) * 64,
    }
