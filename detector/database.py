"""The object database file: every object's model in one compressed ``.npz``.

``save_database`` writes, and ``load_database`` reads back, a NumPy ``.npz`` archive of plain
arrays (no pickled objects; written atomically):

- ``format_version``: 0-D int64, ``FORMAT_VERSION``;
- ``names``: 1-D unicode array of the object names, in order;
- ``<name>/<field>`` for every object and every ``ObjectModel`` field listed in ``_ARRAYS``,
  with the dtype kind and number of dimensions given there (0-D arrays for the scalars).

Files of versions 2 and 3 still load: a field added later (``_ADDED``) that such a file
lacks reads as the value its references were made with. A missing, truncated or malformed
file raises ``FileFormatError`` naming the file and, where there is one, the field.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
from pfmf.detector.model import ObjectModel

from pfmf.errors import FileFormatError, InputError
from pfmf.fileio import atomic_write_bytes, load_npz

FORMAT_VERSION = 4
"""Version of the database file layout written by ``save_database`` (2: with the depth floor
quantile and the foreground fields; 3: with ``depth_region`` and ``depth_reference``; 4: with
``cct_smooth``). Version 2 and 3 files still load, their references read as made (version 2:
depth "object", 1.0; both: no CCT smoothing)."""

_ARRAYS = {  # field -> (dtype kind, ndim) as stored
    "size_m": ("f", 1), "view_deg": ("f", 2), "scales_px": ("f", 1), "scale_wh_px": ("f", 2),
    "scale_distance_m": ("f", 1), "parts_unit": ("f", 2), "colour": ("f", 4),
    "texture": ("f", 4), "depth": ("f", 4), "object_fraction": ("f", 3),
    "depth_extent_m": ("f", 0), "n_depth_bins": ("i", 0), "parts_grid": ("i", 1),
    "cct_radius": ("f", 0), "cct_threshold": ("f", 0), "depth_floor_quantile": ("f", 0),
    "query_foreground": ("b", 0), "foreground_mode": ("U", 0), "depth_region": ("f", 0),
    "depth_reference": ("U", 0), "depth_anchor": ("U", 0),
    "cct_relative": ("f", 0), "cct_smooth": ("f", 0),
}


_ADDED = {"depth_region": (3, 1.0), "depth_reference": (3, "object"),
          "depth_anchor": (3, "floor"), "cct_relative": (3, 0.0), "cct_smooth": (4, 0.0)}
"""Field -> (format version that added it, the value files of older versions were made
with): an older file lacking the field reads as that value."""
_SCALAR = {"f": float, "i": int, "b": bool, "U": str}
"""Stored dtype kind -> the Python type of a 0-D field."""


def save_database(path: str | Path, models: Mapping[str, ObjectModel] | Iterable[ObjectModel]):
    """Write models to one compressed ``.npz`` (atomic; no pickled objects).

    Keys: ``format_version``, ``names`` (unicode array) and ``<name>/<field>`` per model.
    Returns the path written.
    """
    items = list(models.values()) if isinstance(models, Mapping) else list(models)
    names = [m.name for m in items]
    if len(set(names)) != len(names) or not names:
        raise InputError(f"need one or more models with distinct names, got {names}")
    arrays: dict[str, np.ndarray] = {
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
        "names": np.array(names, dtype=np.str_),
    }
    for m in items:
        for field in _ARRAYS:
            arrays[f"{m.name}/{field}"] = np.asarray(getattr(m, field))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def _read(data, path: Path, key: str) -> np.ndarray:
    if key not in data.files:
        raise FileFormatError(path, "missing array", field=key)
    try:
        return data[key]
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise FileFormatError(path, f"array cannot be read ({exc})", field=key) from None


def load_database(path: str | Path) -> dict[str, ObjectModel]:
    """Read a database written by ``save_database`` -> name -> ObjectModel (in file order).

    A missing or truncated file, another ``format_version``, or a missing or malformed array
    raises FileFormatError naming the file and the field.
    """
    path = Path(path)
    with load_npz(path) as data:
        version = _read(data, path, "format_version")
        if version.shape != () or int(version) not in (2, 3, FORMAT_VERSION):
            raise FileFormatError(path, f"format_version {version.tolist()} is not the "
                                  f"supported {FORMAT_VERSION} (run pfmf learn again)",
                                  field="format_version")
        names = _read(data, path, "names")
        if names.ndim != 1 or names.dtype.kind != "U":
            raise FileFormatError(path, "must be a 1-D array of names", field="names")
        models = {}
        for name in names.tolist():
            kw = {}
            for field, (kind, ndim) in _ARRAYS.items():
                key = f"{name}/{field}"
                added, before = _ADDED.get(field, (0, None))
                if int(version) < added and key not in data.files:
                    kw[field] = _SCALAR[kind](before)
                    continue
                arr = _read(data, path, key)
                if arr.dtype.kind != kind or arr.ndim != ndim:
                    what = {"f": "float", "i": "integer", "b": "bool", "U": "text"}[kind]
                    raise FileFormatError(path, f"expected a {ndim}-D {what} array, got "
                                          f"{arr.ndim}-D {arr.dtype}", field=key)
                kw[field] = _SCALAR[kind](arr) if ndim == 0 else arr
            kw["parts_grid"] = tuple(int(g) for g in kw["parts_grid"])
            try:
                models[name] = ObjectModel(name=name, **kw)
            except InputError as exc:
                raise FileFormatError(path, f"inconsistent arrays: {exc}", field=f"{name}/") from None
    return models
