"""Saving and loading the bundled model file (``torch.load(..., weights_only=True)``).

Torch and the model are imported in the functions, so that ``WeightsError`` and the default
path can be used where torch is absent (``inference``).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import WeightsError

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


@functools.lru_cache(maxsize=4)
def _load_cached(path: str, mtime: float) -> Point2Skeleton:
    import torch

    from .config import ModelConfig
    from .model import Point2Skeleton

    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError as e:
        raise WeightsError(f"model file not found: {path}") from e
    except Exception as e:  # torch raises many types for a damaged file
        raise WeightsError(f"model file is corrupt or unreadable: {path} ({type(e).__name__})") from e
    try:
        model = Point2Skeleton(ModelConfig.from_dict(blob["config"]))
        model.load_state_dict(blob["state_dict"])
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
