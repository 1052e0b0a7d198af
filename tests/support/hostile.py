"""Hostile inputs made cheaply: MCAP compression bombs, npz bombs, images with huge headers.

Every maker writes a few kB (or MB) that claim, or inflate to, GiB; none of them needs the
GiB in memory.
"""

from __future__ import annotations

import struct
import zipfile
import zlib
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
GIB = 1 << 30


def _str(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def _zeros_zstd(total: int, frame: int = 64 << 20) -> bytes:
    """zstd frames that decompress to ``total`` zero bytes (one small frame, repeated)."""
    import zstandard

    one = zstandard.ZstdCompressor(level=1).compress(bytes(frame))
    full, rest = divmod(total, frame)
    tail = zstandard.ZstdCompressor(level=1).compress(bytes(rest)) if rest else b""
    return one * full + tail


def mcap_bomb(
    path: Path, message_bytes: int = 4 * GIB, claimed: int | None = None, compression: str = "zstd"
) -> Path:
    """An unindexed MCAP of one chunk holding one ``/scan`` message of ``message_bytes`` zeros.

    ``claimed`` is the chunk's stated uncompressed size (default: the true size).
    """
    import zstandard

    schema = _record(
        3,
        struct.pack("<H", 1)
        + _str("sensor_msgs/msg/LaserScan")
        + _str("ros2msg")
        + struct.pack("<I", 0),
    )
    channel = _record(
        4, struct.pack("<HH", 1, 1) + _str("/scan") + _str("cdr") + struct.pack("<I", 0)
    )
    head = struct.pack("<BQ", 5, 22 + message_bytes) + struct.pack("<HIQQ", 1, 0, 1, 1)
    size = len(head) + message_bytes
    if compression == "zstd":
        data = zstandard.ZstdCompressor(level=1).compress(head) + _zeros_zstd(message_bytes)
    else:
        import lz4.frame

        block = 64 << 20
        assert message_bytes % block == 0
        comp = lz4.frame.LZ4FrameCompressor(compression_level=0)
        parts = [comp.begin(), comp.compress(head)]
        zero = bytes(block)
        parts += [comp.compress(zero) for _ in range(message_bytes // block)]
        parts.append(comp.flush())
        data = b"".join(parts)
    chunk_body = (
        struct.pack("<QQQI", 1, 1, size if claimed is None else claimed, 0)
        + _str(compression)
        + struct.pack("<Q", len(data))
        + data
    )
    out = (
        MAGIC
        + _record(1, _str("ros2") + _str("hostile"))
        + schema
        + channel
        + _record(6, chunk_body)
        + _record(15, struct.pack("<I", 0))
        + _record(2, struct.pack("<QQI", 0, 0, 0))
        + MAGIC
    )
    path.write_bytes(out)
    return path


def npz_bomb(path: Path, rows: int = 32768, cols: int = 32768) -> Path:
    """A grid ``.npz`` whose ``occupancy`` member claims ``rows x cols`` float32 (4 GiB at the
    default) in its npy header, with a deflated body of a few MB of zeros."""
    import numpy as np

    header = {"descr": "<f4", "fortran_order": False, "shape": (rows, cols)}
    text = repr(header).encode("latin1")
    pad = 64 - (10 + len(text) + 1) % 64
    npy_head = (
        b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text) + pad + 1) + text + b" " * pad + b"\n"
    )
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        with zf.open("occupancy.npy", "w", force_zip64=True) as member:
            member.write(npy_head)
            zero = bytes(16 << 20)
            for _ in range(min(rows * cols * 4 // len(zero), 4)):
                member.write(zero)
        for key, value in (
            ("resolution", np.float64(0.1)),
            ("origin", np.zeros(2)),
            ("frame_id", np.array("map")),
            ("meta", np.array("{}")),
        ):
            with zf.open(f"{key}.npy", "w") as member:
                np.lib.format.write_array(member, np.asarray(value), allow_pickle=False)
    return path


def png_bomb(path: Path, width: int = 60000, height: int = 60000) -> Path:
    """A PNG whose header claims ``width x height`` 8-bit grey pixels (3.6 GB at the default)
    with a few rows of data: its IDAT is cut short."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    rows = zlib.compress(bytes((width + 1) * 16))
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", rows) + chunk(b"IEND", b"")
    )
    return path
