"""Saving and loading the bundled model file (torch's zip format, ``torch.save``).

Reading goes through ``torch_file.read_torch_file`` (like ``torch.load(..., weights_only=True)``
it allows only containers, numbers, strings and tensors, and it is faster) for both backends.
Torch and the model are imported in the functions, so that ``WeightsError``, the default path
and ``read_model_file`` can be used where torch is absent (``inference``).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import WeightsError
from .torch_file import TorchFileError, read_torch_file

if TYPE_CHECKING:
    from .model import Point2Skeleton

WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "point2skeleton_cpu.pt"


def save_model(model: Point2Skeleton, path: Path, meta: dict | None = None) -> None:
    """Write ``{"config", "state_dict", "meta"}``, loadable with ``weights_only=True``."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    torch.save({"config": model.config.to_dict(), "state_dict": state, "meta": meta or {}}, path)


def read_model_file(path: Path | str, *, tensors: bool = True) -> dict:
    """The model file's ``{"config", "state_dict", "meta"}``, tensors as numpy arrays (None with
    ``tensors=False``: the config and meta only, without reading the weights), without torch.

    Raises:
        WeightsError: naming the file, when it is missing or not a readable model file.
    """
    try:
        blob = read_torch_file(path, tensors=tensors)
    except FileNotFoundError as e:
        raise WeightsError(f"model file not found: {path}") from e
    except TorchFileError as e:
        raise WeightsError(f"model file is corrupt or unreadable: {path} ({e})") from e
    if not isinstance(blob, dict):
        raise WeightsError(f"model file is corrupt or unreadable: {path} (holds a {type(blob).__name__})")
    return blob


@functools.lru_cache(maxsize=4)
def _load_cached(path: str, mtime: float) -> Point2Skeleton:
    import torch

    from .config import ModelConfig
    from .model import Point2Skeleton

    blob = read_model_file(path)
    try:
        with torch.device("meta"):  # no random initialization: every tensor comes from the file
            model = Point2Skeleton(ModelConfig.from_dict(blob["config"]))
        state = {k: torch.as_tensor(v) for k, v in blob["state_dict"].items()}
        model.load_state_dict(state, assign=True)  # strict: a missing or extra key is an error
    except Exception as e:
        raise WeightsError(f"model file does not match this version of the code: {path} ({e})") from e
    model.meta = dict(blob.get("meta", {}))
    return model.eval()


def model_path(path: Path | str | None = None) -> Path:
    """The model file to load: ``path``, or the bundled one (``WeightsError`` if it is missing)."""
    path = Path(path) if path is not None else DEFAULT_WEIGHTS
    if not path.is_file():
        raise WeightsError(f"model file not found: {path}")
    return path


def load_model(path: Path | str | None = None) -> Point2Skeleton:
    """Load (and cache) a model in eval mode; ``model.meta`` holds the model card fields.

    Raises:
        WeightsError: naming the file, when it is missing, corrupt or incompatible.
    """
    path = model_path(path)
    return _load_cached(str(path.resolve()), path.stat().st_mtime)
