"""JSON that every reader accepts: non-finite numbers become ``null`` (``json.dumps`` would write
the bare ``NaN``/``Infinity`` that strict parsers reject) and NumPy scalars become numbers."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

__all__ = ["dumps"]


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any, indent: int | None = None) -> str:
    """``value`` as strict JSON (raises on anything that is not JSON data)."""
    return json.dumps(_clean(value), indent=indent, allow_nan=False)
