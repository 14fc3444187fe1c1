//! QTC state chains as STRANDS QSRlib returns them: per pair, the sequence of states after
//! *collapsing* (consecutive equal states merged into one) and *validation* (an intermediate
//! state inserted wherever a transition breaks QTC's conceptual neighbourhood), each chain
//! state keeping the first and last step it covers.
//!
//! The rule, on the symbols two consecutive states both have (q3, q4 of a QTC_BC state in B
//! mode are absent):
//! 1. no symbol changes between - and + in one transition;
//! 2. no two symbols i != j change so that, of the two, only q_i is nonzero before and only
//!    q_j after (e.g. `-000 -> 0-00` or `0+ -> +0`, QSRlib's CND list).
//!
//! QSRlib's intermediate state for an illegal a -> b is b with every symbol that jumps set to
//! 0 (rule 1), then, for the symbol pairs (i, j) in order, both set to 0 where a and the state
//! so far break rule 2. A test checks, for every dictionary, that this state exists exactly
//! for the illegal transitions and makes both of its own transitions legal.
//!
//! Transitions into or out of the impossible state are never checked: a chain gap is no QTC
//! transition. Chains leave out leading and trailing impossible steps (step 0, an agent not
//! yet or no longer present); inner ones stay as impossible states covering the gap.

use std::sync::OnceLock;

use ndarray::{s, Array2, ArrayView2};
use rayon::prelude::*;

use crate::bc::NO_SYMBOL;
use crate::error::{filled, KernelError, KernelResult};
use crate::qtc::{index_to_symbols, Variant, IMPOSSIBLE};

/// "No intermediate state": the transition is legal.
pub const LEGAL: u16 = u16::MAX;

/// Symbols of a dictionary index (the first `variant.symbols()` of 6).
fn symbols_of(variant: Variant, index: u16) -> [i8; 6] {
    let mut q = [0i8; 6];
    // Callers only pass indices of the dictionary.
    let _ = index_to_symbols(i64::from(index), variant, &mut q[..variant.symbols()]);
    q
}

#[inline]
fn defined(q: i8) -> bool {
    q != NO_SYMBOL
}

/// Whether the transition a -> b between two real states (equal lengths, symbols in
/// {-1, 0, +1} or [`NO_SYMBOL`]) follows the rule of the module documentation.
pub fn legal(a: &[i8], b: &[i8]) -> bool {
    let m = a.len();
    let both = |i: usize| defined(a[i]) && defined(b[i]);
    if (0..m).any(|i| both(i) && (a[i] - b[i]).abs() > 1) {
        return false;
    }
    for i in 0..m {
        for j in 0..m {
            if i != j && both(i) && both(j) && a[i] != 0 && a[j] == 0 && b[i] == 0 && b[j] != 0 {
                return false;
            }
        }
    }
    true
}

/// QSRlib's intermediate state for a -> b (see the module documentation); equal to `b` when
/// the transition is legal.
pub fn intermediate(a: &[i8], b: &[i8]) -> [i8; 6] {
    let m = a.len();
    let mut ins = [0i8; 6];
    ins[..m].copy_from_slice(b);
    for i in 0..m {
        if defined(a[i]) && defined(ins[i]) && (a[i] - ins[i]).abs() > 1 {
            ins[i] = 0;
        }
    }
    for i in 0..m {
        for j in i + 1..m {
            if !(defined(a[i]) && defined(a[j]) && defined(ins[i]) && defined(ins[j])) {
                continue;
            }
            let one_before = a[i].abs() + a[j].abs() == 1;
            let one_after = ins[i].abs() + ins[j].abs() == 1;
            if one_before && one_after && (a[i], a[j]) != (ins[i], ins[j]) {
                ins[i] = 0;
                ins[j] = 0;
            }
        }
    }
    ins
}

/// Per dictionary: the intermediate state of every transition, [`LEGAL`] where none is due.
pub struct Transitions {
    size: usize,
    /// The impossible state's index.
    pub impossible: u16,
    insert: Vec<u16>,
}

impl Transitions {
    fn build(variant: Variant) -> Transitions {
        let size = variant.dictionary_size() as usize;
        let impossible = variant.real_states();
        let m = variant.symbols();
        let states: Vec<[i8; 6]> = (0..size as u16).map(|i| symbols_of(variant, i)).collect();
        let index: std::collections::HashMap<[i8; 6], u16> = states
            .iter()
            .enumerate()
            .map(|(i, &q)| (q, i as u16))
            .collect();
        let mut insert = vec![LEGAL; size * size];
        for a in 0..impossible as usize {
            for b in 0..impossible as usize {
                let (qa, qb) = (&states[a][..m], &states[b][..m]);
                let ins = intermediate(qa, qb);
                if ins[..m] != *qb {
                    // Zeroing symbols of a state keeps it in the dictionary.
                    insert[a * size + b] = index[&ins];
                }
            }
        }
        Transitions {
            size,
            impossible,
            insert,
        }
    }

