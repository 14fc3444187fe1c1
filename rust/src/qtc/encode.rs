//! Every step of every ordered pair, or of the listed pairs, as int8 symbols or u16
//! dictionary indices: the one entry [`encode()`], in parallel with rayon. QTC_BC is handed to
//! [`crate::bc`], which switches C1 states by distance.

use ndarray::{ArrayView2, ArrayView3};
use rayon::prelude::*;

use super::dictionary::{mirror_table, symbol_table};
use super::rows::{has_avx2, span_indices, step_block, Soa};
use super::symbols::settled;
use super::{check_tracks, Definition, QtcParams, Variant};
use crate::error::{shape_str, KernelError, KernelResult};

/// Calls `$f::<M, PAPER>` for the variant and definition of `$p` (QTC_BC never gets here).
macro_rules! dispatch {
    ($p:expr, $f:ident, $($arg:expr),*) => {
        match ($p.variant, $p.definition) {
            (Variant::B, Definition::Paper) => $f::<2, true>($($arg),*),
            (Variant::B, Definition::Qsrlib) => $f::<2, false>($($arg),*),
            (Variant::C1, Definition::Paper) => $f::<4, true>($($arg),*),
            (Variant::C1, Definition::Qsrlib) => $f::<4, false>($($arg),*),
            (Variant::C2, Definition::Paper) => $f::<6, true>($($arg),*),
            (Variant::C2, Definition::Qsrlib) => $f::<6, false>($($arg),*),
            // The public encoders hand BC to crate::bc before dispatching.
            (Variant::BC, _) => unreachable!("QTC_BC is encoded by crate::bc from C1 states"),
        }
    };
}

/// Which ordered pairs an encoding covers.
#[derive(Clone, Copy, Debug)]
pub enum Pairs<'a> {
    /// Every ordered pair (k, l): states laid out (T, N, N).
    All,
    /// The listed pairs (k, l) of agent columns (from [`pair_list`]): states laid out (T, P).
    Listed(&'a [(usize, usize)]),
}

/// What an encoding computes: the calculus and its thresholds, and which pairs. The output
/// kind is the [`Output`] buffer handed to [`encode()`].
#[derive(Clone, Copy, Debug)]
pub struct EncodeOptions<'a> {
    pub params: QtcParams,
    pub pairs: Pairs<'a>,
}

impl EncodeOptions<'_> {
    /// The output shape for tracks of `t_len` steps and `n` agents: (T, N, N) or (T, P), with
    /// a last axis of the m symbols when `symbols`.
    pub fn shape(&self, t_len: usize, n: usize, symbols: bool) -> Vec<usize> {
        let mut shape = match self.pairs {
            Pairs::All => vec![t_len, n, n],
            Pairs::Listed(list) => vec![t_len, list.len()],
        };
        if symbols {
            shape.push(self.params.variant.symbols());
        }
        shape
    }
}

