"""Atomic, validated file input/output shared by every package.

Writes go to a temporary file in the same folder, are flushed and renamed into place, so a
crash never leaves a half-written file under the final name. Reads name the file and the
field that is wrong. No pickles, ever.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from pfmf.errors import FileFormatError, InputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644 & ~_umask())  # mkstemp makes 0600; give what open() would
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def to_json(obj: Any, *, indent: int | None = 2) -> str:
    """Deterministic JSON text (sorted keys, numpy values converted)."""
    return json.dumps(obj, indent=indent, sort_keys=True, default=_json_default) + "\n"


def atomic_write_json(path: str | os.PathLike, obj: Any, *, indent: int | None = 2) -> Path:
    return atomic_write_text(path, to_json(obj, indent=indent))


def read_json(path: str | os.PathLike, *, required: Iterable[str] = ()) -> Any:
    """Read a JSON file; a missing, truncated or malformed file, or a missing top-level
    field of ``required``, raises FileFormatError naming the file (and field)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileFormatError(path, "file not found") from None
    except OSError as exc:
        raise FileFormatError(path, f"cannot be read ({exc.strerror})") from None
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(path, f"not valid JSON ({exc.msg} at line {exc.lineno})") from None
    for name in required:
        if not isinstance(obj, dict) or name not in obj:
            raise FileFormatError(path, "missing field", field=name)
    return obj


NOT_NPZ = "not an .npz archive of plain arrays"
"""What a file that ``load_npz`` refuses is not."""


def _member_problem(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> str | None:
    """Why archive member ``info`` is not a plain (non-object) .npy array, or None."""
    if not info.filename.endswith(".npy"):
        return f"member {info.filename!r} is not an .npy array"
    fmt = np.lib.format
    try:
        with zf.open(info) as f:
            version = fmt.read_magic(f)
            read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            _, _, dtype = read(f)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile):
        return f"member {info.filename!r} is not a readable .npy array"
    if dtype.hasobject:
        return f"member {info.filename!r} holds Python objects"
    return None


def load_npz(path: str | os.PathLike) -> np.lib.npyio.NpzFile:
    """Open the .npz archive ``path`` for reading (use it in a ``with`` block); its arrays
    are read on access, never as pickles.

    A missing file, or one that is not a zip archive whose every member is an .npy array of
    a plain dtype (a text file, a truncated zip, a bare .npy, a pickle, an archive holding
    object arrays), raises FileFormatError naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(path, "file not found")
    if not zipfile.is_zipfile(path):
        raise FileFormatError(path, f"{NOT_NPZ} (not a zip archive)")
    try:
        with zipfile.ZipFile(path) as zf:
            problems = [p for i in zf.infolist() if (p := _member_problem(zf, i))]
        data = np.load(path, allow_pickle=False) if not problems else None
    except (ValueError, OSError, EOFError, zipfile.BadZipFile):
        raise FileFormatError(path, f"{NOT_NPZ} (unreadable zip archive; truncated?)") from None
    if problems:
        raise FileFormatError(path, f"{NOT_NPZ} ({problems[0]})")
    return data


def atomic_write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an 8-bit (H, W[, 3]) or 16-bit (H, W) image as PNG, atomically."""
    import cv2

    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise InputError(f"cannot encode {path} as PNG (dtype {image.dtype}, shape {image.shape})")
    return atomic_write_bytes(path, buf.tobytes())


def read_png(
    path: str | os.PathLike,
    *,
    dtype: np.dtype | type | None = None,
    channels: int | None = None,
    shape: tuple[int, int] | None = None,
) -> np.ndarray:
    """Read a PNG unchanged (8- or 16-bit), checking dtype, channel count and (H, W)."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise FileFormatError(path, "file not found")
    data = np.fromfile(path, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise FileFormatError(path, "not a readable PNG image (truncated or corrupt?)")
    if dtype is not None and img.dtype != np.dtype(dtype):
        raise FileFormatError(path, f"expected {np.dtype(dtype)} pixels, got {img.dtype}")
    got_c = 1 if img.ndim == 2 else img.shape[2]
    if channels is not None and got_c != channels:
        raise FileFormatError(path, f"expected {channels} channel(s), got {got_c}")
    if shape is not None and tuple(img.shape[:2]) != tuple(shape):
        raise FileFormatError(
            path, f"expected {shape[1]} x {shape[0]} pixels, got {img.shape[1]} x {img.shape[0]}"
        )
    return img


def file_digest(path: str | os.PathLike) -> str:
    """sha256 of a file (hex), to tie results (and a database's verifiers) to the file they came from."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
