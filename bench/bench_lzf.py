"""PCD's LZF: liblzf (python-neo-lzf, what anomap uses) against the pure-Python codec it
replaced, run in the same process on the same bytes, printed as JSON.

Run: ``.venv/bin/python bench/bench_lzf.py [MEGABYTES]`` (default 1.2, the size the issue
measured). The bytes are a binary PCD body of a real-looking map (float32 xyz + intensity), so
the ratio is what PCD files see; both directions are checked to give the same bytes.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from anomap.io.pointcloud.pcd import lzf_compress, lzf_decompress

# --- the pure-Python codec anomap had before (kept here only as the comparison) -------------

_LZF_MAX_OFF = 1 << 13
_LZF_MAX_REF = (1 << 8) + (1 << 3)  # 264 bytes
_LZF_MAX_LIT = 1 << 5
_LZF_SKIP_SHIFT = 5  # after 32 misses in a row, test every 2nd byte, after 64 every 3rd, ...


def py_lzf_decompress(src: bytes, size: int) -> bytes:
    """The ``size`` bytes an LZF stream decodes to; ValueError when the stream is corrupt."""
    out = bytearray()
    ip = 0
    n = len(src)
    try:
        while ip < n:
            ctrl = src[ip]
            ip += 1
            if ctrl < 32:
                end = ip + ctrl + 1
                if end > n:
                    raise ValueError(f"literal run at byte {ip - 1} runs past the end")
                out += src[ip:end]
                ip = end
                continue
            length = ctrl >> 5
            if length == 7:
                length += src[ip]
                ip += 1
            length += 2
            ref = len(out) - ((ctrl & 0x1F) << 8) - src[ip] - 1
            ip += 1
            if ref < 0:
                raise ValueError(f"back-reference at byte {ip - 2} points before the start")
            if ref + length <= len(out):
                out += out[ref : ref + length]
            else:
                # Overlapping copy: the reference repeats the last (len(out) - ref) bytes.
                pattern = out[ref:]
                out += (pattern * (length // len(pattern) + 1))[:length]
            if len(out) > size:
                break
    except IndexError as err:
        raise ValueError("the stream ends inside a back-reference") from err
    if len(out) != size:
        msg = f"decodes to {len(out)} bytes, the header says {size}"
        raise ValueError(msg)
    return bytes(out)


def _match_length(data: bytes, ref: int, i: int, limit: int) -> int:
    """Length of the common prefix of data[ref:] and data[i:], at most ``limit``."""
    if data[ref : ref + limit] == data[i : i + limit]:
        return limit
    lo, hi = 3, limit  # data[..+lo] equal, data[..+hi] not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if data[ref : ref + mid] == data[i : i + mid]:
            lo = mid
        else:
            hi = mid
    return lo


def py_lzf_compress(data: bytes) -> bytes:
    """An LZF stream of ``data`` (greedy matching on 3-byte keys; decodes with liblzf).

    After a long run without matches the search steps over bytes faster (as LZ4 does), so
    incompressible data costs little time and comes out as literal runs.
    """
    n = len(data)
    out = bytearray()
    table: dict[bytes, int] = {}
    lit = 0  # start of the pending literal run
    i = 0
    misses = 0
    while i < n - 2:
        key = data[i : i + 3]
        ref = table.get(key)
        table[key] = i
        if ref is None or i - ref > _LZF_MAX_OFF:
            misses += 1
            i += 1 + (misses >> _LZF_SKIP_SHIFT)
            continue
        misses = 0
        length = _match_length(data, ref, i, min(_LZF_MAX_REF, n - i))
        for s in range(lit, i, _LZF_MAX_LIT):
            chunk = data[s : min(s + _LZF_MAX_LIT, i)]
            out.append(len(chunk) - 1)
            out += chunk
        off = i - ref - 1
        code = length - 2
        if code < 7:
            out.append((code << 5) | (off >> 8))
        else:
            out.append((7 << 5) | (off >> 8))
            out.append(code - 7)
        out.append(off & 0xFF)
        i += length
        lit = i
    for s in range(lit, n, _LZF_MAX_LIT):
        chunk = data[s : s + _LZF_MAX_LIT]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


# --- the benchmark ----------------------------------------------------------------------------


def _body(megabytes: float) -> bytes:
    rng = np.random.default_rng(0)
    n = int(megabytes * 1e6 / 16)
    # a wall and a floor sampled at 1 cm with sensor noise: PCD columns stored field by field
    uv = rng.uniform(0, 10, size=(n, 2))
    xyz = np.column_stack([uv[:, 0], uv[:, 1], rng.normal(0, 0.003, n)]).astype(np.float32)
    intensity = rng.integers(0, 255, n).astype(np.float32)
    return b"".join(np.ascontiguousarray(c).tobytes() for c in (*xyz.T, intensity))


def _best(fn: object, *args: object, repeat: int = 3) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args)  # type: ignore[operator]
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    megabytes = float(sys.argv[1]) if len(sys.argv) > 1 else 1.2
    data = _body(megabytes)
    t_c, packed = _best(lzf_compress, data)
    t_d, unpacked = _best(lzf_decompress, packed, len(data))
    t_pc, py_packed = _best(py_lzf_compress, data, repeat=1)
    t_pd, py_unpacked = _best(py_lzf_decompress, packed, len(data), repeat=1)
    assert unpacked == data and py_unpacked == data
    # the streams are interchangeable: each codec reads the other's
    assert lzf_decompress(py_packed, len(data)) == data  # type: ignore[arg-type]
    out = {
        "bytes": len(data),
        "liblzf": {"compress_s": t_c, "decompress_s": t_d, "ratio": len(data) / len(packed)},  # type: ignore[arg-type]
        "pure_python": {
            "compress_s": t_pc,
            "decompress_s": t_pd,
            "ratio": len(data) / len(py_packed),  # type: ignore[arg-type]
        },
        "speedup": {"compress": t_pc / t_c, "decompress": t_pd / t_d},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
