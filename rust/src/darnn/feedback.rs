//! What a decoder step's output becomes, and what it feeds to the next step: the residual
//! rules and features of the coordinates (`masi_model/model/motion.py`), the expected
//! embedding of the QTC frameworks' two output layers (`darnn.py`, `qtc_head.py`).

use super::math::{self, gemm_acc};
use super::{steps, Mat};
use crate::error::{KernelError, KernelResult};

/// The most QTC symbols a factored output layer may have (QTC_C2 has 6).
const MAX_SYMBOLS: usize = 16;

/// How the coordinates' output layer becomes the next position.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Residual {
    /// The output is the position.
    None,
    /// The output is the step from the previous position.
    Position,
    /// The output (a, b) scales and turns the last velocity v: step = (1 + a) v + b v_perp.
    Velocity,
}

impl Residual {
    pub fn parse(name: &str) -> KernelResult<Self> {
        match name {
            "none" => Ok(Residual::None),
            "position" => Ok(Residual::Position),
            "velocity" => Ok(Residual::Velocity),
            _ => Err(KernelError::Value(format!(
                "residual must be 'none', 'position' or 'velocity', got {name:?}"
            ))),
        }
    }
}

/// The feedback rule of a framework.
#[derive(Clone, Debug)]
pub enum Feedback {
    /// F^ts: positions by `residual`; fed back as (x, y) or, with `motion`, as (x, y, vx, vy,
    /// present = 1); `heading`: the inputs are turned into the ego's heading frame
    /// ([`super::Network::forward_coords`]).
    Coords {
        residual: Residual,
        motion: bool,
        heading: bool,
    },
    /// QTC with a free vector per state: the expected embedding softmax(logits) E, E (C, F).
    Dictionary { embedding: Mat },
    /// QTC through the states' symbols: K = 3m + 1 scores, vectors (K, F).
    Factored { vectors: Mat },
}

/// What the rule carries from step to step: the coordinates' previous positions and last
/// velocities (b n 2 each), the QTC frameworks' probabilities (b n, C or K).
pub struct State {
    pos: Vec<f32>,
    vel: Vec<f32>,
    probs: Vec<f32>,
}

impl Feedback {
    /// Refuse a rule that does not fit the network's features and outputs per series.
    pub fn check(&self, features: usize, outputs: usize) -> KernelResult<()> {
        let ok = match self {
            Feedback::Coords { motion, .. } => {
                outputs == 2 && features == if *motion { 5 } else { 2 }
            }
            Feedback::Dictionary { embedding } => {
                [embedding.rows, embedding.cols] == [outputs, features]
            }
            Feedback::Factored { vectors } => {
                [vectors.rows, vectors.cols] == [outputs, features]
                    && outputs >= 4
                    && (outputs - 1).is_multiple_of(3)
                    && (outputs - 1) / 3 <= MAX_SYMBOLS
            }
        };
        if ok {
            return Ok(());
        }
        Err(KernelError::Shape(format!(
            "the feedback rule does not fit {features} features and {outputs} outputs per series"
        )))
    }

    /// Values per series and step of the predictions.
    pub fn out_dim(&self, outputs: usize) -> usize {
        match self {
            Feedback::Coords { .. } => 2,
            _ => outputs,
        }
    }

    /// Coordinates need the residual start, the QTC frameworks none.
    pub fn check_start(&self, given: bool) -> KernelResult<()> {
        let coords = matches!(self, Feedback::Coords { .. });
        if coords == given {
            return Ok(());
        }
        Err(KernelError::Value(if coords {
            "coordinates need start and velocity".into()
        } else {
            "start and velocity are for coordinates only".into()
        }))
    }

    /// The state at the first decoder step of a chunk of `b` samples of `n` series.
    pub fn start(&self, start: Option<(Vec<f32>, Vec<f32>)>, b: usize, n: usize) -> State {
        let (pos, vel) = start.unwrap_or_default();
        let probs = match self {
            Feedback::Coords { .. } => Vec::new(),
            Feedback::Dictionary { embedding: e } | Feedback::Factored { vectors: e } => {
                vec![0.0; b * n * e.rows]
            }
        };
        State { pos, vel, probs }
    }