    /// The transitions of a dictionary, built once per process.
    pub fn of(variant: Variant) -> &'static Transitions {
        static TABLES: [OnceLock<Transitions>; 4] = [const { OnceLock::new() }; 4];
        let slot = match variant {
            Variant::B => 0,
            Variant::C1 => 1,
            Variant::C2 => 2,
            Variant::BC => 3,
        };
        TABLES[slot].get_or_init(|| Transitions::build(variant))
    }

    /// The intermediate state of a -> b, or [`LEGAL`]; a and b must be in the dictionary.
    #[inline(always)]
    pub fn insert(&self, a: u16, b: u16) -> u16 {
        self.insert[a as usize * self.size + b as usize]
    }
}

/// (S, S): whether each transition a (row) -> b (column) is legal (always, into or out of
/// impossible).
pub fn legal_matrix(variant: Variant) -> Array2<bool> {
    let size = variant.dictionary_size() as usize;
    let m = variant.symbols();
    let states: Vec<[i8; 6]> = (0..size as u16).map(|i| symbols_of(variant, i)).collect();
    Array2::from_shape_fn((size, size), |(a, b)| {
        let (qa, qb) = (&states[a], &states[b]);
        qa[0] == IMPOSSIBLE || qb[0] == IMPOSSIBLE || legal(&qa[..m], &qb[..m])
    })
}

/// Which post-processing a chain gets (QSRlib: `validate`, and `no_collapse = !collapse`).
#[derive(Clone, Copy, Debug)]
pub struct ChainOptions {
    pub validate: bool,
    pub collapse: bool,
}

/// One pair's chain: states with the first and last step each covers. An inserted
/// (validation) state covers no step: `last = first - 1`, `first` the step of the state after.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Chain {
    pub states: Vec<u16>,
    pub first: Vec<i64>,
    pub last: Vec<i64>,
}

/// Where a scan of a block of pairs puts chain entry `i` of its column `j`.
trait Sink {
    fn put(&mut self, j: usize, i: usize, state: u16, first: i64, last: i64);
    fn set_last(&mut self, j: usize, i: usize, last: i64);
}

/// The counting pass: entries go nowhere.
struct Count;

impl Sink for Count {
    #[inline(always)]
    fn put(&mut self, _: usize, _: usize, _: u16, _: i64, _: i64) {}
    #[inline(always)]
    fn set_last(&mut self, _: usize, _: usize, _: i64) {}
}

/// The filling pass: the block's part of the flat outputs, column j's chain at
/// `start[j]..start[j] + len[j]` (entries past its length are trailing impossible states).
struct Fill<'a> {
    states: &'a mut [u16],
    first: &'a mut [i64],
    last: &'a mut [i64],
    start: Vec<usize>,
    len: Vec<usize>,
}

impl Sink for Fill<'_> {
    #[inline(always)]
    fn put(&mut self, j: usize, i: usize, state: u16, first: i64, last: i64) {
        if i < self.len[j] {
            let at = self.start[j] + i;
            self.states[at] = state;
            self.first[at] = first;
            self.last[at] = last;
        }
    }
    #[inline(always)]
    fn set_last(&mut self, j: usize, i: usize, last: i64) {
        if i < self.len[j] {
            self.last[self.start[j] + i] = last;
        }
    }
}

/// Pairs (columns) read together, one contiguous run of each row at a time.
const BLOCK: usize = 1024;

/// An index outside the dictionary: position (t, p) and value.
type Outside = ((usize, usize), u16);

