//! Prediction with a trained DA-RNN (masi_model's `DARNN`) without torch: the same encoder and
//! the same folded decoder (`masi_model/model/folded.py`), in f32, over a batch of samples split
//! across rayon's threads.
//!
//! The weights come from the Python side already laid out for row-vector products `x W`
//! (`masi_model.model.fast.export_weights`), the decoder's linear maps folded as there. What
//! the network computes per step is computed here; what a forward pass computes once (the
//! input features of every series, the persistence skip, the residual rule's start) comes with
//! the call, so those have one implementation (torch's) and this kernel runs the recurrences.
//!
//! Shapes: B samples, T_h history steps, n series, F features per series and step, H the LSTM
//! size, O the output layer's values per series (2 coordinates, C logits or K factored scores).

mod coords;
mod decode;
mod feedback;
mod math;
mod skip;
mod steps;

use ndarray::{Array4, ArrayView3, ArrayView4};

use coords::Prepared;
use std::sync::Mutex;

pub use decode::{decode_factored, Rule};
pub use feedback::{Feedback, Residual};
pub use math::{cap_isa, isa, Isa};
pub use skip::Skip;

/// Decoded rows: states and their log-probabilities, row-major.
type Rows = (Vec<i64>, Vec<f32>);

/// What [`Network::forward_decoded`] returns: scores, states and their log-probabilities.
pub type Decoded = (Array4<f32>, ndarray::Array3<i64>, ndarray::Array3<f32>);

use crate::error::{filled, numpy_can_hold, shape_str, KernelError, KernelResult};
use skip::ChunkSkip;
use steps::Buffers;

/// Samples per unit of work: one 6-row product tile (measured against 8 and 12: the weights
/// read once per step and sample block, a chunk's context maps within L2), few enough that two
/// threads share a frame's egos evenly.
const CHUNK: usize = 6;

fn poisoned() -> KernelError {
    KernelError::Value("DA-RNN: a prediction thread failed".into())
}

/// An f32 matrix, given row-major and kept packed for the products (`math::pack`): the only
/// layout they read.
#[derive(Clone, Debug)]
pub struct Mat {
    pub rows: usize,
    pub cols: usize,
    packed: Vec<f32>,
}

impl Mat {
    /// `data` (rows x cols values, row by row), or a shape error naming `what`.
    pub fn new(data: Vec<f32>, rows: usize, cols: usize, what: &str) -> KernelResult<Self> {
        if rows.checked_mul(cols) != Some(data.len()) {
            return Err(KernelError::Shape(format!(
                "{what}: {} values for a {rows} x {cols} matrix",
                data.len()
            )));
        }
        let packed = math::pack(&data, rows, cols);
        Ok(Mat { rows, cols, packed })
    }

    fn shape(&self) -> [usize; 2] {
        [self.rows, self.cols]
    }

    /// The values, row by row.
    fn values(&self) -> Vec<f32> {
        math::unpack(&self.packed, self.rows, self.cols)
    }

    /// Rows `lo .. hi` as the right operand of a product.
    #[inline(always)]
    fn rows_of(&self, lo: usize, hi: usize) -> math::Packed<'_> {
        math::Packed {
            data: &self.packed,
            rows: self.rows,
            n: self.cols,
            lo,
            k: hi - lo,
        }
    }

    /// The whole matrix as the right operand of a product.
    #[inline(always)]
    fn operand(&self) -> math::Packed<'_> {
        self.rows_of(0, self.rows)
    }
}

/// The trained weights, every matrix (inputs, outputs) so that a row of inputs times it gives
/// a row of outputs.
#[derive(Clone, Debug)]
pub struct Weights {
    /// Input attention: W_e (2H, A_i), U_e (T_h F, A_i) with its bias (A_i), v_e (A_i).
    pub w_e: Mat,
    pub u_e: Mat,
    pub u_e_bias: Vec<f32>,
    pub v_e: Vec<f32>,
    /// Encoder LSTM: input (n F, 4H), recurrent (H, 4H) and the summed biases (4H).
    pub enc_ih: Mat,
    pub enc_hh: Mat,
    pub enc_bias: Vec<f32>,
    /// Temporal attention: U_d (H, A_t) with its bias, W_d (2H, A_t), v_d (A_t).
    pub u_d: Mat,
    pub u_d_bias: Vec<f32>,
    pub w_d: Mat,
    pub v_d: Vec<f32>,
    /// Folded decoder: previous output -> gates (n F, 4H), recurrent (H, 4H), what an encoder
    /// state brings to the gates and the output layer (H, 4H + n O) with its bias, and the
    /// decoder state -> output layer (H, n O).
    pub dec_prev: Mat,
    pub dec_hh: Mat,
    pub ctx: Mat,
    pub ctx_bias: Vec<f32>,
    pub out_d: Mat,
}

