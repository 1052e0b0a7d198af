"""Image decoding to BGR uint8 (JPEG/PNG via OpenCV; raw rgb8/bgr8/mono8/rgba8/bgra8/mono16)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from occfuse.errors import DecodeError

if TYPE_CHECKING:  # (types decodes its images with this module)
    from occfuse.types import Image

MAX_IMAGE_PIXELS = 50_000_000
"""The most pixels an encoded image may decode to (50 Mpx, 150 MB as BGR): above the largest
camera sensors in use. The size is read from the PNG or JPEG header before anything is decoded,
so a small file claiming a huge image (a decompression bomb) costs nothing."""

_CHANNELS = {"rgb8": 3, "bgr8": 3, "mono8": 1, "8uc1": 1, "8uc3": 3, "rgba8": 4, "bgra8": 4}


def imdecode_quiet(buf: np.ndarray, flags: int) -> Any:
    """``cv2.imdecode``, or None for bad bytes, without OpenCV's own log line on stderr.

    OpenCV prints ``[ERROR:0@...] global loadsave.cpp ... imdecode_`` for a truncated image
    before returning None; the caller raises a one-line error of its own, so the user would
    see two. The log level is process-wide, so it is restored right after. A header claiming
    more pixels than OpenCV allows raises ``cv2.error`` instead: None too.
    """
    size = encoded_size(bytes(buf[:65536]))
    if size is not None and size[0] * size[1] > MAX_IMAGE_PIXELS:
        return None
    logging = getattr(getattr(cv2, "utils", None), "logging", None)
    level = None if logging is None else logging.getLogLevel()
    if logging is not None:
        logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        return cv2.imdecode(buf, flags)
    except cv2.error:
        return None
    finally:
        if logging is not None:
            logging.setLogLevel(level)


def encoded_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's IHDR or a JPEG's SOF marker, or None when not found."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if data[:2] != b"\xff\xd8":
        return None
    off = 2
    while off + 9 <= len(data):
        if data[off] != 0xFF:
            return None
        marker = data[off + 1]
        if marker == 0xFF:  # fill byte
            off += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:  # no length field
            off += 2
            continue
        length = int.from_bytes(data[off + 2 : off + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # start of frame
            height = int.from_bytes(data[off + 5 : off + 7], "big")
            width = int.from_bytes(data[off + 7 : off + 9], "big")
            return width, height
        off += 2 + length
    return None


def decode_image(image: Image) -> np.ndarray:
    """Decode ``image`` to BGR uint8, shape (height, width, 3).

    Raises
    ------
    DecodeError
        The bytes are not a valid image of the stated encoding.
    """
    if image.encoding in ("jpeg", "png"):
        size = encoded_size(bytes(image.data[:65536]))
        if size is not None and size[0] * size[1] > MAX_IMAGE_PIXELS:
            raise DecodeError(
                f"{image.encoding} image at {image.stamp_ns} ns claims {size[0]}x{size[1]} "
                f"pixels, more than occfuse decodes ({MAX_IMAGE_PIXELS} pixels)"
            )
        buf = np.frombuffer(image.data, dtype=np.uint8)
        out = imdecode_quiet(buf, cv2.IMREAD_COLOR) if buf.size else None
        if out is None:
            raise DecodeError(f"cannot decode {image.encoding} image at {image.stamp_ns} ns")
        return out
    return _decode_raw(image)


def _decode_raw(image: Image) -> np.ndarray:
    enc = image.encoding.lower()
    if enc == "mono16" or enc == "16uc1":
        arr = _rows(image, 2).view(">u2" if image.big_endian else "<u2")[:, : image.width]
        gray = (arr >> 8).astype(np.uint8)
        return cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
    if enc not in _CHANNELS:
        raise DecodeError(f"unsupported raw image encoding {image.encoding!r}")
    ch = _CHANNELS[enc]
    arr = _rows(image, ch)[:, : image.width * ch].reshape(image.height, image.width, ch)
    if ch == 1:
        return cv2.cvtColor(arr, cv2.COLOR_GRAY2BGR)
    code = {"rgb8": cv2.COLOR_RGB2BGR, "rgba8": cv2.COLOR_RGBA2BGR, "bgra8": cv2.COLOR_BGRA2BGR}
    return cv2.cvtColor(arr, code[enc]) if enc in code else np.ascontiguousarray(arr)


def _rows(image: Image, bytes_per_px: int) -> np.ndarray:
    step = image.step or image.width * bytes_per_px
    need = step * image.height
    if image.width <= 0 or image.height <= 0 or step < image.width * bytes_per_px:
        raise DecodeError(f"raw image has bad size {image.width}x{image.height} step {image.step}")
    if len(image.data) < need:
        raise DecodeError(f"raw image data has {len(image.data)} bytes, needs {need}")
    return np.frombuffer(image.data, dtype=np.uint8, count=need).reshape(image.height, step)
