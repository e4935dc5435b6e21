"""Read a ``torch.save`` file of tensors without torch (numpy arrays instead of tensors).

The bundled model file (``weights.save_model``) is torch's zip format: ``<name>/data.pkl``, a
pickle whose tensors refer to raw little-endian storages ``<name>/data/<key>``. Like
``torch.load(..., weights_only=True)`` this unpickler allows only plain containers, numbers,
strings and tensors, so a model file cannot run code. It is what the torch-free inference path
(``numpy_net``) loads, so both paths read the same file.
"""

from __future__ import annotations

import collections
import pickle
import zipfile
from pathlib import Path

import numpy as np

from ..errors import WeightsError

_DTYPES = {
    "FloatStorage": np.float32,
    "DoubleStorage": np.float64,
    "HalfStorage": np.float16,
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}


class TorchFileError(WeightsError):
    """The file is not a torch zip file of tensors and plain containers (a model file that is
    not one is a ``WeightsError``; ``weights.read_model_file`` names the file)."""


def _rebuild_tensor(storage, offset, size, stride, *_):
    """``torch._utils._rebuild_tensor_v2``: a strided view of a storage, copied to an array
    (None where the storages are not read)."""
    if storage is None:
        return None
    item = storage.itemsize
    if not size:
        return storage[offset].copy()
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=tuple(size), strides=tuple(s * item for s in stride))
    return np.array(view)


def _rebuild_parameter(data, *_):
    return data


class _Unpickler(pickle.Unpickler):
    def __init__(self, file, archive: zipfile.ZipFile, prefix: str, tensors: bool):
        super().__init__(file)
        self.archive, self.prefix, self.tensors, self.storages = archive, prefix, tensors, {}

    def find_class(self, module, name):
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return _rebuild_tensor
        if module == "torch._utils" and name == "_rebuild_parameter":
            return _rebuild_parameter
        if module == "torch" and name in _DTYPES:
            return _DTYPES[name]
        if module == "collections" and name == "OrderedDict":
            return collections.OrderedDict
        raise TorchFileError(f"the file holds an object this reader does not allow: {module}.{name}")

    def persistent_load(self, pid):
        kind, dtype, key, _location, _numel = pid
        if kind != "storage":
            raise TorchFileError(f"unknown persistent id {kind!r}")
        if not self.tensors:
            return None
        if key not in self.storages:
            raw = self.archive.read(f"{self.prefix}/data/{key}")
            self.storages[key] = np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder("<"))
        return self.storages[key]


def read_torch_file(path: str | Path, *, tensors: bool = True) -> object:
    """The object saved with ``torch.save`` at ``path``, tensors as numpy arrays (``tensors=False``:
    as None, without reading their data, for the other fields of a model file).

    Raises:
        FileNotFoundError: no such file.
        TorchFileError: not a torch zip file, big-endian, or holding objects other than
            containers, numbers, strings and tensors.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            pickles = [n for n in archive.namelist() if n.endswith("/data.pkl")]
            if len(pickles) != 1:
                raise TorchFileError("not a torch zip file (no single data.pkl)")
            prefix = pickles[0][: -len("/data.pkl")]
            order = f"{prefix}/byteorder"
            if order in archive.namelist() and archive.read(order).strip() != b"little":
                raise TorchFileError("big-endian torch files are not supported")
            with archive.open(pickles[0]) as f:
                return _Unpickler(f, archive, prefix, tensors).load()
    except (zipfile.BadZipFile, pickle.UnpicklingError, EOFError, KeyError, ValueError) as e:
        raise TorchFileError(f"not a readable torch file: {e}") from e