/// A DA-RNN ready to predict: its weights, sizes and the rule that feeds each step's output
/// back to the decoder.
#[derive(Debug)]
pub struct Network {
    w: Weights,
    feedback: Feedback,
    sizes: Sizes,
    fold: Option<Fold>,
}

/// The factored feedback folded into the decoder's input product. A series' fed-back input
/// is its marginals p (3m per-symbol values, then "impossible") times the vectors V (K, F),
/// and the gates get that times its rows W of `dec_prev` (F, 4H): p (V W). Each symbol's three
/// values sum to p(real) and p(impossible) = 1 - p(real), so p (V W) = sum_i p_i1 (M_i1 -
/// M_i0) + p_i2 (M_i2 - M_i0) + p(real) (sum_i M_i0 - M_imp) + M_imp with M = V W: 2m + 1
/// coefficients a series instead of F features (13 against 16 for QTC_C2 and masi's
/// embedding size), and no product p V. Equal up to float rounding; used where 2m + 1 < F.
#[derive(Debug)]
struct Fold {
    /// (n (2m + 1), 4H): each series' rows.
    coef: Mat,
    /// (4H): every series' M_imp, added to the gates.
    bias: Vec<f32>,
}

impl Fold {
    fn new(dec_prev: &Mat, vectors: &Mat, n: usize, f: usize) -> KernelResult<Option<Self>> {
        let (k, g) = (vectors.rows, dec_prev.cols);
        let m = (k - 1) / 3;
        let width = 2 * m + 1;
        if width >= f {
            return Ok(None);
        }
        let v = vectors.values();
        let mut data = vec![0.0f32; n * width * g];
        let mut bias = vec![0.0f32; g];
        let mut mj = vec![0.0f32; k * g];
        for j in 0..n {
            mj.fill(0.0);
            math::gemm_acc(&v, dec_prev.rows_of(j * f, (j + 1) * f), &mut mj);
            let row = |c: usize, col: usize| mj[c * g + col];
            let at = |r: usize, col: usize| (j * width + r) * g + col;
            for col in 0..g {
                let mut real = -row(k - 1, col);
                for i in 0..m {
                    data[at(i, col)] = row(3 * i + 1, col) - row(3 * i, col);
                    data[at(m + i, col)] = row(3 * i + 2, col) - row(3 * i, col);
                    real += row(3 * i, col);
                }
                data[at(2 * m, col)] = real;
                bias[col] += row(k - 1, col);
            }
        }
        Ok(Some(Fold {
            coef: Mat::new(data, n * width, g, "the folded feedback")?,
            bias,
        }))
    }
}

/// The sizes the weights imply.
#[derive(Clone, Copy, Debug)]
struct Sizes {
    history: usize,
    n: usize,
    features: usize,
    hidden: usize,
    outputs: usize,
}

fn expect(what: &str, got: &[usize], want: &[usize]) -> KernelResult<()> {
    if got == want {
        return Ok(());
    }
    Err(KernelError::Shape(format!(
        "{what} must have shape {}, got {}",
        shape_str(want),
        shape_str(got)
    )))
}