    /// Step `t` of `future` (n series): its predictions into `preds` (b, future, n, out_dim)
    /// and the next decoder input into `prev` (b, n F), from the output layer `out` (b, n O);
    /// `folded` (a factored rule only): `prev` gets the folded feedback's 2m + 1 coefficients
    /// per series instead (`super::Fold`), (b n, 2m + 1) at its start.
    /// Inlined into the step loop, so that its products are compiled with the loop's CPU
    /// features (`f32::mul_add` is a slow library call without FMA).
    #[inline(always)]
    pub fn apply(
        &self,
        out: &[f32],
        state: &mut State,
        prev: &mut [f32],
        preds: &mut [f32],
        (t, future, n): (usize, usize, usize),
        folded: bool,
    ) -> KernelResult<()> {
        let table = match self {
            Feedback::Coords {
                residual, motion, ..
            } => {
                coords_step(*residual, *motion, out, state, prev, preds, (t, future, n));
                return Ok(());
            }
            Feedback::Dictionary { embedding } => {
                let o = embedding.rows;
                for (p, l) in state.probs.chunks_exact_mut(o).zip(out.chunks_exact(o)) {
                    p.copy_from_slice(l);
                    steps::softmax(p);
                }
                embedding
            }
            Feedback::Factored { vectors } => {
                factored_probs_rows(out, &mut state.probs, vectors.rows);
                vectors
            }
        };
        let o = table.rows;
        let row = n * o;
        for (i, values) in out.chunks_exact(row).enumerate() {
            let at = (i * future + t) * row;
            preds[at..at + row].copy_from_slice(values);
        }
        if folded {
            fold_coefficients(&state.probs, o, prev);
            return Ok(());
        }
        // the expected embedding probs E is the next input (b n rows of F = b rows of n F)
        prev.fill(0.0);
        gemm_acc(&state.probs, table.operand(), prev);
        Ok(())
    }
}

#[inline(always)]
fn coords_step(
    residual: Residual,
    motion: bool,
    out: &[f32],
    state: &mut State,
    prev: &mut [f32],
    preds: &mut [f32],
    (t, future, n): (usize, usize, usize),
) {
    let f = if motion { 5 } else { 2 };
    let b = out.len() / (2 * n).max(1);
    for i in 0..b {
        for k in 0..n {
            let r = i * n + k;
            let (a, c) = (out[2 * r], out[2 * r + 1]);
            let (px, py) = (state.pos[2 * r], state.pos[2 * r + 1]);
            let (x, y) = match residual {
                Residual::None => (a, c),
                Residual::Position => (px + a, py + c),
                Residual::Velocity => {
                    let (vx, vy) = (state.vel[2 * r], state.vel[2 * r + 1]);
                    // prev + v (1 + a) + perp b, perp = (-vy, vx): motion.Stepper's order
                    (px + vx * (1.0 + a) + -vy * c, py + vy * (1.0 + a) + vx * c)
                }
            };
            let at = ((i * future + t) * n + k) * 2;
            preds[at] = x;
            preds[at + 1] = y;
            prev[r * f] = x;
            prev[r * f + 1] = y;
            if motion {
                prev[r * f + 2] = x - px;
                prev[r * f + 3] = y - py;
                prev[r * f + 4] = 1.0;
            }
            state.pos[2 * r] = x;
            state.pos[2 * r + 1] = y;
        }
    }
}

/// Each row of factored marginals (rows of k = 3m + 1) as the fold's coefficients (rows of
/// 2m + 1 at the start of `coef`): p_i1 for every symbol i, p_i2, then p(real), the sum of
/// the first symbol's three.
#[inline(always)]
fn fold_coefficients(probs: &[f32], k: usize, coef: &mut [f32]) {
    let m = (k - 1) / 3;
    for (p, c) in probs.chunks_exact(k).zip(coef.chunks_exact_mut(2 * m + 1)) {
        for i in 0..m {
            c[i] = p[3 * i + 1];
            c[m + i] = p[3 * i + 2];
        }
        c[2 * m] = p[0] + p[1] + p[2];
    }
}

/// Rows of scores side by side in the factored marginals, one per vector lane.
const LANES: usize = 8;

type Lanes = [f32; LANES];

/// [`factored_probs_lanes`] of every row of `scores` (rows of k) into `probs`, LANES rows at
/// a time; the last rows padded with zero scores to one more block (lanes never mix).
#[inline(always)]
fn factored_probs_rows(scores: &[f32], probs: &mut [f32], k: usize) {
    debug_assert_eq!(scores.len(), probs.len());
    let (mut padded, mut out) = (
        [0.0f32; LANES * (3 * MAX_SYMBOLS + 1)],
        [0.0f32; LANES * (3 * MAX_SYMBOLS + 1)],
    );
    for (p, block) in probs.chunks_mut(LANES * k).zip(scores.chunks(LANES * k)) {
        if block.len() == LANES * k {
            factored_probs_lanes(block, p, k);
            continue;
        }
        padded[..LANES * k].fill(0.0);
        padded[..block.len()].copy_from_slice(block);
        factored_probs_lanes(&padded[..LANES * k], &mut out[..LANES * k], k);
        p.copy_from_slice(&out[..p.len()]);
    }
}

