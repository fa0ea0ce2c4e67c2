"""High-dynamic-range images for the reference: OpenEXR (``.exr``) and Radiance RGBE (``.hdr``, ``.pic``).

- EXR: read with OpenEXR's own Python package (``openexr``), the R, G and B channels (Y alone is
  grey), as float64; row 0 = the file's first scanline (the image's top, OpenEXR's ``INCREASING_Y``
  display order: y grows downwards).
- HDR: decoded here from the Radiance format (header lines, a blank line, the resolution string
  ``-Y H +X W`` or ``+Y H +X W``, then RGBE scanlines: flat, or run-length encoded per channel when
  they start 2, 2); a texel is m * 2^(e - 136) per channel (e = 0: black), the rule of Bruce Walter's
  ``rgbe.c`` and stb_image.  Row 0 = the image's top.

The renderer's image decoder is not used (the reference reads its inputs itself).  A file that cannot be
read is a one-line :class:`SceneError` naming it.
"""
from __future__ import annotations

import os

import numpy as np

from ..util.errors import SceneError

__all__ = ["HDR_EXTENSIONS", "read_hdr_rgb", "is_hdr_image"]

HDR_EXTENSIONS = (".exr", ".hdr", ".pic")


def is_hdr_image(path: str) -> bool:
    return os.path.splitext(path)[1].lower() in HDR_EXTENSIONS


def read_hdr_rgb(path: str) -> np.ndarray:
    """(H, W, 3) float64 linear RGB, row 0 = the image's top row."""
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".exr":
            return _read_exr(path)
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise SceneError(f"image cannot be read: {e.strerror or e}", file=path) from None
    return _decode_rgbe(data, path)


def _read_exr(path: str) -> np.ndarray:
    try:
        import OpenEXR
    except ImportError:  # pragma: no cover - a dependency of the package
        raise SceneError("reading EXR needs the 'openexr' package (pip install openexr)", file=path) from None
    try:
        with OpenEXR.File(path, separate_channels=True) as f:
            ch = {k: np.asarray(v.pixels, np.float64) for k, v in f.channels().items()}
    except Exception as e:   # OpenEXR raises RuntimeError / OSError with its own text
        raise SceneError(f"not a readable OpenEXR file: {' '.join(str(e).split())[:160]}", file=path) from None
    if all(c in ch for c in "RGB"):
        return np.stack([ch["R"], ch["G"], ch["B"]], axis=-1)
    if "Y" in ch:
        return np.repeat(ch["Y"][..., None], 3, axis=-1)
    raise SceneError(f"EXR without R, G, B or Y channels (has {', '.join(sorted(ch)) or 'none'})", file=path)


def _decode_rgbe(data: bytes, path: str) -> np.ndarray:
    def fail(msg: str) -> SceneError:
        return SceneError(f"not a readable Radiance HDR file: {msg}", file=path)
    if not data.startswith(b"#?"):
        raise fail("no '#?' signature")
    pos = 0
    fmt = None
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise fail("the header does not end")
        line = data[pos:end].strip()
        pos = end + 1
        if not line:
            break
        if line.startswith(b"FORMAT="):
            fmt = line[7:].decode("latin-1")
    if fmt not in (None, "32-bit_rle_rgbe"):
        raise fail(f"FORMAT={fmt} (only 32-bit_rle_rgbe)")
    end = data.find(b"\n", pos)
    res = data[pos:end if end >= 0 else len(data)].decode("latin-1").split()
    pos = end + 1
    if len(res) != 4 or res[0] not in ("-Y", "+Y") or res[2] != "+X":
        raise fail(f"resolution {' '.join(res)!r} (only -Y H +X W and +Y H +X W)")
    try:
        h, w = int(res[1]), int(res[3])
    except ValueError:
        raise fail(f"resolution {' '.join(res)!r}") from None
    buf = np.frombuffer(data, np.uint8, offset=pos)
    out = np.zeros((h, w, 4), np.uint8)
    k = 0
    for y in range(h):
        if 8 <= w < 32768 and k + 4 <= buf.size and buf[k] == 2 and buf[k + 1] == 2 and buf[k + 2] < 128:
            if (int(buf[k + 2]) << 8 | int(buf[k + 3])) != w:
                raise fail(f"scanline {y} has the wrong length")
            k += 4
            for c in range(4):
                x = 0
                while x < w:
                    if k >= buf.size:
                        raise fail("the data ends early")
                    n = int(buf[k])
                    k += 1
                    if n > 128:
                        n -= 128
                        if x + n > w or k >= buf.size:
                            raise fail(f"a bad run in scanline {y}")
                        out[y, x:x + n, c] = buf[k]
                        k += 1
                    else:
                        if n == 0 or x + n > w or k + n > buf.size:
                            raise fail(f"a bad run in scanline {y}")
                        out[y, x:x + n, c] = buf[k:k + n]
                        k += n
                    x += n
        else:
            if k + 4 * w > buf.size:
                raise fail("the data ends early")
            out[y] = buf[k:k + 4 * w].reshape(w, 4)
            k += 4 * w
    e = out[..., 3].astype(np.int64)
    scale = np.where(e > 0, np.ldexp(1.0, e - 136), 0.0)
    rgb = out[..., :3].astype(np.float64) * scale[..., None]
    return rgb if res[0] == "-Y" else rgb[::-1].copy()