impl Network {
    /// Checks that the weights fit together (a [`KernelError::Shape`] naming the first that
    /// does not) and that the feedback rule fits the output layer.
    pub fn new(w: Weights, history: usize, n: usize, feedback: Feedback) -> KernelResult<Self> {
        let hidden = w.enc_hh.rows;
        let features = w.enc_ih.rows / n.max(1);
        if history.checked_mul(features.max(1)).is_none() {
            return Err(KernelError::Shape(format!(
                "weights: history {history} is longer than any input"
            )));
        }
        if n == 0 || history < 2 || hidden == 0 || features == 0 || features * n != w.enc_ih.rows {
            return Err(KernelError::Shape(format!(
                "weights: n_series {n}, history {history} and enc_ih {} do not fit",
                shape_str(&w.enc_ih.shape())
            )));
        }
        let g = 4 * hidden;
        let no = w.out_d.cols;
        if no == 0 || !no.is_multiple_of(n) {
            return Err(KernelError::Shape(format!(
                "out_d's {no} columns are not a positive multiple of n_series {n}"
            )));
        }
        let (ai, at) = (w.u_e.cols, w.u_d.cols);
        if ai == 0 || at == 0 {
            // no attention at all, and nothing in the weights then bounds the history a
            // chunk copies (an input of 2^36 broadcast steps aborted the process)
            return Err(KernelError::Shape(format!(
                "weights: the attention sizes must be >= 1, got u_e {} and u_d {}",
                shape_str(&w.u_e.shape()),
                shape_str(&w.u_d.shape())
            )));
        }
        expect("w_e", &w.w_e.shape(), &[2 * hidden, ai])?;
        expect("u_e", &w.u_e.shape(), &[history * features, ai])?;
        expect("u_e_bias", &[w.u_e_bias.len()], &[ai])?;
        expect("v_e", &[w.v_e.len()], &[ai])?;
        expect("enc_hh", &w.enc_hh.shape(), &[hidden, g])?;
        expect("enc_bias", &[w.enc_bias.len()], &[g])?;
        expect("u_d", &w.u_d.shape(), &[hidden, at])?;
        expect("u_d_bias", &[w.u_d_bias.len()], &[at])?;
        expect("w_d", &w.w_d.shape(), &[2 * hidden, at])?;
        expect("v_d", &[w.v_d.len()], &[at])?;
        expect("dec_prev", &w.dec_prev.shape(), &[n * features, g])?;
        expect("dec_hh", &w.dec_hh.shape(), &[hidden, g])?;
        expect("ctx", &w.ctx.shape(), &[hidden, g + no])?;
        expect("ctx_bias", &[w.ctx_bias.len()], &[g + no])?;
        expect("out_d", &w.out_d.shape(), &[hidden, no])?;
        let sizes = Sizes {
            history,
            n,
            features,
            hidden,
            outputs: no / n,
        };
        feedback.check(sizes.features, sizes.outputs)?;
        let fold = match &feedback {
            Feedback::Factored { vectors } => Fold::new(&w.dec_prev, vectors, n, features)?,
            _ => None,
        };
        Ok(Network {
            w,
            feedback,
            sizes,
            fold,
        })
    }

    /// Values per series and step of [`Network::forward`]'s output: 2 positions for
    /// coordinates, else the output layer's size.
    pub fn out_dim(&self) -> usize {
        self.feedback.out_dim(self.sizes.outputs)
    }

    /// Predict `future` steps of every series of `feats` (B, T_h, n, F).
    ///
    /// `skip` is added to the output layer: dense (B, S, n, O), step t adds `skip[:, min(t, S -
    /// 1)]` (S = 1: the persistence skip, the same at every step; S = `future`: one per step,
    /// the velocity skip), or the same values as rows of tables ([`Skip::Rows`]);
    /// `start` = (position, velocity), each (B, n, 2), is where the coordinates' residual rule
    /// starts (each series' last position and velocity). Returns (B, future, n, out_dim): the
    /// positions for coordinates, else the output layer (skip included).
    pub fn forward(
        &self,
        feats: ArrayView4<f32>,
        skip: Option<Skip>,
        start: Option<(ArrayView3<f32>, ArrayView3<f32>)>,
        future: usize,
    ) -> KernelResult<Array4<f32>> {
        Ok(self.run(feats, skip, start, future, None)?.0)
    }

    /// [`Network::forward`] of a factored QTC output, each chunk's scores then decoded by
    /// `rule` on the thread that made them, while they are in its cache ([`decode_factored`]'s
    /// rule and bits): (scores (B, future, n, K), states (B, future, n), their log p).
    pub fn forward_decoded(
        &self,
        feats: ArrayView4<f32>,
        skip: Option<Skip>,
        future: usize,
        rule: Rule,
    ) -> KernelResult<Decoded> {
        if !matches!(self.feedback, Feedback::Factored { .. }) || self.sizes.outputs > 19 {
            return Err(KernelError::Value(
                "forward_decoded is for a factored QTC output of at most 6 symbols".into(),
            ));
        }
        let (scores, decoded) = self.run(feats, skip, None, future, Some(rule))?;
        let (states, log_p) = decoded.unwrap_or_default();
        let dim = (scores.shape()[0], future, self.sizes.n);
        let shape = |e: ndarray::ShapeError| KernelError::Shape(e.to_string());
        Ok((
            scores,
            ndarray::Array3::from_shape_vec(dim, states).map_err(shape)?,
            ndarray::Array3::from_shape_vec(dim, log_p).map_err(shape)?,
        ))
    }

