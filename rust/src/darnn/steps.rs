//! The pieces of one encoder or decoder step over a chunk of b samples, on row-major f32
//! buffers (`math` does the arithmetic). Every function takes sizes its caller has checked.

use super::math::{self, gemm_acc};
use super::Mat;

/// What a chunk's steps write into, allocated once per chunk.
pub struct Buffers {
    /// LSTM state (b, H): the encoder's h, s, then the decoder's d, s'.
    pub h: Vec<f32>,
    pub s: Vec<f32>,
    /// Gates (b, 4H).
    pub gates: Vec<f32>,
    /// Attention queries W [h; s]: input (b, A_i) and temporal (b, A_t).
    pub q_enc: Vec<f32>,
    pub q_dec: Vec<f32>,
    /// Attention weights: over the series (b, n) and over the history (b, T_h).
    pub alpha: Vec<f32>,
    pub beta: Vec<f32>,
    /// The encoder's weighted input (b, n F).
    pub x_tilde: Vec<f32>,
    /// What the step's context brings to the gates and the output layer (b, 4H + n O).
    pub ctx: Vec<f32>,
    /// The output layer (b, n O).
    pub out: Vec<f32>,
}

impl Buffers {
    /// For b samples of n series with F features, H hidden, O outputs per series, T_h steps
    /// and the two attention sizes.
    pub fn new(
        b: usize,
        n: usize,
        f: usize,
        h: usize,
        o: usize,
        th: usize,
        attn: [usize; 2],
    ) -> Self {
        Buffers {
            h: vec![0.0; b * h],
            s: vec![0.0; b * h],
            gates: vec![0.0; b * 4 * h],
            q_enc: vec![0.0; b * attn[0]],
            q_dec: vec![0.0; b * attn[1]],
            alpha: vec![0.0; b * n],
            beta: vec![0.0; b * th],
            x_tilde: vec![0.0; b * n * f],
            ctx: vec![0.0; b * (4 * h + n * o)],
            out: vec![0.0; b * n * o],
        }
    }

    /// Zero LSTM state (the decoder starts from zeros, as the encoder does).
    pub fn reset(&mut self) {
        self.h.fill(0.0);
        self.s.fill(0.0);
    }
}

/// `x w + bias` for x (rows, w.rows), a new (rows, w.cols) buffer.
#[inline(always)]
pub fn affine(x: &[f32], w: &Mat, bias: &[f32]) -> Vec<f32> {
    let rows = x.len() / w.rows.max(1);
    let mut out: Vec<f32> = bias.iter().copied().cycle().take(rows * w.cols).collect();
    gemm_acc(x, w.operand(), &mut out);
    out
}

/// `out += x w`.
#[inline(always)]
pub fn mul_add(x: &[f32], w: &Mat, out: &mut [f32]) {
    gemm_acc(x, w.operand(), out);
}

/// A step's attention weights (b, L) into `weights`: `softmax_l(v . tanh(q_i + keys_{i L +
/// l}))` with the query `q = W [h; s]` (W (2H, A), h and s (b, H)) and keys (b L, A).
#[inline(always)]
pub fn attention(
    state: (&[f32], &[f32]),
    w: &Mat,
    keys: &[f32],
    v: &[f32],
    query: &mut [f32],
    weights: &mut [f32],
) {
    let a = w.cols;
    let hidden = w.rows / 2;
    query.fill(0.0);
    gemm_acc(state.0, w.rows_of(0, hidden), query);
    gemm_acc(state.1, w.rows_of(hidden, 2 * hidden), query);
    let b = state.0.len() / hidden.max(1);
    let len = weights.len() / b.max(1);
    let mut tanhs = [0.0f32; 256];
    for i in 0..b {
        let q = &query[i * a..(i + 1) * a];
        let e = &mut weights[i * len..(i + 1) * len];
        for (l, el) in e.iter_mut().enumerate() {
            let key = &keys[(i * len + l) * a..(i * len + l + 1) * a];
            // tanh of a block into a buffer (vectorised), then a lane-split dot product: a
            // single running sum would keep the compiler from vectorising either
            let mut acc = [0.0f32; 8];
            for start in (0..a).step_by(tanhs.len()) {
                let end = (start + tanhs.len()).min(a);
                let block = &mut tanhs[..end - start];
                for ((t, &qa), &ka) in block.iter_mut().zip(&q[start..end]).zip(&key[start..end]) {
                    *t = math::tanh(qa + ka);
                }
                dot_acc(block, &v[start..end], &mut acc);
            }
            *el = acc.iter().sum();
        }
        softmax(e);
    }
}

/// `acc[j] += sum of x[8 i + j] y[8 i + j]` (8 independent sums the compiler can vectorise).
#[inline(always)]
fn dot_acc(x: &[f32], y: &[f32], acc: &mut [f32; 8]) {
    let mut xs = x.chunks_exact(8);
    let mut ys = y.chunks_exact(8);
    for (cx, cy) in (&mut xs).zip(&mut ys) {
        for j in 0..8 {
            acc[j] = cx[j].mul_add(cy[j], acc[j]);
        }
    }
    for (j, (a, b)) in xs.remainder().iter().zip(ys.remainder()).enumerate() {
        acc[j] += a * b;
    }
}

/// In place, the largest value subtracted first (as torch does).
#[inline(always)]
pub fn softmax(e: &mut [f32]) {
    let top = e.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0f32;
    for x in e.iter_mut() {
        *x = math::exp(*x - top);
        sum += *x;
    }
    for x in e.iter_mut() {
        *x /= sum;
    }
}

/// `out_i = sum_l weights_il rows_{i L + l}`: a step's context maps, rows (b L, D).
#[inline(always)]
pub fn weighted_rows(weights: &[f32], len: usize, rows: &[f32], out: &mut [f32]) {
    let b = weights.len() / len.max(1);
    let d = out.len() / b.max(1);
    for i in 0..b {
        let o = &mut out[i * d..(i + 1) * d];
        o.fill(0.0);
        for l in 0..len {
            let beta = weights[i * len + l];
            let row = &rows[(i * len + l) * d..(i * len + l + 1) * d];
            for (x, &r) in o.iter_mut().zip(row) {
                *x = beta.mul_add(r, *x);
            }
        }
    }
}

/// The LSTM cell from its gates (b, 4H) in torch's order (input, forget, cell, output):
/// `s = f s + i g`, `h = o tanh(s)`.
#[inline(always)]
pub fn lstm_update(gates: &[f32], h: &mut [f32], s: &mut [f32], hidden: usize) {
    for ((g, hr), sr) in gates
        .chunks_exact(4 * hidden)
        .zip(h.chunks_exact_mut(hidden))
        .zip(s.chunks_exact_mut(hidden))
    {
        let (gi, rest) = g.split_at(hidden);
        let (gf, rest) = rest.split_at(hidden);
        let (gc, go) = rest.split_at(hidden);
        let gates = gi.iter().zip(gf).zip(gc).zip(go);
        for ((((&i, &f), &c), &o), (h, s)) in gates.zip(hr.iter_mut().zip(sr.iter_mut())) {
            let new = math::sigmoid(f) * *s + math::sigmoid(i) * math::tanh(c);
            *s = new;
            *h = math::sigmoid(o) * math::tanh(new);
        }
    }
}
