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

use ndarray::{s, ArrayView2};
use rayon::prelude::*;

use crate::bc::NO_SYMBOL;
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

/// (S, S) row-major: whether each transition is legal (always, into or out of impossible).
pub fn legal_matrix(variant: Variant) -> Vec<bool> {
    let size = variant.dictionary_size() as usize;
    let m = variant.symbols();
    let states: Vec<[i8; 6]> = (0..size as u16).map(|i| symbols_of(variant, i)).collect();
    let mut out = vec![true; size * size];
    for (a, qa) in states.iter().enumerate() {
        for (b, qb) in states.iter().enumerate() {
            if qa[0] != IMPOSSIBLE && qb[0] != IMPOSSIBLE {
                out[a * size + b] = legal(&qa[..m], &qb[..m]);
            }
        }
    }
    out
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

impl Chain {
    fn push(&mut self, state: u16, first: i64, last: i64) {
        self.states.push(state);
        self.first.push(first);
        self.last.push(last);
    }

    fn truncate(&mut self, len: usize) {
        self.states.truncate(len);
        self.first.truncate(len);
        self.last.truncate(len);
    }
}

/// A chain built one step at a time.
struct Builder {
    chain: Chain,
    /// The last state read (before validation), once the chain has started.
    prev: Option<u16>,
    /// Length of the chain up to its last real state (trailing impossible states go).
    keep: usize,
}

impl Builder {
    fn new() -> Builder {
        Builder {
            chain: Chain::default(),
            prev: None,
            keep: 0,
        }
    }

    #[inline(always)]
    fn push(&mut self, s: u16, t: i64, tr: &Transitions, opts: ChainOptions) {
        let imp = tr.impossible;
        match self.prev {
            None if s == imp => return, // not started: leading impossible steps are left out
            None => {}
            Some(prev) if opts.collapse && s == prev => {
                if let Some(last) = self.chain.last.last_mut() {
                    *last = t;
                }
                return;
            }
            Some(prev) if opts.validate => {
                let ins = tr.insert(prev, s);
                if ins != LEGAL {
                    self.chain.push(ins, t, t - 1);
                }
            }
            Some(_) => {}
        }
        self.chain.push(s, t, t);
        if s != imp {
            self.keep = self.chain.states.len();
        }
        self.prev = Some(s);
    }

    fn finish(mut self) -> Chain {
        self.chain.truncate(self.keep);
        self.chain
    }
}

/// Pairs (columns) read together, one short contiguous run of each row at a time.
const BLOCK: usize = 128;

/// The chain of every column of `indices` (T, P): column p holds pair p's state at each
/// step. Every index must be in `variant`'s dictionary (see [`first_outside`]).
pub fn chains(indices: ArrayView2<u16>, variant: Variant, opts: ChainOptions) -> Vec<Chain> {
    let n_pairs = indices.dim().1;
    let tr = Transitions::of(variant);
    let blocks: Vec<Vec<Chain>> = (0..n_pairs.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let cols = b * BLOCK..((b + 1) * BLOCK).min(n_pairs);
            let mut builders: Vec<Builder> = cols.clone().map(|_| Builder::new()).collect();
            for (t, row) in indices.slice(s![.., cols]).outer_iter().enumerate() {
                for (builder, &state) in builders.iter_mut().zip(row.iter()) {
                    builder.push(state, t as i64, tr, opts);
                }
            }
            builders.into_iter().map(Builder::finish).collect()
        })
        .collect();
    blocks.into_iter().flatten().collect()
}

/// Position (t, p) and value of the first index outside `variant`'s dictionary, if any.
pub fn first_outside(indices: ArrayView2<u16>, variant: Variant) -> Option<((usize, usize), u16)> {
    let top = variant.real_states();
    indices
        .outer_iter()
        .into_par_iter()
        .enumerate()
        .find_first(|(_, row)| row.iter().any(|&v| v > top))
        .and_then(|(t, row)| {
            row.iter()
                .enumerate()
                .find(|(_, &v)| v > top)
                .map(|(p, &v)| ((t, p), v))
        })
}

/// Offsets (P + 1) of the chains laid end to end.
pub fn offsets(chains: &[Chain]) -> Vec<i64> {
    let mut out = Vec::with_capacity(chains.len() + 1);
    let mut total = 0i64;
    out.push(0);
    for c in chains {
        total += c.states.len() as i64;
        out.push(total);
    }
    out
}

/// The chains laid end to end into `states`, `first` and `last` (each of length
/// `offsets.last()`), in parallel.
pub fn flatten_into(chains: &[Chain], states: &mut [u16], first: &mut [i64], last: &mut [i64]) {
    let mut parts = Vec::with_capacity(chains.len());
    let (mut s, mut f, mut l) = (states, first, last);
    for c in chains {
        let n = c.states.len();
        let (s0, s1) = std::mem::take(&mut s).split_at_mut(n);
        let (f0, f1) = std::mem::take(&mut f).split_at_mut(n);
        let (l0, l1) = std::mem::take(&mut l).split_at_mut(n);
        parts.push((c, s0, f0, l0));
        (s, f, l) = (s1, f1, l1);
    }
    parts.into_par_iter().for_each(|(c, s, f, l)| {
        s.copy_from_slice(&c.states);
        f.copy_from_slice(&c.first);
        l.copy_from_slice(&c.last);
    });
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
                    assert_eq!(ins == LEGAL, legal[a as usize * size + b as usize]);
                    if ins != LEGAL {
                        inserted += 1;
                        assert!(
                            legal[a as usize * size + ins as usize],
                            "{variant:?} {a} {ins}"
                        );
                        assert!(
                            legal[ins as usize * size + b as usize],
                            "{variant:?} {ins} {b}"
                        );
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
    fn flatten_and_range_check() {
        let a = Array2::from_shape_vec((3, 2), vec![9u16, 0, 0, 0, 8, 9]).unwrap();
        let cs = chains(
            a.view(),
            Variant::B,
            ChainOptions {
                validate: false,
                collapse: true,
            },
        );
        let off = offsets(&cs);
        assert_eq!(off, vec![0, 2, 3]);
        let n = *off.last().unwrap() as usize;
        let (mut s, mut f, mut l) = (vec![0u16; n], vec![0i64; n], vec![0i64; n]);
        flatten_into(&cs, &mut s, &mut f, &mut l);
        assert_eq!(s, vec![0, 8, 0]);
        assert_eq!(f, vec![1, 2, 0]);
        assert_eq!(l, vec![1, 2, 1]);
        assert_eq!(first_outside(a.view(), Variant::B), None);
        let bad = Array2::from_shape_vec((2, 2), vec![0u16, 1, 2, 10]).unwrap();
        assert_eq!(first_outside(bad.view(), Variant::B), Some(((1, 1), 10)));
    }
}
