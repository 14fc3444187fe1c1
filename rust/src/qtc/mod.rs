//! QTC_C double-cross relations (QTC_B, QTC_C1, QTC_C2, and QTC_BC through [`crate::bc`])
//! between pairs of 2-D tracks.
//!
//! Every kernel works on ndarray views of shape (T, N, 2) and knows nothing of Python.
//! Geometry follows the definitions in the README ("QTC definitions"); norms use
//! `sqrt(x*x + y*y)` and angles `atan2` so that the pure-Python reference (which uses the
//! same libm calls) agrees bit for bit.
//!
//! By what it computes:
//! - [`symbols`]: one pair's state for one motion (the scalar definition, and the branch-free
//!   digit arithmetic the fast paths share);
//! - [`dictionary`]: state index <-> symbols, whole arrays of them, the mirror of a state;
//! - [`distance`]: the conceptual distance d_QTC, element-wise over index arrays;
//! - `rows`: the vectorised hot loop, one step's row of pairs and N x N block;
//! - [`encode`]: every step of every (or of the listed) pairs, in parallel, as symbols or
//!   indices: the one entry [`encode()`] with its [`EncodeOptions`].

use crate::error::{shape_str, unknown_choice, KernelError, KernelResult};

pub mod dictionary;
pub mod distance;
pub mod encode;
mod rows;
pub mod symbols;
#[cfg(test)]
pub(crate) mod testing;

pub use dictionary::{index_to_symbols, indices_of, state_index, symbols_of};
pub use distance::{conceptual_distance, index_distance};
pub use encode::{encode, pair_list, EncodeOptions, Output, Pairs};
pub(crate) use symbols::is_present;
pub use symbols::pair_state;

/// Symbol value of the "impossible" state (the paper's choice: a value outside {-1, 0, +1}).
pub const IMPOSSIBLE: i8 = 10;

/// Which QTC calculus: the first 2, 4 or 6 symbols, or QTC_BC (see [`crate::bc`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    B,
    C1,
    C2,
    /// C1 states within `distance_threshold`, their B part beyond (QSRlib's `qtcbcs`).
    BC,
}

impl Variant {
    /// Number of symbols m.
    pub fn symbols(self) -> usize {
        match self {
            Variant::B => 2,
            Variant::C1 | Variant::BC => 4,
            Variant::C2 => 6,
        }
    }

    /// Number of real states, 3^m (9 + 81 for BC); the impossible state has this index.
    pub fn real_states(self) -> u16 {
        match self {
            Variant::BC => crate::bc::IMPOSSIBLE_INDEX,
            _ => 3u16.pow(self.symbols() as u32),
        }
    }

    /// Dictionary size: 3^m real states plus the impossible one.
    pub fn dictionary_size(self) -> u16 {
        self.real_states() + 1
    }

    /// The name the Python API uses: "b", "c1", "c2" or "bc".
    pub fn name(self) -> &'static str {
        match self {
            Variant::B => "b",
            Variant::C1 => "c1",
            Variant::C2 => "c2",
            Variant::BC => "bc",
        }
    }

    /// The variant named `name` among `among`, or a [`KernelError::Value`] listing their names
    /// (the message of the Python wrappers' check).
    pub fn parse(name: &str, among: &[Variant]) -> KernelResult<Variant> {
        among
            .iter()
            .copied()
            .find(|v| v.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = among.iter().map(|v| v.name()).collect();
                unknown_choice("variant", &names, name)
            })
    }

    /// The variant of m = 2, 4 or 6 symbols per state (QTC_BC states are 4 wide too, so it
    /// is never inferred).
    pub fn from_symbols(m: usize) -> Option<Variant> {
        match m {
            2 => Some(Variant::B),
            4 => Some(Variant::C1),
            6 => Some(Variant::C2),
            _ => None,
        }
    }
}

/// How q1/q2 (towards/away) are measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Definition {
    /// The seed paper: compare d(k0, l1) with d(k1, l1).
    Paper,
    /// STRANDS QSRlib `qtccs`: project v_k on the line k0 -> l0 drawn at t-1.
    Qsrlib,
}

impl Definition {
    /// "paper" or "qsrlib", or a [`KernelError::Value`] naming them.
    pub fn parse(name: &str) -> KernelResult<Definition> {
        match name {
            "paper" => Ok(Definition::Paper),
            "qsrlib" => Ok(Definition::Qsrlib),
            other => Err(unknown_choice("definition", &["paper", "qsrlib"], other)),
        }
    }
}

/// Parameters of one encoding.
#[derive(Clone, Copy, Debug)]
pub struct QtcParams {
    pub variant: Variant,
    pub definition: Definition,
    /// Distances / displacements within this many metres count as 0.
    pub threshold: f64,
    /// Angle differences (radians) within this count as 0 in q6.
    pub angle_threshold: f64,
    /// QTC_BC only: pairs farther apart than this at t get their QTC_B state.
    pub distance_threshold: f64,
}

/// The (T, N) of tracks (T, N, 2), or a [`KernelError::Shape`] naming `name` when the last
/// axis is not the 2 coordinates (the kernels index x and y of every point).
pub fn check_tracks(tracks: &ndarray::ArrayView3<f64>, name: &str) -> KernelResult<(usize, usize)> {
    let (t_len, n, xy) = tracks.dim();
    if xy != 2 {
        return Err(KernelError::Shape(format!(
            "{name} must have shape (T, N, 2) (steps, agents, xy), got {}",
            shape_str(tracks.shape())
        )));
    }
    Ok((t_len, n))
}
