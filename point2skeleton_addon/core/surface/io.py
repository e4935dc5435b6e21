"""Reading input geometry (.ply, .obj, .off, .stl, .glb, .gltf; point tables .xyz, .txt, .csv, .pts; .npy)
and writing envelopes."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import trimesh

from ..errors import InputError, readable_file

TABLE_FORMATS = (".xyz", ".txt", ".csv", ".pts")  # text tables of points, one per line
INPUT_FORMATS = (".ply", ".obj", ".off", ".stl", ".glb", ".gltf", *TABLE_FORMATS, ".npy")
SOUP_FORMATS = (".stl",)  # formats that store each triangle with its own corners: welded on reading
ENVELOPE_FORMATS = (".ply", ".obj", ".stl")


UNIT_TOLERANCE = 0.05  # a column triple whose rows' lengths are within this of 1 holds unit normals
UNIT_SHARE = 0.99  # ... at this share of the rows, at least (colours, intensities and labels are not unit vectors)


def _split_columns(table: np.ndarray, path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """``(M, 3)`` points (the first three columns) and ``(M, 3)`` normals: the first three
    consecutive later columns whose rows are unit vectors (``x y z nx ny nz``, or
    ``x y z r g b nx ny nz`` as scanning and photogrammetry tools write them), or None. Extra
    columns without them (colours, intensities) are left out with a warning naming ``path``:
    read as normals, a coloured cloud's skeleton lay half outside its shape."""
    if table.ndim != 2 or table.shape[1] <= 3:
        return table, None
    points, width = table[:, :3], table.shape[1]
    for start in range(3, width - 2):
        length = np.linalg.norm(np.asarray(table[:, start : start + 3], np.float64), axis=1)
        if len(length) and (np.abs(length - 1) <= UNIT_TOLERANCE).mean() >= UNIT_SHARE:
            return points, table[:, start : start + 3]
    extra = "column 4 holds" if width == 4 else f"columns 4-{width} hold"
    warnings.warn(
        f"{path.name}: {extra} no unit normals (colours or intensities?): read as points only, "
        "and their normals estimated",
        stacklevel=3,
    )
    return points, None


HEADER_LINES = 50  # a point table's header (column names, a point count) is at most this many lines
COMMENTS = ("#", "//")  # comment lines of point tables (CloudCompare writes "//X,Y,Z")


def _delimiter(line: str) -> str | None:
    """The column separator of a table row: a comma, a semicolon or white space (None)."""
    return "," if "," in line else ";" if ";" in line else None


def _is_point_row(line: str) -> bool:
    """Whether ``line`` is a row of at least three numbers (not a header or a comment)."""
    text = line.strip()
    if not text or text.startswith(COMMENTS):
        return False
    try:
        return len([float(v) for v in text.split(_delimiter(text))]) >= 3
    except ValueError:
        return False


def _read_table(path: Path) -> np.ndarray:
    """A text table of points ``(M, C)``: columns split by commas, semicolons or white space,
    as scanning and point-cloud tools write them (``x y z``, ``x,y,z,r,g,b``, ``x;y;z``). Header
    lines before the first row of at least three numbers are skipped (column names; a ``.pts``
    file's point count), so are comment lines (``#``, ``//``); any later row that is not a row
    of numbers is an error naming its line."""
    with open(path, encoding="utf-8", errors="replace") as f:
        head = [f.readline() for _ in range(HEADER_LINES)]
    start = next((i for i, line in enumerate(head) if _is_point_row(line)), None)
    if start is None:
        raise InputError(f"{path}: no row of at least three numbers (x y z) in its first {HEADER_LINES} lines")
    try:
        return np.loadtxt(path, ndmin=2, comments=COMMENTS, delimiter=_delimiter(head[start].strip()), skiprows=start)
    except ValueError as e:  # numpy names the row and column
        raise InputError(f"{path}: not a table of numbers after line {start} ({e})") from e


PLY_HEADER_BYTES = 1 << 16  # a PLY header (its elements, properties and comments) is at most this long
PLY_FORMATS = (b"ascii", b"binary_little_endian", b"binary_big_endian")
MESH_FORMAT_NAMES = {".ply": "PLY", ".obj": "OBJ", ".off": "OFF", ".stl": "STL", ".glb": "glTF", ".gltf": "glTF"}


