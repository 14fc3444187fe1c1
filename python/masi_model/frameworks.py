"""The paper's three frameworks and the names of the results they (and the baselines) produce.

One network (:class:`masi_model.model.darnn.DARNN`), three uses (Sec. III-B and IV of the paper):

- ``QTC-4`` (F^QTC-4): QTC_C1 dictionary indices in and out (82 classes, impossible = 81),
  cross-entropy loss.
- ``QTC-6`` (F^QTC-6): the same with QTC_C2 (730 classes, impossible = 729).
- ``ts`` (F^ts): coordinates in and out, RMSE loss; its predictions are turned into C1 labels
  (result ``ts,1``) and C2 labels (``ts,2``) with the rule used for the true labels.

Baselines: constant velocity (``cv,1`` / ``cv,2``) and QTC persistence (``persist,1`` /
``persist,2``).
"""

from __future__ import annotations

from dataclasses import dataclass

#: The frameworks by name, as in the config (train.frameworks) and the CLI.
FRAMEWORKS: tuple[str, ...] = ("QTC-4", "QTC-6", "ts")
#: What the online predictor can run: the three frameworks (F^ts first) and the two baselines.
PREDICTORS: tuple[str, ...] = ("ts", "QTC-4", "QTC-6", "cv", "persist")
RESULT_NAMES: tuple[str, ...] = (
    "QTC-4",
    "QTC-6",
    "ts,1",
    "ts,2",
    "cv,1",
    "cv,2",
    "persist,1",
    "persist,2",
)
#: QTC variant ("c1"/"c2") scored by each result name.
#: Each model result and its baseline: the one it must beat to be worth its training, and
#: (for masi's models, untrained) the one it starts as.
BASELINE_OF: dict[str, str] = {
    "ts,1": "cv,1",
    "ts,2": "cv,2",
    "QTC-4": "persist,1",
    "QTC-6": "persist,2",
}
RESULT_VARIANT: dict[str, str] = {
    "QTC-4": "c1",
    "QTC-6": "c2",
    "ts,1": "c1",
    "ts,2": "c2",
    "cv,1": "c1",
    "cv,2": "c2",
    "persist,1": "c1",
    "persist,2": "c2",
}


@dataclass(frozen=True)
class Framework:
    """A framework: its data key, QTC variant, loss and the paper's hyper-parameters."""

    name: str  # "QTC-4", "QTC-6", "ts"
    key: str  # ClusterDataset framework key: "qtc4", "qtc6", "ts"
    variant: str | None  # "c1", "c2" or None (coordinates)
    n_classes: int | None  # 82, 730 or None
    loss: str  # "cross_entropy" or "rmse"
    results: tuple[str, ...]  # result names it produces
    history: int  # paper's T_h (steps)
    batch_size: int  # paper's B
    epochs: int  # paper's epochs

    @property
    def categorical(self) -> bool:
        """True for the symbol-driven frameworks (QTC-4, QTC-6)."""
        return self.n_classes is not None


_SPECS = {
    "QTC-4": Framework("QTC-4", "qtc4", "c1", 82, "cross_entropy", ("QTC-4",), 10, 10, 120),
    "QTC-6": Framework("QTC-6", "qtc6", "c2", 730, "cross_entropy", ("QTC-6",), 10, 10, 120),
    "ts": Framework("ts", "ts", None, None, "rmse", ("ts,1", "ts,2"), 5, 5, 80),
}
_ALIASES = {
    "qtc4": "QTC-4",
    "qtc-4": "QTC-4",
    "f^qtc-4": "QTC-4",
    "qtc6": "QTC-6",
    "qtc-6": "QTC-6",
    "f^qtc-6": "QTC-6",
    "ts": "ts",
    "f^ts": "ts",
}
#: The frameworks by their ClusterDataset key ("qtc4", "qtc6", "ts").
BY_KEY: dict[str, Framework] = {f.key: f for f in _SPECS.values()}
#: The ClusterDataset keys, in the order of FRAMEWORKS.
KEYS: tuple[str, ...] = tuple(BY_KEY)


def get_framework(name: str) -> Framework:
    """The :class:`Framework` called ``name`` ("QTC-4"/"qtc4", "QTC-6"/"qtc6", "ts")."""
    if not isinstance(name, str) or name.lower() not in _ALIASES:
        raise ValueError(
            f"framework must be one of 'QTC-4', 'QTC-6', 'ts' (or 'qtc4', 'qtc6'); got {name!r}"
        )
    return _SPECS[_ALIASES[name.lower()]]


def predictor_name(name: str) -> str:
    """The online predictor called ``name`` as :data:`PREDICTORS` spells it: a framework by
    any of its names ("qtc4", "F^QTC-4", ...) or a baseline ("cv", "persist", any case)."""
    if isinstance(name, str) and name.lower() in ("cv", "persist"):
        return name.lower()
    try:
        return get_framework(name).name
    except ValueError:
        raise ValueError(
            "framework must be one of 'ts', 'QTC-4', 'QTC-6', 'cv', 'persist' (or 'qtc4', "
            f"'qtc6'); got {name!r}"
        ) from None


__all__ = [
    "BASELINE_OF",
    "BY_KEY",
    "FRAMEWORKS",
    "KEYS",
    "RESULT_NAMES",
    "RESULT_VARIANT",
    "Framework",
    "get_framework",
    "predictor_name",
]