    /// The batch in chunks over the threads; with `decode`, each chunk's rows decoded too.
    fn run(
        &self,
        feats: ArrayView4<f32>,
        skip: Option<Skip>,
        start: Option<(ArrayView3<f32>, ArrayView3<f32>)>,
        future: usize,
        decode: Option<Rule>,
    ) -> KernelResult<(Array4<f32>, Option<Rows>)> {
        let sz = self.sizes;
        let b = feats.shape()[0];
        expect("feats", feats.shape(), &[b, sz.history, sz.n, sz.features])?;
        if let Some(skip) = &skip {
            skip.check(b, sz, future)?;
        }
        if let Some((pos, vel)) = &start {
            expect("start", pos.shape(), &[b, sz.n, 2])?;
            expect("velocity", vel.shape(), &[b, sz.n, 2])?;
        }
        self.feedback.check_start(start.is_some())?;
        if future == 0 {
            return Err(KernelError::Value("future must be >= 1".into()));
        }
        let d = self.out_dim();
        // before any work: an empty batch has no values for `filled` to refuse (8 bytes: the
        // decoded states' int64 too)
        let what = format!("future = {future} steps: the predictions");
        numpy_can_hold(&[b, future, sz.n, d], 8, &what)?;
        let rows = b.checked_mul(future).and_then(|v| v.checked_mul(sz.n));
        let mut out = filled(
            rows.and_then(|r| r.checked_mul(d)),
            0.0f32,
            "DA-RNN predictions",
        )?;
        let (mut states, mut log_p) = match decode {
            Some(_) => (
                filled(rows, 0i64, "decoded states")?,
                filled(rows, 0.0f32, "decoded log-probabilities")?,
            ),
            None => (Vec::new(), Vec::new()),
        };
        // Chunks of CHUNK samples from a shared queue, taken by the calling thread and by
        // helpers it starts: a helper that starts late (a sleeping core of a VM can take
        // milliseconds to wake) leaves its share to the caller instead of stalling it, as a
        // blocking thread pool would. A batch of one chunk stays on the calling thread.
        let per = future * sz.n;
        if per * d > 0 && b > 0 {
            // without decoding the states' chunks are empty (chunks of an empty slice)
            let step = if decode.is_some() { CHUNK * per } else { 1 };
            let parts = out
                .chunks_mut(CHUNK * per * d)
                .zip(
                    states
                        .chunks_mut(step)
                        .chain(std::iter::repeat_with(|| &mut [][..])),
                )
                .zip(
                    log_p
                        .chunks_mut(step)
                        .chain(std::iter::repeat_with(|| &mut [][..])),
                );
            let queue = Mutex::new(parts.enumerate());
            let work = || -> KernelResult<()> {
                loop {
                    let next = queue.lock().map_err(|_| poisoned())?.next();
                    let Some((i, ((part, st), lp))) = next else {
                        return Ok(());
                    };
                    let (lo, hi) = (i * CHUNK, (i * CHUNK + CHUNK).min(b));
                    let chunk = Chunk::gather(feats, skip.as_ref(), start, lo, hi)?;
                    self.run_chunk(chunk, future, part)?;
                    if let Some(rule) = decode {
                        decode::decode_block(st, lp, part, d, rule);
                    }
                }
            };
            let helpers = (rayon::current_num_threads().max(1) - 1).min(b.div_ceil(CHUNK) - 1);
            std::thread::scope(|scope| {
                let handles: Vec<_> = (0..helpers).map(|_| scope.spawn(work)).collect();
                let mine = work();
                handles
                    .into_iter()
                    .map(|h| h.join().unwrap_or_else(|_| Err(poisoned())))
                    .chain(std::iter::once(mine))
                    .collect::<KernelResult<Vec<()>>>()
            })?;
        }
        let scores = Array4::from_shape_vec((b, future, sz.n, d), out)
            .map_err(|e| KernelError::Shape(e.to_string()))?;
        Ok((scores, decode.map(|_| (states, log_p))))
    }