def _check_ply_header(path: Path) -> None:
    """``InputError`` naming ``path`` unless it starts as a PLY file does: a ``ply`` line, a
    ``format`` line of a known encoding and an ``end_header`` line in its first
    ``PLY_HEADER_BYTES``; a text table or another format named ``.ply`` is told apart so from a
    PLY file whose data is damaged."""
    with open(path, "rb") as f:
        head = f.read(PLY_HEADER_BYTES)
    lines = [line.strip() for line in head.split(b"\n")]
    if lines[0] != b"ply":
        raise InputError(f"{path}: not a valid PLY file: it does not start with a 'ply' line (another format?)")
    fmt = lines[1].split() if len(lines) > 1 else []
    if len(fmt) != 3 or fmt[0] != b"format" or fmt[1] not in PLY_FORMATS:
        raise InputError(f"{path}: not a valid PLY file: its second line is not 'format ascii|binary_... 1.0'")
    if b"end_header" not in lines[:-1]:
        raise InputError(f"{path}: not a valid PLY file: its header does not end (no 'end_header' line)")


def _ply_normals(path: Path, count: int) -> np.ndarray | None:
    """Vertex normals ``(count, 3)`` (``nx``, ``ny``, ``nz``) of a PLY file, or None."""
    from plyfile import PlyData

    vertex = PlyData.read(str(path))["vertex"]
    names = vertex.data.dtype.names or ()
    if not {"nx", "ny", "nz"} <= set(names) or len(vertex.data) != count:
        return None
    return np.column_stack([vertex.data[k] for k in ("nx", "ny", "nz")]).astype(np.float64)


def read_geometry(path: str | Path) -> tuple[np.ndarray | trimesh.Trimesh, np.ndarray | None]:
    """The geometry in a file, and the normals of a point cloud when the file has them.

    Returns ``(points, normals)``: points ``(M, 3)`` (or a wrong-shaped array, for the engine to
    report) and normals ``(M, 3)`` or None; or ``(mesh, None)`` with a ``trimesh.Trimesh`` when
    the file has faces (the engine takes a mesh's normals from its faces; an STL's corners are
    welded, a glTF scene's meshes joined in their placed positions). Point normals come
    from PLY ``nx ny nz`` properties, or from the columns after ``x y z`` of a point table
    (``.xyz``, ``.txt``, ``.csv``, ``.pts``: ``_read_table``) or an ``(M, C)`` ``.npy`` array
    that hold unit vectors (``_split_columns``).

    Raises:
        InputError: unknown suffix, missing, empty file, a file that is not valid in its
            format (named, with the reader's reason: a text file named ``.ply``, a truncated
            binary PLY or STL), or one without vertices.
    """
    path, suffix = readable_file(path, INPUT_FORMATS, "a point cloud or a mesh")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")
    normals = None
    try:
        if suffix == ".npy":
            data, normals = _split_columns(np.load(path, allow_pickle=False), path)
        elif suffix in TABLE_FORMATS:
            data, normals = _split_columns(_read_table(path), path)
        else:
            if suffix == ".ply":
                _check_ply_header(path)
            data = trimesh.load(path, file_type=suffix[1:], force=None, process=False)
            if isinstance(data, trimesh.Scene):  # glTF: the nodes' meshes, placed by their transforms
                data = data.to_geometry() if data.geometry else trimesh.PointCloud(np.empty((0, 3)))
            if suffix in SOUP_FORMATS and isinstance(data, trimesh.Trimesh):
                data.merge_vertices()  # shared corners: the faces' neighbours (``face_orientation``)
            if suffix == ".ply" and not (isinstance(data, trimesh.Trimesh) and len(data.faces)):
                normals = _ply_normals(path, len(np.asarray(getattr(data, "vertices", ()))))
    except InputError:
        raise
    except Exception as e:  # every reader raises its own types for a damaged file
        if suffix in MESH_FORMAT_NAMES:
            raise InputError(
                f"{path}: not a valid {MESH_FORMAT_NAMES[suffix]} file, damaged or truncated ({type(e).__name__}: {e})"
            ) from e
        raise InputError(f"{path}: cannot read file ({type(e).__name__}: {e})") from e
    if suffix in MESH_FORMAT_NAMES and suffix != ".ply" and len(np.asarray(getattr(data, "vertices", ()))) == 0:
        # the OBJ and STL readers return nothing, not an error, for text they do not understand
        raise InputError(f"{path}: no vertices read: not a valid {MESH_FORMAT_NAMES[suffix]} file, or an empty one")
    if isinstance(data, trimesh.Trimesh):
        if len(data.vertices) == 0:
            raise InputError(f"{path}: file has no vertices")
        if len(data.faces):
            return data, None
        data = data.vertices
    if isinstance(data, trimesh.PointCloud):
        data = data.vertices
    data = np.asarray(data)
    if data.size == 0:
        raise InputError(f"{path}: file holds no points")
    return data, normals


def write_envelope(mesh: trimesh.Trimesh, path: str | Path) -> Path:
    """Write an envelope mesh as .ply, .obj or .stl (trimesh's exporters)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ENVELOPE_FORMATS:
        raise InputError(f"cannot write an envelope as '{suffix}': use one of {', '.join(ENVELOPE_FORMATS)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    return path
