//! The factored QTC output's decoding, 8 rows at a time (`masi_model.model.qtc_head.FactoredHead.decode`
//! is its torch twin and reference): the dictionary is the full lattice of symbol values
//! (lexicographic in -, 0, +; impossible last, index 3^m), so the most probable state and the
//! state of least expected d_QTC are chosen symbol by symbol, then compared with "impossible".
//! Ties go to the lower dictionary index, as argmax / argmin over the dictionary do.

use ndarray::ArrayView2;
use rayon::prelude::*;

use super::math;
use crate::error::{KernelError, KernelResult};

/// How scores become a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// The most probable state.
    Argmax,
    /// The state of least expected conceptual distance.
    MinDistance,
}

impl Rule {
    pub fn parse(name: &str) -> KernelResult<Self> {
        match name {
            "argmax" => Ok(Rule::Argmax),
            "min_distance" => Ok(Rule::MinDistance),
            _ => Err(KernelError::Value(format!(
                "rule must be 'argmax' or 'min_distance', got {name:?}"
            ))),
        }
    }
}

/// Rows decoded by one rayon task.
const ROWS: usize = 2048;

/// The impossible state's symbol value in d_QTC.
const FAR: f32 = 10.0;
const VALUES: [f32; 3] = [-1.0, 0.0, 1.0];

/// (state indices, log p(state)) of every row of `scores` (N, 3m + 1).
pub fn decode_factored(scores: ArrayView2<f32>, rule: Rule) -> KernelResult<(Vec<i64>, Vec<f32>)> {
    let (rows, k) = scores.dim();
    if k < 4 || (k - 1) % 3 != 0 || (k - 1) / 3 > 6 {
        return Err(KernelError::Shape(format!(
            "scores must have 3m + 1 columns (m = 1..6 symbols), got {k}"
        )));
    }
    let mut states = crate::error::filled(Some(rows), 0i64, "decoded states")?;
    let mut log_p = crate::error::filled(Some(rows), 0.0f32, "decoded log-probabilities")?;
    let scores = scores.as_standard_layout();
    let flat = scores
        .as_slice()
        .ok_or_else(|| KernelError::Value("scores: not contiguous".into()))?;
    // rows are independent: blocks of ROWS over rayon's threads (a frame of 60 people at
    // T_f 48 is 23,040 rows, a few milliseconds on one thread); a single block stays on the
    // calling thread, which costs less than waking the pool
    let block =
        |((s, l), rows): ((&mut [i64], &mut [f32]), &[f32])| decode_block(s, l, rows, k, rule);
    if rows <= ROWS {
        block(((&mut states, &mut log_p), flat));
    } else {
        states
            .par_chunks_mut(ROWS)
            .zip(log_p.par_chunks_mut(ROWS))
            .zip(flat.par_chunks(ROWS * k))
            .for_each(block);
    }
    Ok((states, log_p))
}

