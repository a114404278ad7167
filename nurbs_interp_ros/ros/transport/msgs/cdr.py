"""XCDR1 codec of the generated message classes.

``serialize``/``deserialize`` write and read the same bytes as rmw_cyclonedds and rosbags:
4-byte encapsulation header ``00 01 00 00`` (CDR little endian) + body aligned relative to the
body start. Sequences may be lists, tuples, ``array.array`` or numpy arrays.
"""
from __future__ import annotations

import array
import struct
import sys
from typing import Any

from .idl import PRIMITIVES, REGISTRY, SPECS

CDR_HEADER = b"\x00\x01\x00\x00"
_LE = sys.byteorder == "little"
_U32 = struct.Struct("<I")


class _Buf:
    __slots__ = ("b",)

    def __init__(self) -> None:
        self.b = bytearray(CDR_HEADER)

    def align(self, n: int) -> None:
        pad = (-(len(self.b) - 4)) % n
        if pad:
            self.b += bytes(pad)


def _enc_string(buf: _Buf, s: str) -> None:
    data = s.encode("utf-8")
    buf.align(4)
    buf.b += _U32.pack(len(data) + 1)
    buf.b += data
    buf.b += b"\x00"


def _prim_bytes(code: str, seq: Any) -> bytes:
    if isinstance(seq, array.array) and seq.typecode == code and _LE:
        return seq.tobytes()
    if type(seq).__module__ == "numpy":
        import numpy as np
        return np.ascontiguousarray(seq, dtype="<" + code).tobytes()
    if code == "B" and isinstance(seq, (bytes, bytearray)):
        return bytes(seq)
    return struct.pack(f"<{len(seq)}{code}", *seq)


def _byte_val(v: Any) -> int:
    return v[0] if isinstance(v, (bytes, bytearray)) else int(v)


# Per message type, its fields as the encoder walks them (built once per type): name, array kind,
# fixed size, base type, is a string, struct code, item size, Struct of one item, is a byte.
_PLANS: dict[str, tuple] = {}


def _plan(typename: str) -> tuple:
    plan = _PLANS.get(typename)
    if plan is None:
        steps = []
        for f in SPECS[typename]:
            code = PRIMITIVES[f.base][0] if f.base in PRIMITIVES else None
            steps.append((f.name, f.kind, f.size, f.base, f.base == "string", code,
                          struct.calcsize(code) if code else 0,
                          struct.Struct("<" + code) if code else None, f.base == "byte"))
        plan = _PLANS[typename] = tuple(steps)
    return plan


def _encode_into(buf: _Buf, msg: Any, typename: str) -> None:
    b = buf.b
    for name, kind, size, base, is_str, code, n, one, is_byte in _plan(typename):
        v = getattr(msg, name)
        if kind is None:
            if is_str:
                _enc_string(buf, v)
            elif code is not None:
                pad = (4 - len(b)) % n
                if pad:
                    b += bytes(pad)
                b += one.pack(_byte_val(v) if is_byte else v)
            else:
                _encode_into(buf, v, base)
            continue
        n_items = len(v)
        if kind == "seq":
            pad = (4 - len(b)) % 4
            if pad:
                b += bytes(pad)
            b += _U32.pack(n_items)
        elif n_items != size:
            raise ValueError(f"{typename}.{name}: expected {size} items, got {n_items}")
        if is_str:
            for s in v:
                _enc_string(buf, s)
        elif code is not None:
            if n_items:
                pad = (4 - len(b)) % n
                if pad:
                    b += bytes(pad)
                if is_byte:
                    v = [_byte_val(x) for x in v]
                b += _prim_bytes(code, v)
        else:
            for item in v:
                _encode_into(buf, item, base)


def serialize(msg: Any) -> bytes:
    """XCDR1 bytes of ``msg`` (header included) exactly as the transport writes them."""
    buf = _Buf()
    _encode_into(buf, msg, msg.__ros_type__)
    return bytes(buf.b)


def _decode(data: memoryview, pos: int, typename: str) -> tuple[Any, int]:
    cls = REGISTRY[typename]
    values = {}
    for f in SPECS[typename]:
        if f.kind is None and f.base not in PRIMITIVES and f.base != "string":
            values[f.name], pos = _decode(data, pos, f.base)
            continue
        if f.kind is None:
            count = None
        elif f.kind == "seq":
            pos += (-(pos - 4)) % 4
            (count,) = _U32.unpack_from(data, pos)
            pos += 4
        else:
            count = f.size
        if f.base == "string":
            items = []
            for _ in range(1 if count is None else count):
                pos += (-(pos - 4)) % 4
                (n,) = _U32.unpack_from(data, pos)
                items.append(bytes(data[pos + 4:pos + 3 + n]).decode("utf-8"))
                pos += 4 + n
            values[f.name] = items[0] if count is None else items
        elif f.base in PRIMITIVES:
            code = PRIMITIVES[f.base][0]
            size = struct.calcsize(code)
            n = 1 if count is None else count
            if n:
                pos += (-(pos - 4)) % size
            raw = struct.unpack_from(f"<{n}{code}", data, pos)
            pos += n * size
            if f.base == "byte":
                raw = [bytes([x]) for x in raw]
            if count is None:
                values[f.name] = raw[0]
            elif f.base in ("float64", "float32"):
                values[f.name] = array.array(code, raw)
            elif f.base in ("char", "uint8") and f.kind == "fixed":
                values[f.name] = bytes(raw)
            else:
                values[f.name] = list(raw)
        else:
            items = []
            for _ in range(count):
                item, pos = _decode(data, pos, f.base)
                items.append(item)
            values[f.name] = items
    return cls(**values), pos


def deserialize(data: bytes | memoryview, msg_type: type | str) -> Any:
    """Decode XCDR1 bytes (header included, little or big endian rejected) into ``msg_type``."""
    typename = msg_type if isinstance(msg_type, str) else msg_type.__ros_type__
    view = memoryview(data)
    if bytes(view[:2]) != b"\x00\x01":
        raise ValueError(f"not little-endian XCDR1 data: header {bytes(view[:4]).hex()}")
    msg, _ = _decode(view, 4, typename)
    return msg
