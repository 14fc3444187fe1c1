//! QTC_BC, STRANDS QSRlib's `qtcbcs`: the QTC_C1 state of a pair while the two agents are
//! within `distance_threshold` of each other at step t, only its QTC_B part (q1, q2) while
//! they are farther apart.
//!
//! Dictionary (91 entries, in QSRlib's order of `_all_possible_relations`): the 9 B states
//! first (index 3 (q1 + 1) + (q2 + 1)), then the 81 C states (9 + their C1 index), then the
//! impossible state (90). As symbols a BC state is 4 wide; a B state has q3 = q4 =
//! [`NO_SYMBOL`].

use ndarray::{ArrayView1, ArrayView3};
use rayon::prelude::*;

use crate::error::{filled, KernelResult};
use crate::qtc::{self, EncodeOptions, Output, Pairs, QtcParams, Variant, IMPOSSIBLE};

/// q3 and q4 of a BC state in B mode (the agents are far apart): no side symbols. A value
/// outside {-1, 0, +1} and distinct from [`IMPOSSIBLE`].
pub const NO_SYMBOL: i8 = 9;
/// Index of the impossible BC state (the last of 91).
pub const IMPOSSIBLE_INDEX: u16 = B_STATES + C1_STATES;

const B_STATES: u16 = 9;
const C1_STATES: u16 = 81;

/// The BC index of a pair whose C1 index is `c1` (81 = impossible), far apart or not.
#[inline(always)]
pub fn from_c1(c1: u16, far: bool) -> u16 {
    if c1 >= C1_STATES {
        IMPOSSIBLE_INDEX
    } else if far {
        // c1 = 27 d1 + 9 d2 + 3 d3 + d4 with digits d = q + 1: the B index is 3 d1 + d2.
        c1 / 9
    } else {
        B_STATES + c1
    }
}

/// Whether k and l (positions at t) are farther apart than `distance_threshold`, the
/// distance computed as QSRlib does: sqrt((x_k - x_l)^2 + (y_k - y_l)^2).
#[inline(always)]
pub fn is_far(k: [f64; 2], l: [f64; 2], distance_threshold: f64) -> bool {
    let (dx, dy) = (k[0] - l[0], k[1] - l[1]);
    (dx * dx + dy * dy).sqrt() > distance_threshold
}

/// Symbols (4) of a BC index, or `None` outside 0..=90.
pub fn index_to_symbols(index: i64, out: &mut [i8]) -> Option<()> {
    let (b, c) = (i64::from(B_STATES), i64::from(C1_STATES));
    if (0..b).contains(&index) {
        out[0] = (index / 3) as i8 - 1;
        out[1] = (index % 3) as i8 - 1;
        out[2..].fill(NO_SYMBOL);
        Some(())
    } else if (b..=b + c).contains(&index) {
        // C states and the impossible one keep their C1 layout.
        qtc::index_to_symbols(index - b, Variant::C1, out)
    } else {
        None
    }
}

/// BC index of 4 symbols (inverse of [`index_to_symbols`]), or `None` if they are no state.
pub fn state_index(symbols: ArrayView1<i8>) -> Option<u16> {
    if symbols.len() != 4 {
        return None;
    }
    let (q3, q4) = (symbols[2], symbols[3]);
    if q3 == NO_SYMBOL && q4 == NO_SYMBOL {
        let (q1, q2) = (symbols[0], symbols[1]);
        if !((-1..=1).contains(&q1) && (-1..=1).contains(&q2)) {
            return None;
        }
        return Some(3 * (q1 + 1) as u16 + (q2 + 1) as u16);
    }
    qtc::state_index(symbols).map(|c1| from_c1(c1, false))
}

/// Positions at every step as flat (T * N) x and y arrays.
fn positions(tracks: ArrayView3<f64>) -> (Vec<f64>, Vec<f64>) {
    let x = tracks
        .index_axis(ndarray::Axis(2), 0)
        .iter()
        .copied()
        .collect();
    let y = tracks
        .index_axis(ndarray::Axis(2), 1)
        .iter()
        .copied()
        .collect();
    (x, y)
}

/// Pair-steps handed to one rayon task, at least.
const CELLS_PER_TASK: usize = 16_384;