/// Every row of `rows` (N, k) into `states` / `log_p`, the loop compiled for AVX-512 or AVX2
/// and FMA where the CPU has them ([`math::isa`]; `math::exp`'s fused multiply-adds are a
/// library call without FMA).
pub(super) fn decode_block(
    states: &mut [i64],
    log_p: &mut [f32],
    rows: &[f32],
    k: usize,
    rule: Rule,
) {
    #[cfg(target_arch = "x86_64")]
    match math::isa() {
        // SAFETY: the CPU has AVX-512F, AVX2 and FMA, the function's features.
        math::Isa::Avx512 => return unsafe { decode_block_avx512(states, log_p, rows, k, rule) },
        // SAFETY: the CPU has AVX2 and FMA, the features the function is compiled for.
        math::Isa::Avx2 => return unsafe { decode_block_avx2(states, log_p, rows, k, rule) },
        math::Isa::Plain => {}
    }
    decode_block_body(states, log_p, rows, k, rule)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn decode_block_avx512(
    states: &mut [i64],
    log_p: &mut [f32],
    rows: &[f32],
    k: usize,
    rule: Rule,
) {
    decode_block_body(states, log_p, rows, k, rule)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn decode_block_avx2(
    states: &mut [i64],
    log_p: &mut [f32],
    rows: &[f32],
    k: usize,
    rule: Rule,
) {
    decode_block_body(states, log_p, rows, k, rule)
}

#[inline(always)]
fn decode_block_body(states: &mut [i64], log_p: &mut [f32], rows: &[f32], k: usize, rule: Rule) {
    // LANES rows at a time, each row in its own lane (lanes never mix: a row's result does
    // not depend on its neighbours); the last rows padded with zero scores to one more block
    let mut padded = Vec::new();
    for ((s, l), block) in states
        .chunks_mut(LANES)
        .zip(log_p.chunks_mut(LANES))
        .zip(rows.chunks(LANES * k))
    {
        let block = if block.len() == LANES * k {
            block
        } else {
            padded.clear();
            padded.extend_from_slice(block);
            padded.resize(LANES * k, 0.0);
            &padded[..]
        };
        let (got_s, got_l) = decode_lanes(block, k, rule);
        s.copy_from_slice(&got_s[..s.len()]);
        l.copy_from_slice(&got_l[..l.len()]);
    }
}

/// Rows decoded side by side, one per vector lane.
const LANES: usize = 8;

type Lanes = [f32; LANES];

/// `f` of every lane.
#[inline(always)]
fn map(x: &Lanes, f: impl Fn(f32) -> f32) -> Lanes {
    let mut out = [0.0f32; LANES];
    for (o, &v) in out.iter_mut().zip(x) {
        *o = f(v);
    }
    out
}

/// The states and log p of LANES rows (`block`, LANES x k), lane l for row l: each
/// symbol's scores less their largest, their exponentials; log p(real) = sum_i (top_i + ln
/// S_i) by one logarithm of the product of the S_i in [1, 3]^m (all three scores -inf: no
/// probability, as logsumexp gives); then the rule symbol by symbol, against "impossible".
#[inline(always)]
fn decode_lanes(block: &[f32], k: usize, rule: Rule) -> ([i64; LANES], Lanes) {
    let m = (k - 1) / 3;
    // theta[c][l]: score c of row l
    let mut theta = [[0.0f32; LANES]; 19];
    for (l, row) in block.chunks_exact(k).enumerate() {
        for (c, &v) in row.iter().enumerate() {
            theta[c][l] = v;
        }
    }
    let imp = theta[k - 1];
    let mut top = [[0.0f32; LANES]; 6];
    let mut shifted = [[0.0f32; LANES]; 18];
    for i in 0..m {
        for l in 0..LANES {
            top[i][l] = theta[3 * i][l]
                .max(theta[3 * i + 1][l])
                .max(theta[3 * i + 2][l]);
        }
        for v in 0..3 {
            for l in 0..LANES {
                shifted[3 * i + v][l] = theta[3 * i + v][l] - top[i][l];
            }
        }
    }
    let mut e = [[0.0f32; LANES]; 18];
    for (e, x) in e.iter_mut().zip(&shifted) {
        *e = map(x, math::exp);
    }
    let mut probs = [[[0.0f32; LANES]; 3]; 6];
    let (mut tops, mut product) = ([0.0f32; LANES], [1.0f32; LANES]);
    for i in 0..m {
        for l in 0..LANES {
            let sum = e[3 * i][l] + e[3 * i + 1][l] + e[3 * i + 2][l];
            for v in 0..3 {
                probs[i][v][l] = e[3 * i + v][l] / sum;
            }
            tops[l] += top[i][l];
            product[l] *= sum;
        }
    }
    let log_product = map(&product, f32::ln);
    let (mut log_real, mut log_imp) = ([0.0f32; LANES], [0.0f32; LANES]);
    for l in 0..LANES {
        let real = if tops[l] == f32::NEG_INFINITY {
            tops[l]
        } else {
            tops[l] + log_product[l]
        };
        let log_z = logsumexp(&[real, imp[l]]);
        (log_real[l], log_imp[l]) = (real - log_z, imp[l] - log_z);
    }
    let mut best = [[0usize; LANES]; 6];
    let mut impossible = [false; LANES];
    match rule {
        Rule::Argmax => {
            let mut total = [0.0f32; LANES];
            for i in 0..m {
                for l in 0..LANES {
                    let sym = [theta[3 * i][l], theta[3 * i + 1][l], theta[3 * i + 2][l]];
                    best[i][l] = first_extreme(sym, true);
                    total[l] += sym[best[i][l]];
                }
            }
            for l in 0..LANES {
                impossible[l] = imp[l] > total[l];
            }
        }
        Rule::MinDistance => {
            let (p_real, p_imp) = (map(&log_real, math::exp), map(&log_imp, math::exp));
            let (mut real_cost, mut imp_cost) = ([0.0f32; LANES], [0.0f32; LANES]);
            for i in 0..m {
                for l in 0..LANES {
                    let p = [probs[i][0][l], probs[i][1][l], probs[i][2][l]];
                    let cost = value_costs(p, p_real[l], p_imp[l]);
                    best[i][l] = first_extreme(cost, false);
                    real_cost[l] += cost[best[i][l]];
                    imp_cost[l] += (0..3).map(|v| p[v] * (FAR - VALUES[v]).abs()).sum::<f32>();
                }
            }
            for l in 0..LANES {
                impossible[l] = p_real[l] * imp_cost[l] < real_cost[l];
            }
        }
    }
    let (mut index, mut chosen) = ([0i64; LANES], [0.0f32; LANES]);
    for l in 0..LANES {
        if impossible[l] {
            (index[l], chosen[l]) = (3i64.pow(m as u32), log_imp[l]);
            continue;
        }
        chosen[l] = log_real[l] - log_product[l];
        for i in 0..m {
            index[l] = index[l] * 3 + best[i][l] as i64;
            chosen[l] += shifted[3 * i + best[i][l]][l];
        }
    }
    (index, chosen)
}

/// The expected distance of each value u of one symbol: p(real) times the spread of the
/// symbol's values around u, plus p(impossible) times the distance of u to "impossible".
#[inline(always)]
fn value_costs(p: [f32; 3], p_real: f32, p_imp: f32) -> [f32; 3] {
    let mut cost = [0.0f32; 3];
    for (u, c) in cost.iter_mut().enumerate() {
        let spread: f32 = (0..3).map(|v| p[v] * (VALUES[v] - VALUES[u]).abs()).sum();
        *c = p_real * spread + p_imp * (FAR - VALUES[u]).abs();
    }
    cost
}

#[inline(always)]
fn logsumexp(xs: &[f32]) -> f32 {
    let top = xs.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if top == f32::NEG_INFINITY {
        return top;
    }
    top + xs.iter().map(|x| math::exp(x - top)).sum::<f32>().ln()
}

/// Index of the first largest (`largest`) or smallest value of three.
#[inline(always)]
fn first_extreme(v: [f32; 3], largest: bool) -> usize {
    let mut best = 0;
    for j in 1..3 {
        let better = if largest {
            v[j] > v[best]
        } else {
            v[j] < v[best]
        };
        if better {
            best = j;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::super::tests::scores_with_specials;
    use super::*;

    #[test]
    fn a_row_decodes_alike_alone_and_among_others() {
        // lanes never mix: each row decoded alone (a block padded with zeros) gives the bits
        // it got among LANES - 1 others, over -inf, NaN, ties and large scores
        let specials = [f32::NEG_INFINITY, f32::NAN, 0.5, 0.5, 40.0, -40.0, 0.0];
        for k in [4usize, 7, 13, 19] {
            let rows = scores_with_specials(LANES * k * 9 + 3 * k, 7, 11, &specials, 12.0);
            let n = rows.len() / k;
            for rule in [Rule::Argmax, Rule::MinDistance] {
                let (mut s, mut l) = (vec![0i64; n], vec![0.0f32; n]);
                decode_block_body(&mut s, &mut l, &rows, k, rule);
                for (j, row) in rows.chunks_exact(k).enumerate() {
                    let (mut one_s, mut one_l) = ([0i64], [0.0f32]);
                    decode_block_body(&mut one_s, &mut one_l, row, k, rule);
                    assert_eq!(s[j], one_s[0], "k {k}, {rule:?}, row {row:?}");
                    assert_eq!(l[j].to_bits(), one_l[0].to_bits(), "k {k}, row {row:?}");
                }
            }
        }
    }
}