/// The buffer an encoding fills, in C order of [`EncodeOptions::shape`]: m symbols per state
/// or one dictionary index. Step 0, the diagonal k == l and pairs with a missing point get the
/// impossible state.
pub enum Output<'o> {
    Symbols(&'o mut [i8]),
    Indices(&'o mut [u16]),
}

/// The (P, 2) agent columns `pairs` as (k, l) pairs, each checked against the `n` agents.
///
/// # Errors
/// [`KernelError::Shape`] unless the shape is (P, 2), [`KernelError::Value`] naming the first
/// entry that is not an agent column.
pub fn pair_list(pairs: ArrayView2<i64>, n: usize) -> KernelResult<Vec<(usize, usize)>> {
    if pairs.ncols() != 2 {
        return Err(KernelError::Shape(format!(
            "pairs must have shape (P, 2) of agent columns (k, l), got {}",
            shape_str(pairs.shape())
        )));
    }
    let column = |i: usize, j: usize| {
        let v = pairs[[i, j]];
        usize::try_from(v).ok().filter(|&c| c < n).ok_or_else(|| {
            KernelError::Value(format!(
                "pairs[{i}, {j}] = {v} is not an agent column: tracks has N = {n}"
            ))
        })
    };
    // reserved first: a broadcast view can list billions of pairs without holding them
    let mut list = Vec::new();
    list.try_reserve_exact(pairs.nrows()).map_err(|_| {
        KernelError::Size(format!(
            "pairs: cannot hold {} pairs in memory",
            pairs.nrows()
        ))
    })?;
    for i in 0..pairs.nrows() {
        list.push((column(i, 0)?, column(i, 1)?));
    }
    Ok(list)
}

/// Encode `tracks` (T, N, 2) as `opts` says into `out` (see [`Output`]).
///
/// # Errors
/// [`KernelError::Shape`] when tracks is not (T, N, 2) or `out` does not hold the
/// [`EncodeOptions::shape`]; [`KernelError::Value`] for a listed pair outside the N agents;
/// [`KernelError::Size`] when QTC_BC's scratch indices do not fit in memory.
pub fn encode(tracks: ArrayView3<f64>, opts: &EncodeOptions, out: Output) -> KernelResult<()> {
    let (t_len, n) = check_tracks(&tracks, "tracks")?;
    if let Pairs::Listed(list) = opts.pairs {
        if let Some(&(k, l)) = list.iter().find(|&&(k, l)| k >= n || l >= n) {
            return Err(KernelError::Value(format!(
                "pair ({k}, {l}) is not a pair of agent columns: tracks has N = {n}"
            )));
        }
    }
    let symbols = matches!(out, Output::Symbols(_));
    let shape = opts.shape(t_len, n, symbols);
    let want = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
    let got = match &out {
        Output::Symbols(cells) => cells.len(),
        Output::Indices(cells) => cells.len(),
    };
    if want != Some(got) {
        return Err(KernelError::Shape(format!(
            "the output holds {got} values, not the {} of shape {}",
            want.map_or("overflowing".to_string(), |w| w.to_string()),
            shape_str(&shape)
        )));
    }
    let p = &opts.params;
    if p.variant == Variant::BC {
        return crate::bc::encode(tracks, opts, out);
    }
    let soa = Soa::new(tracks);
    match (opts.pairs, out) {
        (Pairs::All, Output::Symbols(o)) => dispatch!(p, all_symbols, &soa, p, o),
        (Pairs::All, Output::Indices(o)) => dispatch!(p, all_indices, &soa, p, o),
        (Pairs::Listed(list), Output::Symbols(o)) => {
            dispatch!(p, pairs_symbols, &soa, list, p, o)
        }
        (Pairs::Listed(list), Output::Indices(o)) => {
            dispatch!(p, pairs_indices, &soa, list, p, o)
        }
    }
    Ok(())
}

/// Pair-steps handed to one rayon task, at least.
const PAIRS_PER_TASK: usize = 8192;

/// How an encoding stores a state: as its dictionary index or as its m symbols.
trait Store: Sync {
    type Cell: Copy + Send + Sync;
    /// Values per state.
    fn width(&self) -> usize;
    fn put(&self, cell: &mut [Self::Cell], index: u16);
    /// A step's output cells as an index block, when the cells are indices.
    fn as_block<'a>(&self, cells: &'a mut [Self::Cell]) -> Option<&'a mut [u16]>;
}

struct Indices;

impl Store for Indices {
    type Cell = u16;
    fn width(&self) -> usize {
        1
    }
    #[inline(always)]
    fn put(&self, cell: &mut [u16], index: u16) {
        cell[0] = index;
    }
    fn as_block<'a>(&self, cells: &'a mut [u16]) -> Option<&'a mut [u16]> {
        Some(cells)
    }
}

struct Symbols<'t, const M: usize> {
    table: &'t [[i8; 6]],
}

impl<const M: usize> Store for Symbols<'_, M> {
    type Cell = i8;
    fn width(&self) -> usize {
        M
    }
    #[inline(always)]
    fn put(&self, cell: &mut [i8], index: u16) {
        cell.copy_from_slice(&self.table[index as usize][..M]);
    }
    fn as_block<'a>(&self, _: &'a mut [i8]) -> Option<&'a mut [u16]> {
        None
    }
}