/// [`qtc::encode()`] for QTC_BC (`opts` checked there against `tracks` and `out`): the C1
/// indices, switched by distance, then (for symbols) their symbols.
///
/// # Errors
/// [`KernelError::Size`] when the scratch indices of a symbol output do not fit in memory.
pub(crate) fn encode(
    tracks: ArrayView3<f64>,
    opts: &EncodeOptions,
    out: Output,
) -> KernelResult<()> {
    let c1 = EncodeOptions {
        params: QtcParams {
            variant: Variant::C1,
            ..opts.params
        },
        pairs: opts.pairs,
    };
    let dt = opts.params.distance_threshold;
    match out {
        Output::Indices(idx) => {
            qtc::encode(tracks, &c1, Output::Indices(idx))?;
            switch_by_distance(tracks, opts.pairs, dt, idx);
        }
        Output::Symbols(sym) => {
            let mut idx = filled(Some(sym.len() / 4), 0u16, "QTC_BC indices")?;
            qtc::encode(tracks, &c1, Output::Indices(&mut idx))?;
            switch_by_distance(tracks, opts.pairs, dt, &mut idx);
            symbols_into(&idx, sym);
        }
    }
    Ok(())
}

/// C1 indices `out` of `pairs` to BC: the B part where the pair is farther apart than `dt`.
fn switch_by_distance(tracks: ArrayView3<f64>, pairs: Pairs, dt: f64, out: &mut [u16]) {
    let n = tracks.dim().1;
    let width = match pairs {
        Pairs::All => n,
        Pairs::Listed(list) => list.len(),
    };
    if width == 0 {
        return;
    }
    let (x, y) = positions(tracks);
    let chunks = out
        .par_chunks_mut(width)
        .enumerate()
        .with_min_len((CELLS_PER_TASK / width).max(1));
    match pairs {
        // row = t * N + k; cells[l] is the pair (k, l) at step t.
        Pairs::All => chunks.for_each(|(row, cells)| {
            let t = row / n;
            let (xs, ys) = (&x[t * n..(t + 1) * n], &y[t * n..(t + 1) * n]);
            let pk = [x[row], y[row]];
            for ((c, &xl), &yl) in cells.iter_mut().zip(xs).zip(ys) {
                *c = from_c1(*c, is_far(pk, [xl, yl], dt));
            }
        }),
        Pairs::Listed(list) => chunks.for_each(|(t, cells)| {
            for (c, &(k, l)) in cells.iter_mut().zip(list) {
                let (a, b) = (t * n + k, t * n + l);
                *c = from_c1(*c, is_far([x[a], y[a]], [x[b], y[b]], dt));
            }
        }),
    }
}

