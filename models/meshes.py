"""Mesh conversion: the STL meshes shipped with example-robot-data become OBJ files in a cache.

Drake reads ``.obj``, ``.vtk`` and ``.gltf`` but not ``.stl``. At first use each STL is converted
(vertices de-duplicated, faces kept) into ``$EBEAC_CACHE_DIR/meshes`` (default ``~/.cache/ebeac``).
Converted copies are never committed; they are rebuilt on any machine from the installed package.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

_STL_TRIANGLE = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def cache_dir() -> Path:
    """The cache folder: ``$EBEAC_CACHE_DIR`` if set, else ``~/.cache/ebeac``."""
    root = os.environ.get("EBEAC_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "ebeac")
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def read_stl(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a binary or ASCII STL file. Returns ``(vertices (V, 3) float64, faces (F, 3) int64)``."""
    data = Path(path).read_bytes()
    if len(data) >= 84:
        count = int(np.frombuffer(data[80:84], np.uint32)[0])
        if 84 + 50 * count == len(data):
            tri = np.frombuffer(data[84:], _STL_TRIANGLE, count)["vertices"].reshape(-1, 3)
            return _dedupe(tri.astype(np.float64))
    text = data.decode("ascii", errors="strict")
    corners = [list(map(float, line.split()[1:4])) for line in text.splitlines() if line.strip().startswith("vertex")]
    if not corners or len(corners) % 3:
        raise ValueError(f"{path}: not a valid STL file")
    return _dedupe(np.asarray(corners, dtype=np.float64))


def _dedupe(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vertices, inverse = np.unique(np.round(corners, 9), axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1, 3).astype(np.int64)


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a Wavefront OBJ with area-weighted vertex normals, atomically (a temporary file, then rename)."""
    tri = vertices[faces]
    face_normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_normals)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in normals]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in faces]
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, path)


def stl_as_obj(stl_path: str | os.PathLike, tag: str) -> Path:
    """The OBJ conversion of ``stl_path`` in the cache (converted on first use)."""
    stl_path = Path(stl_path)
    out_dir = cache_dir() / "meshes" / tag
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / (stl_path.stem + ".obj")
    if not out.exists() or out.stat().st_mtime < stl_path.stat().st_mtime:
        write_obj(out, *read_stl(stl_path))
    return out
