//! The dictionary of a variant: state index <-> symbols (one state, whole arrays), the symbol
//! table, and the mirror of a state (the state of (l, k) from that of (k, l)).

use ndarray::{ArrayD, ArrayView1, ArrayViewD, Axis};
use rayon::prelude::*;

use super::{Variant, IMPOSSIBLE};
use crate::error::{shaped, KernelError, KernelResult};

/// Index of the state of (l, k) given that of (k, l): q1 <-> q2, q3 <-> q4, q5 and q6
/// negated. Exact: the kernel computes the swapped pair from the same values (same squares,
/// exact negations), which the tests check against the reference.
pub(super) fn mirror_table(variant: Variant) -> Vec<u16> {
    symbol_table(variant)
        .iter()
        .map(|q| {
            if q[0] == IMPOSSIBLE {
                return variant.real_states();
            }
            let swapped = [q[1], q[0], q[3], q[2], -q[4], -q[5]];
            let mut idx = 0u16;
            for &s in &swapped[..variant.symbols()] {
                idx = idx * 3 + (s + 1) as u16;
            }
            idx
        })
        .collect()
}

/// Symbol table of a dictionary: row i = symbols of index i (impossible last).
pub(super) fn symbol_table(variant: Variant) -> Vec<[i8; 6]> {
    let m = variant.symbols();
    (0..variant.dictionary_size())
        .map(|i| {
            let mut q = [0i8; 6];
            // Every index below dictionary_size is valid.
            let _ = index_to_symbols(i as i64, variant, &mut q[..m]);
            q
        })
        .collect()
}

/// Dictionary index of one state: lexicographic over (-, 0, +), impossible = 3^m.
/// `None` when a symbol is neither -1, 0, +1 nor an all-impossible state.
#[inline]
pub fn state_index(symbols: ArrayView1<i8>) -> Option<u16> {
    let m = symbols.len();
    if symbols.iter().all(|&q| q == IMPOSSIBLE) {
        return Some(3u16.pow(m as u32));
    }
    let mut idx: u16 = 0;
    for &q in symbols.iter() {
        if !(-1..=1).contains(&q) {
            return None;
        }
        idx = idx * 3 + (q + 1) as u16;
    }
    Some(idx)
}

/// Symbols of one dictionary index (inverse of [`state_index`]), or `None` if out of range.
#[inline]
pub fn index_to_symbols(index: i64, variant: Variant, out: &mut [i8]) -> Option<()> {
    if variant == Variant::BC {
        return crate::bc::index_to_symbols(index, out);
    }
    let real = variant.real_states() as i64;
    if index == real {
        out.fill(IMPOSSIBLE);
        return Some(());
    }
    if !(0..real).contains(&index) {
        return None;
    }
    let mut rest = index;
    for slot in out.iter_mut().rev() {
        *slot = (rest % 3) as i8 - 1;
        rest /= 3;
    }
    Some(())
}

/// Indices of a symbol array whose last axis is the m = `variant.symbols()` symbols.
///
/// # Errors
/// [`KernelError::Value`] naming the position (flat, over the leading axes) of the first
/// invalid state.
pub fn indices_of(symbols: ArrayViewD<i8>, variant: Variant) -> KernelResult<ArrayD<u16>> {
    let lead: Vec<usize> = symbols.shape()[..symbols.ndim() - 1].to_vec();
    let lanes = symbols.lanes(Axis(symbols.ndim() - 1));
    let mut out = ArrayD::<u16>::zeros(lead);
    let mut bad: Option<usize> = None;
    for (pos, (o, lane)) in out.iter_mut().zip(lanes).enumerate() {
        let index = match variant {
            Variant::BC => crate::bc::state_index(lane),
            _ => state_index(lane),
        };
        match index {
            Some(i) => *o = i,
            None => {
                bad.get_or_insert(pos);
            }
        }
    }
    match bad {
        Some(pos) => Err(KernelError::Value(format!(
            "symbols hold an invalid state at flat position {pos}: each symbol must be -1, 0 or \
             +1, or all symbols {IMPOSSIBLE} (impossible){}",
            match variant {
                Variant::BC => format!(
                    ", with q3 = q4 = {} for a far (B) state",
                    crate::bc::NO_SYMBOL
                ),
                _ => String::new(),
            }
        ))),
        None => Ok(out),
    }
}