/// Symbols of BC indices (each at most [`IMPOSSIBLE_INDEX`]) into `out` (4 per index).
pub fn symbols_into(indices: &[u16], out: &mut [i8]) {
    let table: Vec<[i8; 4]> = (0..=IMPOSSIBLE_INDEX)
        .map(|i| {
            let mut q = [IMPOSSIBLE; 4];
            // Every index up to IMPOSSIBLE_INDEX is in the dictionary.
            let _ = index_to_symbols(i64::from(i), &mut q);
            q
        })
        .collect();
    out.par_chunks_mut(4 * 4096)
        .zip(indices.par_chunks(4096))
        .for_each(|(dst, src)| {
            for (cell, &i) in dst.chunks_exact_mut(4).zip(src) {
                cell.copy_from_slice(&table[i as usize]);
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qtc::testing::{
        encode_all, encode_all_indices, encode_pairs_indices, pair_state_at,
    };
    use crate::qtc::Definition;
    use ndarray::{array, Array2, Array3};

    fn params(distance_threshold: f64) -> QtcParams {
        QtcParams {
            variant: Variant::BC,
            definition: Definition::Qsrlib,
            threshold: 0.0,
            angle_threshold: 0.0,
            distance_threshold,
        }
    }

    #[test]
    fn dictionary_round_trips_in_qsrlib_order() {
        let mut q = [0i8; 4];
        index_to_symbols(0, &mut q).unwrap();
        assert_eq!(q, [-1, -1, NO_SYMBOL, NO_SYMBOL]);
        index_to_symbols(8, &mut q).unwrap();
        assert_eq!(q, [1, 1, NO_SYMBOL, NO_SYMBOL]);
        index_to_symbols(9, &mut q).unwrap();
        assert_eq!(q, [-1, -1, -1, -1]);
        index_to_symbols(89, &mut q).unwrap();
        assert_eq!(q, [1, 1, 1, 1]);
        index_to_symbols(90, &mut q).unwrap();
        assert_eq!(q, [IMPOSSIBLE; 4]);
        assert!(index_to_symbols(91, &mut q).is_none());
        assert!(index_to_symbols(-1, &mut q).is_none());
        for i in 0..=IMPOSSIBLE_INDEX {
            index_to_symbols(i64::from(i), &mut q).unwrap();
            assert_eq!(state_index(ArrayView1::from(&q)), Some(i));
        }
        // Half a B state, or a side symbol outside -1..=1, is no state.
        assert_eq!(state_index(ArrayView1::from(&[0, 0, NO_SYMBOL, 0])), None);
        assert_eq!(
            state_index(ArrayView1::from(&[2, 0, NO_SYMBOL, NO_SYMBOL])),
            None
        );
    }

    #[test]
    fn b_index_is_the_b_part_of_the_c1_index() {
        let mut c = [0i8; 4];
        let mut b = [0i8; 4];
        for c1 in 0..81u16 {
            qtc::index_to_symbols(i64::from(c1), Variant::C1, &mut c).unwrap();
            index_to_symbols(i64::from(from_c1(c1, true)), &mut b).unwrap();
            assert_eq!(b[..2], c[..2]);
            index_to_symbols(i64::from(from_c1(c1, false)), &mut b).unwrap();
            assert_eq!(b, c);
        }
        assert_eq!(from_c1(81, true), IMPOSSIBLE_INDEX);
        assert_eq!(from_c1(81, false), IMPOSSIBLE_INDEX);
    }

    #[test]
    fn switches_at_the_distance_threshold() {
        // Two agents approach along x: 3 m apart at t = 1, 1 m at t = 2 (threshold 1.5).
        let tracks: Array3<f64> = array![
            [[0.0, 0.0], [4.0, 0.0]],
            [[0.5, 0.0], [3.5, 0.0]],
            [[1.5, 0.0], [2.5, 0.0]]
        ];
        let p = params(1.5);
        let idx = encode_all_indices(tracks.view(), &p)
            .into_raw_vec_and_offset()
            .0;
        let mut q = [0i8; 4];
        index_to_symbols(i64::from(idx[4 + 1]), &mut q).unwrap();
        assert_eq!(q, [-1, -1, NO_SYMBOL, NO_SYMBOL]);
        index_to_symbols(i64::from(idx[8 + 1]), &mut q).unwrap();
        assert_eq!(q, [-1, -1, 0, 0]);
        assert!(idx[..4].iter().all(|&i| i == IMPOSSIBLE_INDEX));
        assert_eq!(idx[4], IMPOSSIBLE_INDEX); // the diagonal
                                              // A distance equal to the threshold is within it (C), as `dist > threshold` in QSRlib.
        let exact = encode_all_indices(tracks.view(), &params(1.0))
            .into_raw_vec_and_offset()
            .0;
        assert!(exact[8 + 1] >= 9);
        // The pair kernel, the symbols and the scalar pair_state agree.
        let pairs: Array2<usize> = array![[0, 1], [1, 0], [1, 1]];
        let by_pairs = encode_pairs_indices(tracks.view(), pairs.view(), &p)
            .into_raw_vec_and_offset()
            .0;
        let sym = encode_all(tracks.view(), &p).into_raw_vec_and_offset().0;
        for t in 0..3 {
            for (j, &(k, l)) in [(0, 1), (1, 0), (1, 1)].iter().enumerate() {
                assert_eq!(by_pairs[t * 3 + j], idx[t * 4 + k * 2 + l]);
            }
            for t1 in 1..3 {
                for (k, l) in [(0usize, 1usize), (1, 0)] {
                    let mut s = [0i8; 4];
                    pair_state_at(tracks.view(), t1, k, l, &p, &mut s);
                    let cell = (t1 * 4 + k * 2 + l) * 4;
                    assert_eq!(s, sym[cell..cell + 4]);
                }
            }
        }
    }
}