/// Fill `out`, T blocks of N x N states, with every ordered pair's state. With enough steps
/// to keep every thread busy, each task takes whole steps and computes each unordered pair
/// once (the (l, k) state is the mirror of (k, l)); otherwise each task takes (t, k) rows.
fn encode_into<const M: usize, const PAPER: bool, S: Store>(
    soa: &Soa,
    p: &QtcParams,
    out: &mut [S::Cell],
    store: &S,
) {
    let n = soa.n;
    let width = store.width();
    if n == 0 || out.is_empty() {
        return;
    }
    let t_len = out.len() / (n * n * width);
    let impossible = 3u16.pow(M as u32);
    let avx2 = has_avx2();
    if t_len > 4 * rayon::current_num_threads() {
        let mirror = mirror_table(p.variant);
        let scratch = || (vec![0u8; n], Vec::<u16>::new());
        out.par_chunks_mut(n * n * width)
            .enumerate()
            .with_min_len((PAIRS_PER_TASK / (n * n)).max(1))
            .for_each_init(scratch, |(flags, block), (t, cells)| {
                if t == 0 {
                    cells
                        .chunks_exact_mut(width)
                        .for_each(|c| store.put(c, impossible));
                    return;
                }
                let s = soa.step(t);
                if let Some(direct) = store.as_block(cells) {
                    step_block::<M, PAPER>(&s, n, p, avx2, &mirror, flags, direct);
                    return;
                }
                block.resize(n * n, 0);
                step_block::<M, PAPER>(&s, n, p, avx2, &mirror, flags, block);
                for (c, &i) in cells.chunks_exact_mut(width).zip(block.iter()) {
                    store.put(c, i);
                }
            });
    } else {
        let scratch = || (vec![0u16; n], vec![0u8; n]);
        out.par_chunks_mut(n * width)
            .enumerate()
            .with_min_len((PAIRS_PER_TASK / n).max(1))
            .for_each_init(scratch, |(idx, flags), (r, cells)| {
                let (t, k) = (r / n, r % n);
                if t == 0 {
                    cells
                        .chunks_exact_mut(width)
                        .for_each(|c| store.put(c, impossible));
                    return;
                }
                span_indices::<M, PAPER>(&soa.step(t), k, 0, n, p, avx2, idx, flags);
                for (c, &i) in cells.chunks_exact_mut(width).zip(idx.iter()) {
                    store.put(c, i);
                }
            });
    }
}

fn all_symbols<const M: usize, const PAPER: bool>(soa: &Soa, p: &QtcParams, out: &mut [i8]) {
    let table = symbol_table(p.variant);
    encode_into::<M, PAPER, _>(soa, p, out, &Symbols::<M> { table: &table });
}

fn all_indices<const M: usize, const PAPER: bool>(soa: &Soa, p: &QtcParams, out: &mut [u16]) {
    encode_into::<M, PAPER, _>(soa, p, out, &Indices);
}

fn pairs_into<const M: usize, const PAPER: bool, S: Store>(
    soa: &Soa,
    pairs: &[(usize, usize)],
    p: &QtcParams,
    out: &mut [S::Cell],
    store: &S,
) {
    let impossible = 3u16.pow(M as u32);
    let n = soa.n;
    let width = store.width();
    if pairs.is_empty() {
        return;
    }
    out.par_chunks_mut(pairs.len() * width)
        .enumerate()
        .with_min_len((PAIRS_PER_TASK / pairs.len()).max(1))
        .for_each(|(t, cells)| {
            for (cell, &(k, l)) in cells.chunks_exact_mut(width).zip(pairs) {
                let idx = if t == 0 || k == l || soa.missing[t * n + k] || soa.missing[t * n + l] {
                    impossible
                } else {
                    settled::<M, PAPER>(&soa.motion(t, k), &soa.motion(t, l), p)
                };
                store.put(cell, idx);
            }
        });
}

fn pairs_indices<const M: usize, const PAPER: bool>(
    soa: &Soa,
    pairs: &[(usize, usize)],
    p: &QtcParams,
    out: &mut [u16],
) {
    pairs_into::<M, PAPER, _>(soa, pairs, p, out, &Indices);
}

