# Type stubs of the compiled extension. The public, documented API is in the .py modules.
import numpy as np
import numpy.typing as npt

IMPOSSIBLE: int
NO_SYMBOL: int

# --- errors (raised by the kernels' one error adapter and by the Python checks) -------------
class ShapeError(ValueError):
    """An array argument of the wrong shape, or arrays whose shapes do not fit together."""

class DTypeError(TypeError):
    """An array argument of the wrong dtype: not real numbers, not integers, not bools."""

# --- qtc -----------------------------------------------------------------------------------
def encode(
    tracks: npt.NDArray[np.float64],
    pairs: npt.NDArray[np.int64] | None,
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
    distance_threshold: float,
    indices: bool,
) -> npt.NDArray[np.int8] | npt.NDArray[np.uint16]: ...
def qtc_index(
    symbols: npt.NDArray[np.int8], variant: str | None = None
) -> npt.NDArray[np.uint16]: ...
def qtc_symbols(indices: npt.NDArray[np.int64], variant: str) -> npt.NDArray[np.int8]: ...
def conceptual_distance(
    a: npt.NDArray[np.uint16], b: npt.NDArray[np.uint16], variant: str, masked: bool
) -> npt.NDArray[np.uint16]: ...

# --- chains ----------------------------------------------------------------------
def qtc_chains(
    indices: npt.NDArray[np.uint16], variant: str, validate: bool, collapse: bool
) -> tuple[
    npt.NDArray[np.uint16], npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]
]: ...
def legal_transitions(variant: str) -> npt.NDArray[np.bool_]: ...

# --- transform -------------------------------------------------------------------------------
def to_world(
    points: npt.NDArray[np.float64], poses: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def to_local(
    points: npt.NDArray[np.float64], poses: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def yaw_from_quaternion(quaternions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

# --- cluster ---------------------------------------------------------------------------------
def build_samples(
    tracks: npt.NDArray[np.float64],
    is_static: npt.NDArray[np.bool_],
    radius: float,
    history: int,
    future: int,
    stride: int,
    max_members: int | None,
    membership: str,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
def frame_samples(
    tracks: npt.NDArray[np.float64],
    can_be_ego: npt.NDArray[np.bool_],
    radius: float,
    history: int,
    max_members: int | None,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...

class SampleIndex:
    def __new__(
        cls,
        tracks: npt.NDArray[np.float64],
        ego: npt.NDArray[np.int64],
        start: npt.NDArray[np.int64],
        members: npt.NDArray[np.int64],
        history: int,
        future: int,
        radius: float,
    ) -> SampleIndex: ...
    @property
    def tracks(self) -> npt.NDArray[np.float64]: ...
    @property
    def ego(self) -> npt.NDArray[np.int64]: ...
    @property
    def start(self) -> npt.NDArray[np.int64]: ...
    @property
    def members(self) -> npt.NDArray[np.int64]: ...
    @property
    def history(self) -> int: ...
    @property
    def future(self) -> int: ...
    @property
    def radius(self) -> float: ...
    @property
    def n_members(self) -> int: ...
    def __len__(self) -> int: ...
    def coord_windows(self, rows: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]: ...
    def qtc_windows(
        self,
        rows: npt.NDArray[np.int64],
        variant: str,
        definition: str,
        threshold: float,
        angle_threshold: float,
    ) -> npt.NDArray[np.uint16]: ...

def qtc_from_coords(
    coords: npt.NDArray[np.float64],
    radius: float,
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
) -> npt.NDArray[np.uint16]: ...
def velocity_states(
    windows: npt.NDArray[np.float64],
    history: int,
    future: int,
    radius: float,
    variant: str,
    definition: str,
    threshold: float,
    angle_threshold: float,
) -> npt.NDArray[np.uint16]: ...
def strangers_own_tracks(
    coords: npt.NDArray[np.float64],
    x: npt.NDArray[np.float32],
    x_mask: npt.NDArray[np.bool_],
    anchor: npt.NDArray[np.float32],
    part: npt.NDArray[np.int64],
    ego: npt.NDArray[np.int64],
    start: npt.NDArray[np.int64],
    members: npt.NDArray[np.int64],
    near_m: float,
) -> npt.NDArray[np.float64]: ...

# --- darnn (masi_model.model.fast is the documented entry point) ---------------------------
def thread_count() -> int: ...
def instruction_set() -> str: ...
def limit_instruction_set(widest: str) -> str: ...
def decode_factored(
    scores: npt.NDArray[np.float32], rule: str
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float32]]: ...

class DarnnKernel:
    """A trained DA-RNN's prediction path, built from ``masi_model.model.fast.export_weights``."""

    def __new__(
        cls,
        weights: dict[str, npt.NDArray[np.float32]],
        history: int,
        n_series: int,
        feedback: str,
        residual: str = "none",
        motion: bool = False,
        heading: bool = False,
        embedding: npt.NDArray[np.float32] | None = None,
    ) -> DarnnKernel: ...
    def forward(
        self,
        feats: npt.NDArray[np.float32],
        future: int,
        skip: npt.NDArray[np.float32] | None = None,
        start: npt.NDArray[np.float32] | None = None,
        velocity: npt.NDArray[np.float32] | None = None,
        skip_rows: list[tuple[npt.NDArray[np.float32], npt.NDArray[np.int64]]] | None = None,
    ) -> npt.NDArray[np.float32]: ...
    def forward_decoded(
        self,
        feats: npt.NDArray[np.float32],
        future: int,
        rule: str,
        skip: npt.NDArray[np.float32] | None = None,
        skip_rows: list[tuple[npt.NDArray[np.float32], npt.NDArray[np.int64]]] | None = None,
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int64], npt.NDArray[np.float32]]: ...
    def forward_coords(
        self, x: npt.NDArray[np.float32], mask: npt.NDArray[np.bool_], future: int
    ) -> npt.NDArray[np.float32]: ...
