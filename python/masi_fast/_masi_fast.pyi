# Type stubs of the compiled extension. The public, documented API is in the .py modules.
import numpy as np
import numpy.typing as npt

IMPOSSIBLE: int

# --- qtc -----------------------------------------------------------------------------------
def encode_all(
    tracks: npt.NDArray[np.float64],
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
) -> npt.NDArray[np.int8]: ...
def encode_all_indices(
    tracks: npt.NDArray[np.float64],
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
) -> npt.NDArray[np.uint16]: ...
def encode_pairs(
    tracks: npt.NDArray[np.float64],
    pairs: npt.NDArray[np.int64],
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
) -> npt.NDArray[np.int8]: ...
def encode_pairs_indices(
    tracks: npt.NDArray[np.float64],
    pairs: npt.NDArray[np.int64],
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
) -> npt.NDArray[np.uint16]: ...
def qtc_index(symbols: npt.NDArray[np.int8]) -> npt.NDArray[np.uint16]: ...
def qtc_symbols(indices: npt.NDArray[np.int64], variant: str) -> npt.NDArray[np.int8]: ...
def conceptual_distance(
    a: npt.NDArray[np.uint16], b: npt.NDArray[np.uint16], variant: str, masked: bool
) -> npt.NDArray[np.uint16]: ...

# --- transform (issue: scenes) -------------------------------------------------------------

# --- cluster (issue: clusters) -------------------------------------------------------------