/// One pass over the columns `cols` of `indices`, the chain entries sent to `sink`; returns
/// each column's chain length. Collapsing, a step without change costs one comparison (with
/// a small array of last states): a run's last step is written when the next run starts.
fn scan<const VALIDATE: bool, const COLLAPSE: bool>(
    indices: ArrayView2<u16>,
    cols: std::ops::Range<usize>,
    tr: &Transitions,
    sink: &mut impl Sink,
) -> Result<Vec<usize>, Outside> {
    let top = tr.impossible;
    let width = cols.len();
    // Per column: the last state read (impossible before the chain starts), the entries so
    // far, and how many of them end with the last real state (trailing impossible ones go).
    let (mut prev, mut len, mut keep) = (vec![top; width], vec![0usize; width], vec![0; width]);
    let mut buf = Vec::with_capacity(width);
    for (t, row) in indices.slice(s![.., cols.clone()]).outer_iter().enumerate() {
        let row = match row.as_slice() {
            Some(contiguous) => contiguous,
            None => {
                buf.clear();
                buf.extend(row.iter().copied());
                &buf[..]
            }
        };
        let t = t as i64;
        let mut step = |j: usize, p: u16, s: u16| -> Result<(), Outside> {
            if s > top {
                return Err(((t as usize, cols.start + j), s));
            }
            let mut n = len[j];
            if n == 0 {
                if s == top {
                    return Ok(()); // not started: leading impossible steps are left out
                }
            } else {
                if COLLAPSE {
                    sink.set_last(j, n - 1, t - 1); // the run of `p` ended at t - 1
                }
                if VALIDATE {
                    let ins = tr.insert(p, s);
                    if ins != LEGAL {
                        sink.put(j, n, ins, t, t - 1);
                        n += 1;
                    }
                }
            }
            sink.put(j, n, s, t, t);
            n += 1;
            if s != top {
                keep[j] = n;
            }
            len[j] = n;
            Ok(())
        };
        if COLLAPSE {
            // Runs of 32 pairs: one (vectorised) comparison finds the few whose state changed.
            for (c, (r, p)) in row.chunks(32).zip(prev.chunks_mut(32)).enumerate() {
                let mut changed = 0u32;
                for (i, (a, b)) in r.iter().zip(p.iter()).enumerate() {
                    changed |= u32::from(a != b) << i;
                }
                while changed != 0 {
                    let i = changed.trailing_zeros() as usize;
                    changed &= changed - 1;
                    step(c * 32 + i, p[i], r[i])?;
                    p[i] = r[i];
                }
            }
        } else {
            for (j, (p, &s)) in prev.iter_mut().zip(row).enumerate() {
                step(j, *p, s)?;
                *p = s;
            }
        }
    }
    if COLLAPSE {
        // A chain that ends with a real state: its last run goes to the last step.
        let t_end = indices.dim().0 as i64 - 1;
        for j in 0..width {
            if keep[j] > 0 && keep[j] == len[j] {
                sink.set_last(j, keep[j] - 1, t_end);
            }
        }
    }
    Ok(keep)
}

/// `scan` for the options.
fn scan_with(
    opts: ChainOptions,
    indices: ArrayView2<u16>,
    cols: std::ops::Range<usize>,
    tr: &Transitions,
    sink: &mut impl Sink,
) -> Result<Vec<usize>, Outside> {
    match (opts.validate, opts.collapse) {
        (true, true) => scan::<true, true>(indices, cols, tr, sink),
        (true, false) => scan::<true, false>(indices, cols, tr, sink),
        (false, true) => scan::<false, true>(indices, cols, tr, sink),
        (false, false) => scan::<false, false>(indices, cols, tr, sink),
    }
}

/// Chain length of every column of `indices` (T, P), column p holding pair p's state at each
/// step.
///
/// # Errors
/// [`KernelError::Value`] naming the position (t, p) and value of an index outside
/// `variant`'s dictionary (of those found, the first in (t, p) order).
pub fn chain_lengths(
    indices: ArrayView2<u16>,
    variant: Variant,
    opts: ChainOptions,
) -> KernelResult<Vec<usize>> {
    let tr = Transitions::of(variant);
    let n_pairs = indices.dim().1;
    // Sized by the caller's array: allocated fallibly, and filled block by block in place, so
    // that a request too large for memory is an error, never an abort.
    let mut out = filled(Some(n_pairs), 0usize, "chain lengths")?;
    let bad = out
        .par_chunks_mut(BLOCK)
        .enumerate()
        .filter_map(|(b, chunk)| {
            let cols = b * BLOCK..b * BLOCK + chunk.len();
            match scan_with(opts, indices, cols, tr, &mut Count) {
                Ok(lengths) => {
                    chunk.copy_from_slice(&lengths);
                    None
                }
                Err(e) => Some(e),
            }
        })
        .min();
    match bad {
        Some(((t, p), v)) => Err(KernelError::Value(format!(
            "indices[{t}, {p}] = {v} is outside the {} dictionary (0..={})",
            variant.name(),
            variant.real_states()
        ))),
        None => Ok(out),
    }
}

/// Offsets (P + 1) of chains of these lengths laid end to end.
///
/// # Errors
/// [`KernelError::Size`] when the P + 1 offsets do not fit in memory.
pub fn offsets(lengths: &[usize]) -> KernelResult<Vec<i64>> {
    let mut out = filled(lengths.len().checked_add(1), 0i64, "chain offsets")?;
    let mut total = 0i64;
    for (o, &n) in out[1..].iter_mut().zip(lengths) {
        total += n as i64;
        *o = total;
    }
    Ok(out)
}

