"""The arrays of a scene's .npz file (``Scene.save``) as the arguments of a ``Scene``, each
checked for its shape, so that a damaged file is named as one (``Scene.load``)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np


def scene_fields(data: dict[str, np.ndarray]) -> dict[str, Any]:
    """The arguments of a Scene from the arrays of its .npz (see :meth:`Scene.save`)."""
    for key in ("name", "source", "meta", "fps"):
        if data[key].ndim != 0:
            raise ValueError(f"{key!r} must be a single value, got shape {data[key].shape}")
    meta = json.loads(str(data["meta"]))
    if not isinstance(meta, dict):
        raise ValueError(f"'meta' must be a JSON object, got {type(meta).__name__}")
    names, xy = data["object_names"], np.asarray(data["object_xy"], dtype=np.float64)
    if names.ndim != 1 or xy.shape != (len(names), 2):
        raise ValueError(f"object_xy must be ({len(names)}, 2), got {xy.shape}")
    return {
        "tracks": data["tracks"],
        "ids": data["ids"],
        "kinds": data["kinds"],
        "fps": float(data["fps"]),
        "timestamps": data["timestamps"],
        "name": str(data["name"]),
        "source": str(data["source"]),
        "objects": {str(k): (float(x), float(y)) for k, (x, y) in zip(names.tolist(), xy)},
        "meta": meta,
    }
