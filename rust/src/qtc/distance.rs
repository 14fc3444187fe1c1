//! The conceptual distance d_QTC between states given by dictionary index, one pair and
//! element-wise over index arrays (a lookup table, in parallel).

use std::sync::OnceLock;

use ndarray::{ArrayD, ArrayViewD, Zip};

use super::dictionary::index_to_symbols;
use super::Variant;

/// Conceptual distance between two states given by index: sum over symbols of |q_a - q_b|,
/// impossible symbols taken literally as 10 (the paper's arithmetic); a symbol that only one
/// of the two states has (q3, q4 of a QTC_BC state in B mode) counts 1.
#[inline]
pub fn index_distance(a: u16, b: u16, variant: Variant) -> u16 {
    let m = variant.symbols();
    let (mut sa, mut sb) = ([0i8; 6], [0i8; 6]);
    // Callers validate the indices; out-of-range cannot happen here.
    let _ = index_to_symbols(a as i64, variant, &mut sa[..m]);
    let _ = index_to_symbols(b as i64, variant, &mut sb[..m]);
    sa[..m]
        .iter()
        .zip(&sb[..m])
        .map(|(&x, &y)| {
            if x == crate::bc::NO_SYMBOL || y == crate::bc::NO_SYMBOL {
                u16::from(x != y)
            } else {
                (x as i16 - y as i16).unsigned_abs()
            }
        })
        .sum()
}

/// The distances of every pair of states, row-major over (a, b), made on first use.
fn distance_table(variant: Variant) -> &'static [u16] {
    static TABLES: [OnceLock<Vec<u16>>; 4] = [
        OnceLock::new(),
        OnceLock::new(),
        OnceLock::new(),
        OnceLock::new(),
    ];
    let slot = match variant {
        Variant::B => 0,
        Variant::C1 => 1,
        Variant::C2 => 2,
        Variant::BC => 3,
    };
    TABLES[slot].get_or_init(|| {
        let size = variant.dictionary_size();
        let mut table = Vec::with_capacity(size as usize * size as usize);
        for i in 0..size {
            for j in 0..size {
                table.push(index_distance(i, j, variant));
            }
        }
        table
    })
}

/// Element-wise conceptual distance of two validated index arrays of the same shape.
/// With `masked`, positions whose true state (`a`) is impossible get 0.
pub fn conceptual_distance(
    a: ArrayViewD<u16>,
    b: ArrayViewD<u16>,
    variant: Variant,
    masked: bool,
) -> ArrayD<u16> {
    // A lookup table makes every element one load; it is built once per variant (QTC_C2's
    // 730 x 730 took longer than scoring a test set's labels with it).
    let size = variant.dictionary_size() as usize;
    let table = distance_table(variant);
    let impossible = variant.real_states();
    let mut out = ArrayD::<u16>::zeros(a.raw_dim());
    Zip::from(&mut out)
        .and(&a)
        .and(&b)
        .par_for_each(|o, &x, &y| {
            *o = if masked && x == impossible {
                0
            } else {
                table[x as usize * size + y as usize]
            };
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_literal_impossible() {
        // (+,+,+,+) against impossible: 4 * |1 - 10| = 36; (-,-,-,-): 4 * 11 = 44.
        assert_eq!(index_distance(80, 81, Variant::C1), 36);
        assert_eq!(index_distance(0, 81, Variant::C1), 44);
        assert_eq!(index_distance(0, 80, Variant::C1), 8);
        assert_eq!(index_distance(40, 41, Variant::C1), 1);
    }
}