/// The chains of [`chain_lengths`] laid end to end into `states`, `first` and `last` (each
/// of length `offsets[P]`): the second pass, over the same `indices`, `variant` and `opts`.
pub fn chains_into(
    indices: ArrayView2<u16>,
    variant: Variant,
    opts: ChainOptions,
    offsets: &[i64],
    states: &mut [u16],
    first: &mut [i64],
    last: &mut [i64],
) {
    let tr = Transitions::of(variant);
    let n_pairs = indices.dim().1;
    // Each block's columns are consecutive pairs: its entries are one contiguous part.
    let mut parts = Vec::new();
    let (mut s, mut f, mut l) = (states, first, last);
    for b in 0..n_pairs.div_ceil(BLOCK) {
        let cols = b * BLOCK..((b + 1) * BLOCK).min(n_pairs);
        let (lo, hi) = (offsets[cols.start] as usize, offsets[cols.end] as usize);
        let (s0, s1) = std::mem::take(&mut s).split_at_mut(hi - lo);
        let (f0, f1) = std::mem::take(&mut f).split_at_mut(hi - lo);
        let (l0, l1) = std::mem::take(&mut l).split_at_mut(hi - lo);
        let fill = Fill {
            states: s0,
            first: f0,
            last: l0,
            start: cols.clone().map(|p| offsets[p] as usize - lo).collect(),
            len: cols
                .clone()
                .map(|p| (offsets[p + 1] - offsets[p]) as usize)
                .collect(),
        };
        parts.push((cols, fill));
        (s, f, l) = (s1, f1, l1);
    }
    parts.into_par_iter().for_each(|(cols, mut fill)| {
        // The first pass found every index in the dictionary.
        let _ = scan_with(opts, indices, cols, tr, &mut fill);
    });
}

