//! Test helpers of the QTC kernels: parameters, a deterministic generator, scenes with ties
//! and gaps, and owned-array forms of [`encode`](super::encode()).

use ndarray::{Array2, Array3, Array4, ArrayView2, ArrayView3};

use super::{encode, Definition, EncodeOptions, Output, Pairs, QtcParams, Variant};

pub fn params(variant: Variant, definition: Definition) -> QtcParams {
    QtcParams {
        variant,
        definition,
        threshold: 0.0,
        angle_threshold: 0.0,
        distance_threshold: 0.0,
    }
}

/// A small deterministic generator (no dev-dependencies): xorshift64*.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Tracks mixing integer grid points (ties, coincident points), random walks and NaN.
pub fn scene(t_len: usize, n: usize, seed: u64) -> Array3<f64> {
    let mut rng = Rng(seed);
    Array3::from_shape_fn((t_len, n, 2), |(t, i, _)| {
        let r = rng.next();
        if r < 0.03 {
            f64::NAN
        } else if (i + t) % 3 == 0 {
            (r * 6.0).floor() - 3.0
        } else {
            r * 10.0 - 5.0
        }
    })
}

pub fn all_params() -> Vec<QtcParams> {
    let mut out = Vec::new();
    for variant in [Variant::B, Variant::C1, Variant::C2] {
        for definition in [Definition::Paper, Definition::Qsrlib] {
            for (threshold, angle_threshold) in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.3)] {
                out.push(QtcParams {
                    variant,
                    definition,
                    threshold,
                    angle_threshold,
                    distance_threshold: 0.0,
                });
            }
        }
    }
    out
}

fn listed(pairs: ArrayView2<usize>) -> Vec<(usize, usize)> {
    pairs.outer_iter().map(|r| (r[0], r[1])).collect()
}

/// Symbols (T, N, N, m) of every ordered pair.
pub fn encode_all(tracks: ArrayView3<f64>, p: &QtcParams) -> Array4<i8> {
    let (t_len, n, _) = tracks.dim();
    let m = p.variant.symbols();
    let mut out = vec![0i8; t_len * n * n * m];
    let opts = EncodeOptions {
        params: *p,
        pairs: Pairs::All,
    };
    encode(tracks, &opts, Output::Symbols(&mut out)).unwrap();
    Array4::from_shape_vec((t_len, n, n, m), out).unwrap()
}

/// Indices (T, N, N) of every ordered pair.
pub fn encode_all_indices(tracks: ArrayView3<f64>, p: &QtcParams) -> Array3<u16> {
    let (t_len, n, _) = tracks.dim();
    let mut out = vec![0u16; t_len * n * n];
    let opts = EncodeOptions {
        params: *p,
        pairs: Pairs::All,
    };
    encode(tracks, &opts, Output::Indices(&mut out)).unwrap();
    Array3::from_shape_vec((t_len, n, n), out).unwrap()
}

/// Symbols (T, P, m) of the listed pairs.
pub fn encode_pairs(
    tracks: ArrayView3<f64>,
    pairs: ArrayView2<usize>,
    p: &QtcParams,
) -> Array3<i8> {
    let (t_len, n_pairs, m) = (tracks.dim().0, pairs.dim().0, p.variant.symbols());
    let list = listed(pairs);
    let mut out = vec![0i8; t_len * n_pairs * m];
    let opts = EncodeOptions {
        params: *p,
        pairs: Pairs::Listed(&list),
    };
    encode(tracks, &opts, Output::Symbols(&mut out)).unwrap();
    Array3::from_shape_vec((t_len, n_pairs, m), out).unwrap()
}

/// Indices (T, P) of the listed pairs.
pub fn encode_pairs_indices(
    tracks: ArrayView3<f64>,
    pairs: ArrayView2<usize>,
    p: &QtcParams,
) -> Array2<u16> {
    let list = listed(pairs);
    let mut out = vec![0u16; tracks.dim().0 * pairs.dim().0];
    let opts = EncodeOptions {
        params: *p,
        pairs: Pairs::Listed(&list),
    };
    encode(tracks, &opts, Output::Indices(&mut out)).unwrap();
    Array2::from_shape_vec((tracks.dim().0, pairs.dim().0), out).unwrap()
}

/// The state of pair (k, l) for the motion into step `t >= 1`, straight from `pair_state`.
pub fn pair_state_at(
    tracks: ArrayView3<f64>,
    t: usize,
    k: usize,
    l: usize,
    p: &QtcParams,
    out: &mut [i8],
) {
    let pt = |s: usize, a: usize| [tracks[[s, a, 0]], tracks[[s, a, 1]]];
    super::pair_state(pt(t - 1, k), pt(t, k), pt(t - 1, l), pt(t, l), p, out);
}