/// Indices [`symbols_of`] converts on the calling thread, at most.
const SERIAL_INDICES: usize = 65_536;

/// Symbols (..., m) of an index array, in parallel when it is large.
///
/// # Errors
/// [`KernelError::Value`] naming the flat position and value of the first index outside the
/// dictionary.
pub fn symbols_of(indices: ArrayViewD<i64>, variant: Variant) -> KernelResult<ArrayD<i8>> {
    let size = variant.dictionary_size() as i64;
    if let Some((pos, &bad)) = indices
        .iter()
        .enumerate()
        .find(|(_, &i)| !(0..size).contains(&i))
    {
        return Err(KernelError::Value(format!(
            "indices hold {bad} at flat position {pos}, outside 0..={} (the {} dictionary of {} \
             states, the last one impossible)",
            variant.real_states(),
            variant.name(),
            variant.dictionary_size()
        )));
    }
    let m = variant.symbols();
    let table = symbol_table(variant);
    let mut shape = indices.shape().to_vec();
    shape.push(m);
    let flat: Vec<i64> = indices.iter().copied().collect();
    let mut out = vec![0i8; flat.len() * m];
    let copy = |(dst, src): (&mut [i8], &[i64])| {
        for (cell, &i) in dst.chunks_exact_mut(m).zip(src) {
            cell.copy_from_slice(&table[i as usize][..m]);
        }
    };
    if flat.len() <= SERIAL_INDICES {
        // a few nanoseconds an index: below this, waking rayon's pool costs more (an online
        // frame's 20,000 states take 0.1 ms here and could wait milliseconds for the pool)
        copy((&mut out, &flat));
    } else {
        out.par_chunks_mut(m.max(1) * 4096)
            .zip(flat.par_chunks(4096))
            .for_each(copy);
    }
    shaped(shape, out, "qtc_symbols")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trip() {
        for variant in [Variant::B, Variant::C1, Variant::C2] {
            let m = variant.symbols();
            for idx in 0..variant.dictionary_size() {
                let mut sym = vec![0i8; m];
                index_to_symbols(idx as i64, variant, &mut sym).unwrap();
                assert_eq!(state_index(ArrayView1::from(&sym)), Some(idx));
            }
            let mut sym = vec![0i8; m];
            assert!(
                index_to_symbols(variant.dictionary_size() as i64, variant, &mut sym).is_none()
            );
            assert!(index_to_symbols(-1, variant, &mut sym).is_none());
        }
        assert_eq!(state_index(ArrayView1::from(&[-1i8, -1, -1, -1])), Some(0));
        assert_eq!(state_index(ArrayView1::from(&[1i8, 1, 1, 1])), Some(80));
        assert_eq!(state_index(ArrayView1::from(&[2i8, 0, 0, 0])), None);
    }

    #[test]
    fn mirror_table_swaps_and_negates() {
        let mirror = mirror_table(Variant::C2);
        // (+, -, 0, +, +, -) -> (-, +, +, 0, -, +)
        let idx = |q: [i8; 6]| state_index(ArrayView1::from(&q[..])).unwrap();
        assert_eq!(
            mirror[idx([1, -1, 0, 1, 1, -1]) as usize],
            idx([-1, 1, 1, 0, -1, 1])
        );
        assert_eq!(mirror[729], 729);
        for (i, &j) in mirror.iter().enumerate() {
            assert_eq!(mirror[j as usize] as usize, i, "mirror is an involution");
        }
        let b = mirror_table(Variant::B);
        assert_eq!(b, vec![0, 3, 6, 1, 4, 7, 2, 5, 8, 9]);
    }
}