fn pairs_symbols<const M: usize, const PAPER: bool>(
    soa: &Soa,
    pairs: &[(usize, usize)],
    p: &QtcParams,
    out: &mut [i8],
) {
    let table = symbol_table(p.variant);
    pairs_into::<M, PAPER, _>(soa, pairs, p, out, &Symbols::<M> { table: &table });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qtc::testing::{
        all_params, encode_all, encode_all_indices, encode_pairs, encode_pairs_indices,
        pair_state_at, params, scene,
    };
    use crate::qtc::{state_index, IMPOSSIBLE};
    use ndarray::{array, Array2, Array3, ArrayView1};

    #[test]
    fn encode_all_marks_first_step_and_diagonal() {
        let tracks: Array3<f64> = array![[[0.0, 0.0], [5.0, 0.0]], [[1.0, 0.0], [4.0, 0.0]]];
        let p = params(Variant::C1, Definition::Paper);
        let out = encode_all(tracks.view(), &p);
        assert_eq!(out.dim(), (2, 2, 2, 4));
        assert!(out
            .slice(ndarray::s![0, .., .., ..])
            .iter()
            .all(|&q| q == IMPOSSIBLE));
        assert!(out
            .slice(ndarray::s![1, 0, 0, ..])
            .iter()
            .all(|&q| q == IMPOSSIBLE));
        assert_eq!(
            out.slice(ndarray::s![1, 0, 1, ..]).to_vec(),
            vec![-1, -1, 0, 0]
        );
        let idx = encode_all_indices(tracks.view(), &p);
        // (-, -, 0, 0) -> 0*27 + 0*9 + 1*3 + 1
        assert_eq!(idx[[1, 0, 1]], 4);
        assert_eq!(idx[[0, 0, 1]], 81);
    }

    #[test]
    fn all_pairs_kernel_equals_scalar_pair_state() {
        // Long scenes take the step-parallel (mirrored) path, short ones the row path; both
        // must equal pair_state, the plain scalar definition, everywhere.
        for (t_len, n) in [(40, 7), (3, 9), (2, 1), (1, 3)] {
            let tracks = scene(t_len, n, 42 + t_len as u64);
            for p in all_params() {
                let m = p.variant.symbols();
                let out = encode_all(tracks.view(), &p);
                let idx = encode_all_indices(tracks.view(), &p);
                let mut want = vec![0i8; m];
                for t in 0..t_len {
                    for k in 0..n {
                        for l in 0..n {
                            if t == 0 || k == l {
                                want.fill(IMPOSSIBLE);
                            } else {
                                pair_state_at(tracks.view(), t, k, l, &p, &mut want);
                            }
                            let got = out.slice(ndarray::s![t, k, l, ..]).to_vec();
                            assert_eq!(got, want, "{p:?} t={t} k={k} l={l}");
                            let lane = ArrayView1::from(&want[..]);
                            assert_eq!(Some(idx[[t, k, l]]), state_index(lane));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn pairs_kernel_equals_all_pairs() {
        let tracks = scene(30, 5, 7);
        let pairs = Array2::from_shape_fn((25, 2), |(i, j)| if j == 0 { i / 5 } else { i % 5 });
        for p in all_params() {
            let all = encode_all(tracks.view(), &p);
            let sub = encode_pairs(tracks.view(), pairs.view(), &p);
            let idx = encode_pairs_indices(tracks.view(), pairs.view(), &p);
            for t in 0..30 {
                for i in 0..25 {
                    let (k, l) = (pairs[[i, 0]], pairs[[i, 1]]);
                    assert_eq!(
                        sub.slice(ndarray::s![t, i, ..]),
                        all.slice(ndarray::s![t, k, l, ..])
                    );
                    assert_eq!(
                        Some(idx[[t, i]]),
                        state_index(sub.slice(ndarray::s![t, i, ..]))
                    );
                }
            }
        }
    }

    #[test]
    fn bad_pairs_and_output_lengths_are_errors_not_panics() {
        let tracks = scene(3, 2, 1);
        let p = params(Variant::C1, Definition::Paper);
        let bad = array![[0i64, 2]];
        assert!(matches!(
            pair_list(bad.view(), 2),
            Err(KernelError::Value(_))
        ));
        let wide = Array2::<i64>::zeros((1, 3));
        assert!(matches!(
            pair_list(wide.view(), 2),
            Err(KernelError::Shape(_))
        ));
        let listed = [(0, 5)];
        let opts = EncodeOptions {
            params: p,
            pairs: Pairs::Listed(&listed),
        };
        let r = encode(tracks.view(), &opts, Output::Indices(&mut [0u16; 3]));
        assert!(matches!(r, Err(KernelError::Value(_))));
        let opts = EncodeOptions {
            params: p,
            pairs: Pairs::All,
        };
        let r = encode(tracks.view(), &opts, Output::Indices(&mut [0u16; 5]));
        assert!(matches!(r, Err(KernelError::Shape(_))));
        let flat = Array3::<f64>::zeros((3, 2, 3));
        let r = encode(flat.view(), &opts, Output::Indices(&mut [0u16; 12]));
        assert!(matches!(r, Err(KernelError::Shape(_))));
    }
}
