"""Reading height fields and writing results: the only module that touches paths.

Readers and writers are looked up by file extension in `READERS` and `WRITERS`.
To add a format (GeoTIFF, 16-bit PNG, ...), write a reader that returns
``(array, meta)`` and a writer that takes ``(file, array)``, and register both
under the extension; nothing else in hfao needs to change.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

#: The demo terrain shipped inside the package (see data/README.md).
DEMO_PATH = Path(__file__).parent / "data" / "slovenia_ptuj_1m.npz"

_NPY_MAGIC = b"\x93NUMPY"


def _read_npy(path: Path) -> tuple[np.ndarray, dict]:
    with open(path, "rb") as file:
        magic = file.read(len(_NPY_MAGIC))
    if magic != _NPY_MAGIC:
        kind = "an .npz archive" if magic.startswith(b"PK") else "not a .npy file"
        raise ValueError(f"{path}: {kind} (no NumPy .npy header)")
    try:
        # allow_pickle=False: a .npy file must never be able to run code on load.
        arr = np.load(path, allow_pickle=False)
    except ValueError as err:
        if "Object arrays" in str(err):
            raise ValueError(f"{path}: holds Python objects, not numbers") from None
        raise ValueError(f"{path}: corrupt .npy file ({err})") from None
    except EOFError:
        raise ValueError(f"{path}: corrupt .npy file (truncated)") from None
    # .npy carries no georeferencing: the caller supplies cell size and CRS.
    return arr, {"format": "npy", "cell_size": None, "crs": None}


def _write_npy(file: BinaryIO, array: np.ndarray) -> None:
    np.save(file, array, allow_pickle=False)


#: Height-field readers by lower-case extension: ``reader(path) -> (array, meta)``.
READERS: dict[str, Callable[[Path], tuple[np.ndarray, dict]]] = {".npy": _read_npy}

#: Array writers by lower-case extension: ``writer(binary_file, array)``.
WRITERS: dict[str, Callable[[BinaryIO, np.ndarray], None]] = {".npy": _write_npy}


def _lookup(table: dict, path: Path, what: str):
    ext = path.suffix.lower()
    if ext not in table:
        known = ", ".join(sorted(table))
        raise ValueError(
            f"{path}: cannot {what} {ext or 'files without an extension'}; supported: {known}"
        )
    return table[ext]


def read_height_field(path) -> tuple[np.ndarray, dict]:
    """Read a 2-D numeric height field from `path`.

    Parameters
    ----------
    path : str or os.PathLike
        A file whose extension is in `READERS` (for now ``.npy``).

    Returns
    -------
    array : numpy.ndarray, shape (rows, cols)
        Heights as stored (any real dtype); row 0 is north.
    meta : dict
        ``format``, plus ``cell_size`` ((dx, dy) in map units) and ``crs`` where the
        format records them, else None.

    Raises
    ------
    OSError
        The file is missing or unreadable (FileNotFoundError, PermissionError, ...).
    ValueError
        Unsupported extension, corrupt file, object or non-numeric dtype, not 2-D,
        or empty. The message starts with the path.

    Examples
    --------
    >>> import numpy as np, tempfile, os, hfao.io
    >>> path = os.path.join(tempfile.mkdtemp(), "z.npy")
    >>> hfao.io.write_array(path, np.zeros((3, 4), np.float32))
    >>> z, meta = hfao.io.read_height_field(path)
    >>> z.shape, meta["format"]
    ((3, 4), 'npy')
    """
    path = Path(path)
    reader = _lookup(READERS, path, "read")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a directory, not a height-field file")
    arr, meta = reader(path)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{path}: dtype {arr.dtype} is not a real number type")
    if arr.ndim != 2:
        raise ValueError(f"{path}: a height field must be 2-D (rows, cols), got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{path}: the height field is empty (shape {arr.shape})")
    return arr, meta


def atomic_write(path, write: Callable[[BinaryIO], None], *, overwrite: bool = False) -> None:
    """Create `path` by calling ``write(binary_file)``, all or nothing.

    The data go to a temporary file in the same directory, which is then renamed
    over `path`; on any error the temporary file is removed, so `path` is never
    left half-written.

    Raises
    ------
    FileExistsError
        `path` exists and `overwrite` is false.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a directory")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: already exists (pass overwrite to replace it)")
    parent = path.parent
    if not parent.is_dir():
        raise FileNotFoundError(f"{parent}: output directory does not exist")
    tmp = parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
    # O_EXCL with mode 0o666: a fresh file that the umask restricts like any other.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(fd, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        if overwrite:
            os.replace(tmp, path)
        else:
            _rename_no_clobber(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _rename_no_clobber(tmp: Path, path: Path) -> None:
    # A hard link fails if `path` appeared since the check above; fall back to a
    # plain rename where the file system has no hard links.
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise FileExistsError(f"{path}: already exists (pass overwrite to replace it)") from None
    except OSError:
        if path.exists():
            raise FileExistsError(f"{path}: already exists") from None
        os.replace(tmp, path)
        return
    tmp.unlink()


def write_array(path, array, overwrite: bool = False) -> None:
    """Write a numeric array to `path` atomically, in the format its extension names.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; its extension must be in `WRITERS` (for now ``.npy``).
    array : array_like
        Real numbers of any shape (object, string and structured arrays are refused).
    overwrite : bool
        Replace `path` if it exists; otherwise an existing file raises.

    Raises
    ------
    ValueError
        Unsupported extension or non-numeric array.
    FileExistsError
        `path` exists and `overwrite` is false.
    """
    path = Path(path)
    writer = _lookup(WRITERS, path, "write")
    arr = np.asarray(array)
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"{path}: refusing to write dtype {arr.dtype}; only real numbers")
    atomic_write(path, lambda file: writer(file, arr), overwrite=overwrite)


def load_demo() -> tuple[np.ndarray, dict]:
    """The shipped demo terrain: a 1 m LiDAR DTM near Ptuj, Slovenia.

    Returns
    -------
    elevation : numpy.ndarray, float32 (1000, 1000)
        Heights in metres, row 0 north.
    meta : dict
        ``path``, ``cell_size`` ((dx, dy) in metres), ``crs``, ``bounds`` (left,
        bottom, right, top) and ``attribution`` (credit it when you publish images).

    Examples
    --------
    >>> import hfao.io
    >>> z, meta = hfao.io.load_demo()
    >>> z.shape, meta["cell_size"], meta["crs"]
    ((1000, 1000), (1.0, 1.0), 'EPSG:3794')
    """
    with np.load(DEMO_PATH, allow_pickle=False) as data:
        size = float(data["cell_size"])
        meta = {
            "path": str(DEMO_PATH),
            "format": "npz",
            "cell_size": (size, size),
            "crs": str(data["crs"]),
            "bounds": tuple(float(v) for v in data["bounds"]),
            "attribution": str(data["attribution"]),
        }
        return data["elevation"], meta