/// Every column's chain as its own [`Chain`] (both passes).
///
/// # Errors
/// As [`chain_lengths`], and [`KernelError::Size`] when the chains do not fit in memory.
pub fn chains(
    indices: ArrayView2<u16>,
    variant: Variant,
    opts: ChainOptions,
) -> KernelResult<Vec<Chain>> {
    let lengths = chain_lengths(indices, variant, opts)?;
    let off = offsets(&lengths)?;
    let total = Some(off[lengths.len()] as usize);
    let mut s = filled(total, 0u16, "chain states")?;
    let mut f = filled(total, 0i64, "chain first steps")?;
    let mut l = filled(total, 0i64, "chain last steps")?;
    chains_into(indices, variant, opts, &off, &mut s, &mut f, &mut l);
    Ok(off
        .windows(2)
        .map(|w| {
            let r = w[0] as usize..w[1] as usize;
            Chain {
                states: s[r.clone()].to_vec(),
                first: f[r.clone()].to_vec(),
                last: l[r].to_vec(),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    const ALL: [Variant; 4] = [Variant::B, Variant::C1, Variant::C2, Variant::BC];

    #[test]
    fn intermediate_exactly_for_illegal_transitions_and_legal_both_ways() {
        for variant in ALL {
            let tr = Transitions::of(variant);
            let legal = legal_matrix(variant);
            let size = variant.dictionary_size() as usize;
            let m = variant.symbols();
            let mut inserted = 0;
            for a in 0..size as u16 {
                for b in 0..size as u16 {
                    let ins = tr.insert(a, b);
                    assert_eq!(ins == LEGAL, legal[[a as usize, b as usize]]);
                    if ins != LEGAL {
                        inserted += 1;
                        assert!(legal[[a as usize, ins as usize]], "{variant:?} {a} {ins}");
                        assert!(legal[[ins as usize, b as usize]], "{variant:?} {ins} {b}");
                        let (qa, qb) = (symbols_of(variant, a), symbols_of(variant, b));
                        assert_eq!(intermediate(&qa[..m], &qb[..m]), symbols_of(variant, ins));
                    }
                }
            }
            // Counted by brute force from the rule: -+ jumps and one-for-another swaps.
            let want = match variant {
                Variant::B => 40,
                Variant::C1 => 5392,
                Variant::C2 => 500_920,
                Variant::BC => 6152,
            };
            assert_eq!(inserted, want, "{variant:?}");
        }
    }

    #[test]
    fn qsrlib_examples() {
        // -0 -> +0 passes through 00; 0- -> -0 swaps which symbol is nonzero: through 00.
        assert_eq!(intermediate(&[-1, 0], &[1, 0])[..2], [0, 0]);
        assert_eq!(intermediate(&[0, -1], &[-1, 0])[..2], [0, 0]);
        assert!(legal(&[-1, -1], &[0, 0]) && legal(&[0, 0], &[1, 1]));
        assert!(!legal(&[-1, 0, 0, 0], &[0, 0, 1, 0]));
        assert_eq!(
            intermediate(&[-1, 0, 0, 0], &[0, 0, 1, 0])[..4],
            [0, 0, 0, 0]
        );
        // B symbols (absent q3, q4) are not compared.
        let far = [-1, -1, NO_SYMBOL, NO_SYMBOL];
        assert!(legal(&far, &[-1, -1, 1, 1]));
        assert!(!legal(&[1, 0, -1, 0], &far));
    }

    fn run(col: &[u16], variant: Variant, validate: bool, collapse: bool) -> Chain {
        let a = Array2::from_shape_vec((col.len(), 1), col.to_vec()).unwrap();
        chains(a.view(), variant, ChainOptions { validate, collapse })
            .unwrap()
            .pop()
            .unwrap()
    }

    #[test]
    fn collapse_validate_and_gaps() {
        // QTC_B indices: 3 (q1 + 1) + (q2 + 1); impossible 9.
        let (mm, zz, pm, imp) = (0u16, 4u16, 6u16, 9u16); // --, 00, +-
        let col = [imp, mm, mm, pm, imp, imp, pm, zz, imp];
        let c = run(&col, Variant::B, false, true);
        assert_eq!(c.states, vec![mm, pm, imp, pm, zz]);
        assert_eq!(c.first, vec![1, 3, 4, 6, 7]);
        assert_eq!(c.last, vec![2, 3, 5, 6, 7]);
        // -- -> +- jumps in q1: 0- is inserted before step 3, covering no step.
        let c = run(&col, Variant::B, true, true);
        assert_eq!(c.states, vec![mm, 3, pm, imp, pm, zz]);
        assert_eq!(c.first, vec![1, 3, 3, 4, 6, 7]);
        assert_eq!(c.last, vec![2, 2, 3, 5, 6, 7]);
        let c = run(&col, Variant::B, false, false);
        assert_eq!(c.states, vec![mm, mm, pm, imp, imp, pm, zz]);
        assert_eq!(c.first, vec![1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(c.first, c.last);
        let c = run(&col, Variant::B, true, false);
        assert_eq!(c.states, vec![mm, mm, 3, pm, imp, imp, pm, zz]);
        // Nothing real: an empty chain.
        assert_eq!(run(&[imp, imp], Variant::B, true, true), Chain::default());
        assert_eq!(run(&[], Variant::B, true, true), Chain::default());
    }

    #[test]
    fn two_passes_and_range_check() {
        let a = Array2::from_shape_vec((3, 2), vec![9u16, 0, 0, 0, 8, 9]).unwrap();
        let opts = ChainOptions {
            validate: false,
            collapse: true,
        };
        let lengths = chain_lengths(a.view(), Variant::B, opts).unwrap();
        assert_eq!(lengths, vec![2, 1]);
        let off = offsets(&lengths).unwrap();
        assert_eq!(off, vec![0, 2, 3]);
        let (mut s, mut f, mut l) = (vec![0u16; 3], vec![0i64; 3], vec![0i64; 3]);
        chains_into(a.view(), Variant::B, opts, &off, &mut s, &mut f, &mut l);
        assert_eq!(s, vec![0, 8, 0]);
        assert_eq!(f, vec![1, 2, 0]);
        assert_eq!(l, vec![1, 2, 1]);
        let bad = Array2::from_shape_vec((3, 2), vec![0u16, 1, 2, 10, 11, 0]).unwrap();
        assert_eq!(
            chains(bad.view(), Variant::B, opts),
            Err(KernelError::Value(
                "indices[1, 1] = 10 is outside the b dictionary (0..=9)".into()
            ))
        );
        // Many blocks of pairs, a strided view: each column alone gives the same chain.
        let wide =
            Array2::from_shape_fn((7, 3 * BLOCK + 5), |(t, p)| ((t * 7 + p * 3) % 10) as u16);
        let view = wide.slice(s![.., ..;2]);
        for (validate, collapse) in [(true, true), (true, false), (false, true), (false, false)] {
            let opts = ChainOptions { validate, collapse };
            let all = chains(view, Variant::B, opts).unwrap();
            for (p, c) in all.iter().enumerate().step_by(97) {
                let col = view.column(p).to_vec();
                assert_eq!(*c, run(&col, Variant::B, validate, collapse));
            }
        }
    }
}
