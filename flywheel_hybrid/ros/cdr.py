"""CDR ``std_msgs/msg/Float64MultiArray`` without rclpy's message objects: every node's wire path.

Every input is hostile: :func:`decode_float64_multiarray_cdr` returns the ``data`` floats of
a well-formed buffer or raises :class:`CdrError`, whatever bytes arrive (any length, any
encapsulation, any declared counts); it never raises anything else, never reads past the
buffer and does work bounded by the buffer's length.  It is the decode of every node's
control input (``ros.nodes.common.decode_raw``) and of the recorder's.

:class:`Float64MultiArrayEncoder` writes the bytes ``rclpy.serialization.serialize_message``
writes for a ``Float64MultiArray`` with a fixed layout (a test holds them equal), which a
publisher sends as they are (``Publisher.publish(bytes)``).  Why: on the tick path, building
the message object (a Python setter that checks every element, then the conversion to C)
and, on the other side, building it again from the bytes cost more than the arithmetic the
nodes do; the wire type and bytes stay ``std_msgs/msg/Float64MultiArray``, so ``ros2 topic
echo``, rosbag2 and any ROS node read them as before.
"""
from __future__ import annotations

import struct
from typing import List

__all__ = ["CdrError", "Float64MultiArrayEncoder", "decode_float64_multiarray_cdr", "encode_clock_cdr"]

_ENCAPSULATION = {b"\x00\x00": ">", b"\x00\x01": "<"}      # plain CDR, big / little endian
_HEADER = 4                       # encapsulation id (2 bytes) + options (2 bytes)
_MIN_DIM = 4 + 1 + 4 + 4          # label length, at least its NUL, size, stride


_LITTLE_ENDIAN_CDR = b"\x00\x01\x00\x00"       # encapsulation as rclpy writes it (plain CDR, little endian)
_U32 = struct.Struct("<I")
_CLOCK = struct.Struct("<iI")                  # rosgraph_msgs/Clock: builtin_interfaces/Time sec, nanosec


class CdrError(ValueError):
    """A buffer that is not a well-formed CDR ``Float64MultiArray``; the message says how."""


def decode_float64_multiarray_cdr(data) -> List[float]:
    """The ``data`` elements of a CDR-serialized ``std_msgs/msg/Float64MultiArray``.

    A direct walk of the plain CDR layout (encapsulation header, layout dims as label
    string, size and stride, ``data_offset``, then the float64 sequence aligned to 8 bytes
    from the start of the payload), so the recorder does not build a message object per
    sample.  The float values themselves are returned as they are (NaN and infinities
    included): judging them is the contract's job.

    Parameters
    ----------
    data : bytes-like
        The serialized message (``serialize_message`` output or a ``raw=True`` message).

    Returns
    -------
    list of float
        The array's ``data``.

    Raises
    ------
    CdrError
        Not bytes-like, an encapsulation other than plain CDR (big or little endian), a
        truncated buffer, a dimension label without its terminating NUL, or counts that do
        not fit the buffer.
    """
    try:
        buf = memoryview(data).cast("B")
    except (TypeError, ValueError):
        raise CdrError(f"not a byte buffer: {type(data).__name__}") from None
    size = len(buf)
    if size < _HEADER + 8:
        raise CdrError(f"CDR buffer too short ({size} bytes)")
    e = _ENCAPSULATION.get(bytes(buf[:2]))
    if e is None:
        raise CdrError(f"unsupported CDR encapsulation {bytes(buf[:2]).hex()}")
    u32 = struct.Struct(e + "I")

    def read_u32(off: int) -> tuple[int, int]:
        off = _HEADER + ((off - _HEADER + 3) & ~3)
        if off + 4 > size:
            raise CdrError(f"CDR buffer truncated at byte {off}")
        return u32.unpack_from(buf, off)[0], off + 4

    ndim, off = read_u32(_HEADER)
    if ndim * _MIN_DIM > size - off:
        raise CdrError(f"{ndim} layout dimensions cannot fit in {size} bytes")
    for _ in range(ndim):
        slen, off = read_u32(off)
        if slen < 1 or off + slen > size:
            raise CdrError(f"dimension label of {slen} bytes does not fit the buffer")
        if buf[off + slen - 1] != 0:
            raise CdrError("dimension label is not NUL-terminated")
        off += slen
        _, off = read_u32(off)                 # size
        _, off = read_u32(off)                 # stride
    _, off = read_u32(off)                     # data_offset
    n, off = read_u32(off)
    off = _HEADER + ((off - _HEADER + 7) & ~7)
    if off + 8 * n > size:
        raise CdrError(f"{n} float64 elements do not fit the buffer")
    return list(struct.unpack_from(f"{e}{n}d", buf, off))


class Float64MultiArrayEncoder:
    """The CDR bytes of ``Float64MultiArray`` messages that share one layout.

    The layout (dimensions and ``data_offset``) is encoded once; :meth:`encode` adds the
    ``data`` sequence: its length, the padding to 8 bytes, the float64 values.

    Parameters
    ----------
    dims : sequence of (label, size, stride)
        ``layout.dim`` of every message (a label is text without NUL).
    data_offset : int
        ``layout.data_offset``.
    """

    def __init__(self, dims, data_offset: int = 0):
        out = bytearray(_LITTLE_ENDIAN_CDR)

        def put_u32(value: int) -> None:
            out.extend(b"\0" * ((-(len(out) - _HEADER)) % 4))      # CDR aligns from the payload's start
            out.extend(_U32.pack(value))

        put_u32(len(dims))
        for label, size, stride in dims:
            if "\0" in label:
                raise ValueError(f"dimension label {label!r}: a CDR string cannot hold a NUL")
            text = label.encode("utf-8") + b"\0"
            put_u32(len(text))
            out.extend(text)
            put_u32(size)
            put_u32(stride)
        put_u32(data_offset)
        out.extend(b"\0" * ((-(len(out) - _HEADER)) % 4))           # where the sequence length goes
        self._prefix = bytes(out)
        # the float64 elements start at the next multiple of 8 after the sequence length
        self._pad = (-(len(out) + 4 - _HEADER)) % 8
        self._bodies: dict[int, struct.Struct] = {}

    def encode(self, values) -> bytes:
        """The serialized message with ``data`` = ``values`` (floats; NaN and infinities as they are)."""
        n = len(values)
        body = self._bodies.get(n)
        if body is None:
            body = self._bodies[n] = struct.Struct(f"<I{self._pad}x{n}d")
        return self._prefix + body.pack(n, *values)


def encode_clock_cdr(t_s: float) -> bytes:
    """The CDR bytes of a ``rosgraph_msgs/msg/Clock`` at ``t_s`` >= 0 seconds, as
    ``serialize_message`` writes them (a test holds them equal): the plant's ``/clock``, published
    each tick without building the message objects."""
    sec = int(t_s)
    return _LITTLE_ENDIAN_CDR + _CLOCK.pack(sec, int(round((t_s - sec) * 1e9)))