    /// F^ts from coordinates `x` (B, T_h, n, 2) and their `mask` (B, T_h, n): the inputs made
    /// as `masi_model.model.motion` makes them (`coords`), [`Network::forward`], and the
    /// positions turned back from the heading frame. Returns (B, future, n, 2).
    pub fn forward_coords(
        &self,
        x: ArrayView4<f32>,
        mask: ArrayView3<bool>,
        future: usize,
    ) -> KernelResult<Array4<f32>> {
        let Feedback::Coords {
            motion, heading, ..
        } = self.feedback
        else {
            return Err(KernelError::Value(
                "forward_coords is for coordinates (F^ts)".into(),
            ));
        };
        let (b, th, n) = (x.shape()[0], self.sizes.history, self.sizes.n);
        expect("x", x.shape(), &[b, th, n, 2])?;
        expect("mask", mask.shape(), &[b, th, n])?;
        let Prepared {
            feats,
            start,
            velocity,
            rotation,
        } = coords::prepare(x, mask, heading, motion);
        let start = Some((start.view(), velocity.view()));
        let mut preds = self.forward(feats.view(), None, start, future)?;
        if let Some(rot) = rotation {
            coords::rotate_back(preds.view_mut(), &rot);
        }
        Ok(preds)
    }

    /// One chunk's predictions (b, future, n, out_dim) into `preds` in C order, with the step
    /// loop compiled for AVX-512 or AVX2 and FMA where the CPU has them ([`math::isa`]: the
    /// same operations, wider and fused in one instruction).
    fn run_chunk(&self, input: Chunk, future: usize, preds: &mut [f32]) -> KernelResult<()> {
        #[cfg(target_arch = "x86_64")]
        match math::isa() {
            // SAFETY: the CPU has AVX-512F, AVX2 and FMA, the function's features.
            math::Isa::Avx512 => return unsafe { self.run_chunk_avx512(input, future, preds) },
            // SAFETY: the CPU has AVX2 and FMA, the features the function is compiled for.
            math::Isa::Avx2 => return unsafe { self.run_chunk_avx2(input, future, preds) },
            math::Isa::Plain => {}
        }
        self.chunk_body(input, future, preds)
    }