/// The factored distribution's marginals (3m per-symbol values, then "impossible") of LANES
/// rows of scores theta (3m + 1 each), row l in lane l: p(symbol i = v) = p(real)
/// softmax_v(theta_i), p(impossible) = exp(theta_imp) / Z, Z = prod_i sum_v exp(theta_iv) +
/// exp(theta_imp) (`qtc_head._parts`, there in logs). Here without logarithms (a library call
/// each): with top_i the largest score of symbol i, S_i = sum_v exp(theta_iv - top_i) in
/// [1, 3] and T = sum_i top_i, the odds of "real" against "impossible" are prod_i S_i exp(T -
/// theta_imp), taken from the side whose exponent is not positive (no overflow; both sides
/// computed, each lane keeping its own). A lane's operations are those of one row alone, in
/// the same order (the row version in the tests).
#[inline(always)]
fn factored_probs_lanes(scores: &[f32], probs: &mut [f32], k: usize) {
    let m = (k - 1) / 3;
    let mut shifted = [[0.0f32; LANES]; 3 * MAX_SYMBOLS];
    let mut total = [0.0f32; LANES];
    for i in 0..m {
        for l in 0..LANES {
            let sym = &scores[l * k + 3 * i..l * k + 3 * i + 3];
            let top = sym[0].max(sym[1]).max(sym[2]);
            for v in 0..3 {
                shifted[3 * i + v][l] = sym[v] - top;
            }
            total[l] += top;
        }
    }
    for e in &mut shifted[..3 * m] {
        for x in e.iter_mut() {
            *x = math::exp(*x);
        }
    }
    let (mut sums, mut product) = ([[0.0f32; LANES]; MAX_SYMBOLS], [1.0f32; LANES]);
    for i in 0..m {
        for l in 0..LANES {
            sums[i][l] = shifted[3 * i][l] + shifted[3 * i + 1][l] + shifted[3 * i + 2][l];
            product[l] *= sums[i][l];
        }
    }
    let (mut p_real, mut p_imp): (Lanes, Lanes) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        let gap = scores[l * k + k - 1] - total[l];
        let up = math::exp(-gap) * product[l]; // real : impossible
        let down = math::exp(gap) / product[l]; // impossible : real
        (p_real[l], p_imp[l]) = if gap > 0.0 {
            (up / (1.0 + up), 1.0 / (1.0 + up))
        } else {
            (1.0 / (1.0 + down), down / (1.0 + down))
        };
    }
    for i in 0..m {
        for l in 0..LANES {
            let scale = p_real[l] / sums[i][l];
            for v in 0..3 {
                probs[l * k + 3 * i + v] = shifted[3 * i + v][l] * scale;
            }
        }
    }
    for l in 0..LANES {
        probs[l * k + k - 1] = p_imp[l];
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::scores_with_specials;
    use super::*;

    /// The marginals of one row as the kernel took them before the lanes (the reference).
    fn factored_probs(scores: &[f32], probs: &mut [f32]) {
        let k = scores.len();
        let m = (k - 1) / 3;
        let (mut total, mut product) = (0.0f32, 1.0f32);
        let mut sums = [0.0f32; MAX_SYMBOLS];
        for i in 0..m {
            let sym = &scores[3 * i..3 * i + 3];
            let top = sym[0].max(sym[1]).max(sym[2]);
            for v in 0..3 {
                probs[3 * i + v] = sym[v] - top;
            }
            total += top;
        }
        for p in &mut probs[..3 * m] {
            *p = math::exp(*p);
        }
        for (i, s) in sums.iter_mut().enumerate().take(m) {
            *s = probs[3 * i] + probs[3 * i + 1] + probs[3 * i + 2];
            product *= *s;
        }
        let gap = scores[k - 1] - total;
        let (p_real, p_imp) = if gap > 0.0 {
            let odds = math::exp(-gap) * product;
            (odds / (1.0 + odds), 1.0 / (1.0 + odds))
        } else {
            let odds = math::exp(gap) / product;
            (1.0 / (1.0 + odds), odds / (1.0 + odds))
        };
        for (i, &s) in sums.iter().enumerate().take(m) {
            let scale = p_real / s;
            for p in &mut probs[3 * i..3 * i + 3] {
                *p *= scale;
            }
        }
        probs[k - 1] = p_imp;
    }

    #[test]
    fn marginals_in_lanes_are_the_rows_alone_bit_for_bit() {
        // 0 to 3 blocks and a tail, m = 1, 2, 6, 16 symbols, -inf, NaN, ties, large gaps
        let specials = [
            f32::NEG_INFINITY,
            f32::NAN,
            0.5,
            0.5,
            60.0,
            -60.0,
            0.0,
            100.0,
        ];
        for k in [4usize, 7, 19, 49] {
            for rows in [0usize, 1, 7, 8, 9, 27] {
                let scores = scores_with_specials(rows * k, 11 + rows as u64, 7, &specials, 30.0);
                let mut got = vec![0.0f32; rows * k];
                factored_probs_rows(&scores, &mut got, k);
                for (j, row) in scores.chunks_exact(k).enumerate() {
                    let mut want = vec![0.0f32; k];
                    factored_probs(row, &mut want);
                    for c in 0..k {
                        let (g, w) = (got[j * k + c], want[c]);
                        assert_eq!(
                            g.to_bits(),
                            w.to_bits(),
                            "k {k}, row {j}, col {c}: {g} vs {w}"
                        );
                    }
                }
            }
        }
    }
}
