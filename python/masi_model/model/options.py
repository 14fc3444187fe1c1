"""The :class:`~masi_model.model.darnn.DARNN` constructor's arguments, checked before any layer is
built (ValueError naming the argument)."""

from __future__ import annotations

from . import decoding, motion


def check_sizes(
    n_series: int,
    history: int,
    future: int,
    hidden: int,
    embedding_dim: int,
    coord_dim: int,
    n_classes: int | None,
) -> None:
    """Refuse sizes a DARNN cannot have (ValueError naming the argument)."""
    for name, value, low in (
        ("n_series", n_series, 1),
        ("history", history, 2),
        ("future", future, 1),
        ("hidden", hidden, 1),
        ("embedding_dim", embedding_dim, 1),
        ("coord_dim", coord_dim, 1),
    ):
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if n_classes is not None and (not isinstance(n_classes, int) or n_classes < 2):
        raise ValueError(f"n_classes must be None or an integer >= 2, got {n_classes!r}")


def residual_rule(residual: bool | str) -> str:
    """The residual rule a ``residual`` argument names (True: "position", False: "none")."""
    if isinstance(residual, bool):
        return "position" if residual else "none"
    if residual not in motion.RESIDUALS:
        raise ValueError(
            f"residual must be one of {motion.RESIDUALS} (or a bool), got {residual!r}"
        )
    return residual


def check_options(
    categorical: bool,
    residual: str,
    coord_features: str,
    heading_frame: bool,
    persistence_skip: bool,
    decode: str,
    coord_dim: int,
) -> None:
    """Refuse options of the other kind of framework, or unknown ones (ValueError)."""
    if coord_features not in motion.FEATURES:
        raise ValueError(
            f"coord_features must be one of {tuple(motion.FEATURES)}, got {coord_features!r}"
        )
    if decode not in decoding.RULES:
        raise ValueError(f"decode must be one of {decoding.RULES}, got {decode!r}")
    if categorical:
        if residual != "none" or heading_frame or coord_features != "position":
            raise ValueError(
                "residual, heading_frame and coord_features are for coordinates "
                "(n_classes=None) only"
            )
        return
    if persistence_skip or decode != "argmax":
        raise ValueError(
            "persistence_skip, velocity_skip and decode are for QTC indices (n_classes set) only"
        )
    if coord_dim != 2 and (residual == "velocity" or heading_frame or coord_features != "position"):
        raise ValueError("the motion features, heading frame and velocity rule need coord_dim=2")


__all__ = ["check_options", "check_sizes", "residual_rule"]