    /// The step loop with 512-bit vectors: the element-wise loops (LSTM cell, attention's
    /// tanh, the feedback) do twice as many lanes an instruction, each lane as before.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn run_chunk_avx512(
        &self,
        input: Chunk,
        future: usize,
        preds: &mut [f32],
    ) -> KernelResult<()> {
        self.chunk_body(input, future, preds)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_chunk_avx2(
        &self,
        input: Chunk,
        future: usize,
        preds: &mut [f32],
    ) -> KernelResult<()> {
        self.chunk_body(input, future, preds)
    }

    /// The encoder, then the decoder rolled forward (sizes checked by `forward`).
    #[inline(always)]
    fn chunk_body(&self, input: Chunk, future: usize, preds: &mut [f32]) -> KernelResult<()> {
        let sz = self.sizes;
        let (b, n, f, th) = (input.b, sz.n, sz.features, sz.history);
        let (w, h, g) = (&self.w, sz.hidden, 4 * sz.hidden);
        let mut buf = Buffers::new(b, n, f, h, sz.outputs, th, [w.u_e.cols, w.u_d.cols]);
        let enc = self.encode(&input, &mut buf);
        // what every encoder state brings to the attention scores and to the context maps
        let uh = steps::affine(&enc, &w.u_d, &w.u_d_bias);
        let maps = steps::affine(&enc, &w.ctx, &w.ctx_bias);
        // y_0: the last observed value of every series
        let step = n * f;
        let mut prev: Vec<f32> = (0..b)
            .flat_map(|i| input.feats[(i * th + th - 1) * step..(i * th + th) * step].iter())
            .copied()
            .collect();
        let mut state = self.feedback.start(input.start, b, n);
        buf.reset();
        let co = g + n * sz.outputs;
        for t in 0..future {
            let state_now = (&buf.h[..], &buf.s[..]);
            steps::attention(
                state_now,
                &w.w_d,
                &uh,
                &w.v_d,
                &mut buf.q_dec,
                &mut buf.beta,
            );
            steps::weighted_rows(&buf.beta, th, &maps, &mut buf.ctx);
            for i in 0..b {
                buf.gates[i * g..(i + 1) * g].copy_from_slice(&buf.ctx[i * co..i * co + g]);
                let out = &mut buf.out[i * n * sz.outputs..(i + 1) * n * sz.outputs];
                out.copy_from_slice(&buf.ctx[i * co + g..(i + 1) * co]);
            }
            match &self.fold {
                // from the second step on, prev holds the fold's coefficients
                Some(fold) if t > 0 => {
                    steps::mul_add(&prev[..b * fold.coef.rows], &fold.coef, &mut buf.gates);
                    for row in buf.gates.chunks_exact_mut(g) {
                        for (x, &c) in row.iter_mut().zip(&fold.bias) {
                            *x += c;
                        }
                    }
                }
                _ => steps::mul_add(&prev, &w.dec_prev, &mut buf.gates),
            }
            steps::mul_add(&buf.h, &w.dec_hh, &mut buf.gates);
            steps::lstm_update(&buf.gates, &mut buf.h, &mut buf.s, h);
            steps::mul_add(&buf.h, &w.out_d, &mut buf.out);
            if let Some(skip) = &input.skip {
                skip.add_step(t, n, sz.outputs, &mut buf.out);
            }
            self.feedback.apply(
                &buf.out,
                &mut state,
                &mut prev,
                preds,
                (t, future, n),
                self.fold.is_some(),
            )?;
        }
        Ok(())
    }

    /// The encoder states (b T_h, H) of a chunk, row i T_h + t (Qin et al. eqs. 8-11).
    #[inline(always)]
    fn encode(&self, input: &Chunk, buf: &mut Buffers) -> Vec<f32> {
        let sz = self.sizes;
        let (b, n, f, th, h) = (input.b, sz.n, sz.features, sz.history, sz.hidden);
        let w = &self.w;
        // x^k: the whole history of series k, row i n + k
        let mut series = vec![0.0f32; b * n * th * f];
        for i in 0..b {
            for t in 0..th {
                for k in 0..n {
                    let src = ((i * th + t) * n + k) * f;
                    let dst = ((i * n + k) * th + t) * f;
                    series[dst..dst + f].copy_from_slice(&input.feats[src..src + f]);
                }
            }
        }
        let ux = steps::affine(&series, &w.u_e, &w.u_e_bias);
        let mut enc = vec![0.0f32; b * th * h];
        for t in 0..th {
            let state = (&buf.h[..], &buf.s[..]);
            steps::attention(state, &w.w_e, &ux, &w.v_e, &mut buf.q_enc, &mut buf.alpha);
            for i in 0..b {
                for k in 0..n {
                    let a = buf.alpha[i * n + k];
                    let src = ((i * th + t) * n + k) * f;
                    for j in 0..f {
                        buf.x_tilde[(i * n + k) * f + j] = a * input.feats[src + j];
                    }
                }
            }
            for i in 0..b {
                buf.gates[i * 4 * h..(i + 1) * 4 * h].copy_from_slice(&w.enc_bias);
            }
            steps::mul_add(&buf.x_tilde, &w.enc_ih, &mut buf.gates);
            steps::mul_add(&buf.h, &w.enc_hh, &mut buf.gates);
            steps::lstm_update(&buf.gates, &mut buf.h, &mut buf.s, h);
            for i in 0..b {
                enc[(i * th + t) * h..(i * th + t + 1) * h]
                    .copy_from_slice(&buf.h[i * h..(i + 1) * h]);
            }
        }
        enc
    }
}

/// One chunk's inputs in C order: feats (b, T_h, n, F), its skip, start (b, n, 2) x 2.
struct Chunk<'a> {
    b: usize,
    feats: Vec<f32>,
    skip: Option<ChunkSkip<'a>>,
    start: Option<(Vec<f32>, Vec<f32>)>,
}

impl<'a> Chunk<'a> {
    fn gather(
        feats: ArrayView4<f32>,
        skip: Option<&'a Skip>,
        start: Option<(ArrayView3<f32>, ArrayView3<f32>)>,
        lo: usize,
        hi: usize,
    ) -> KernelResult<Chunk<'a>> {
        let rows = |a: ArrayView3<f32>| copy(a.slice(ndarray::s![lo..hi, .., ..]));
        Ok(Chunk {
            b: hi - lo,
            feats: copy(feats.slice(ndarray::s![lo..hi, .., .., ..])),
            skip: skip.map(|k| k.chunk(lo, hi)).transpose()?,
            start: start.map(|(p, v)| (rows(p), rows(v))),
        })
    }
}

/// A view's values in C order: one copy where they are contiguous (the batch's rows always
/// are when the batch is), element by element otherwise.
fn copy<D: ndarray::Dimension>(a: ndarray::ArrayView<f32, D>) -> Vec<f32> {
    match a.as_slice() {
        Some(values) => values.to_vec(),
        None => a.iter().copied().collect(),
    }
}

#[cfg(test)]
mod tests;
