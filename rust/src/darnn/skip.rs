//! What the QTC frameworks' skips add to the output layer at each decoder step, given either
//! dense (B, S, n, O) or as rows of tables picked by QTC states: the stream's path, where no
//! (B, T_f, n, O) array is made and each step reads the rows it adds.

use ndarray::{ArrayView3, ArrayView4};

use super::{expect, Sizes};
use crate::error::{KernelError, KernelResult};

/// A skip as the caller gives it.
pub enum Skip<'a> {
    /// (B, S, n, O) values, S = 1 (the same at every step) or `future` (one per step).
    Dense(ArrayView4<'a, f32>),
    /// One or two parts, each a table (its values row-major, borrowed, and its number of
    /// columns, O) and states (B, S, n) with S = 1 or `future`: step t adds, per sample and
    /// series, the part's table row of its state at step min(t, S - 1); two parts' rows are
    /// summed first (first + second), as the dense array of their sum would hold them.
    Rows(Vec<(&'a [f32], usize, ArrayView3<'a, i64>)>),
}

impl Skip<'_> {
    /// Shapes (B samples, `future` steps), table sizes and every state's range.
    pub(super) fn check(&self, b: usize, sz: Sizes, future: usize) -> KernelResult<()> {
        let steps_ok = |steps: usize| -> KernelResult<()> {
            if steps == 1 || steps == future {
                return Ok(());
            }
            Err(KernelError::Shape(format!(
                "skip must have 1 or future = {future} steps, got {steps}"
            )))
        };
        match self {
            Skip::Dense(skip) => {
                steps_ok(skip.shape()[1])?;
                expect(
                    "skip",
                    skip.shape(),
                    &[b, skip.shape()[1], sz.n, sz.outputs],
                )
            }
            Skip::Rows(parts) => {
                if parts.is_empty() || parts.len() > 2 {
                    return Err(KernelError::Value(format!(
                        "skip_rows must have 1 or 2 parts, got {}",
                        parts.len()
                    )));
                }
                for (table, cols, states) in parts {
                    steps_ok(states.shape()[1])?;
                    expect(
                        "skip_rows states",
                        states.shape(),
                        &[b, states.shape()[1], sz.n],
                    )?;
                    if *cols != sz.outputs || table.is_empty() {
                        return Err(KernelError::Shape(format!(
                            "skip_rows tables must have {} columns and a row, got {} values \
                             in {cols} columns",
                            sz.outputs,
                            table.len()
                        )));
                    }
                    let rows = (table.len() / sz.outputs) as i64;
                    if let Some(bad) = states.iter().find(|&&s| s < 0 || s >= rows) {
                        return Err(KernelError::Value(format!(
                            "skip_rows states must be in [0, {rows}), got {bad}"
                        )));
                    }
                }
                Ok(())
            }
        }
    }

    /// Samples `lo..hi`, in C order. The states are checked again on their copy, the one the
    /// steps index: the caller's array is read without the GIL, and another Python thread
    /// may have written it since [`Skip::check`] (an index out of the table panicked).
    pub(super) fn chunk(&self, lo: usize, hi: usize) -> KernelResult<ChunkSkip<'_>> {
        let rows = |k: ArrayView4<f32>| super::copy(k.slice(ndarray::s![lo..hi, .., .., ..]));
        Ok(match self {
            Skip::Dense(k) => ChunkSkip::Dense(rows(*k), k.shape()[1]),
            Skip::Rows(parts) => {
                let mut out = Vec::with_capacity(parts.len());
                for (table, cols, states) in parts {
                    let s: Vec<i64> = states
                        .slice(ndarray::s![lo..hi, .., ..])
                        .iter()
                        .copied()
                        .collect();
                    let rows = (table.len() / (*cols).max(1)) as i64;
                    if s.iter().any(|&v| v < 0 || v >= rows) {
                        return Err(KernelError::Value(
                            "skip_rows states changed during the call (another thread wrote \
                             them): out of the table"
                                .into(),
                        ));
                    }
                    out.push((*table, s, states.shape()[1]));
                }
                ChunkSkip::Rows(out)
            }
        })
    }
}

/// One chunk's skip: dense values (b, S, n, O) with S, or per part (table, states (b, S, n),
/// S).
pub(super) enum ChunkSkip<'a> {
    Dense(Vec<f32>, usize),
    Rows(Vec<(&'a [f32], Vec<i64>, usize)>),
}

impl ChunkSkip<'_> {
    /// Step t's skip into `out` (b, n, O).
    #[inline(always)]
    pub(super) fn add_step(&self, t: usize, n: usize, o: usize, out: &mut [f32]) {
        match self {
            ChunkSkip::Dense(skip, len) => {
                // sample i's rows of step t: (i S + min(t, S - 1)) n O onwards
                let (per, at) = (n * o, t.min(len - 1));
                for (i, out) in out.chunks_mut(per).enumerate() {
                    let row = &skip[(i * len + at) * per..(i * len + at + 1) * per];
                    for (v, s) in out.iter_mut().zip(row) {
                        *v += s;
                    }
                }
            }
            ChunkSkip::Rows(parts) => {
                let row = |p: usize, r: usize| {
                    let (table, states, len) = &parts[p];
                    let (i, k) = (r / n, r % n);
                    let s = states[(i * len + t.min(len - 1)) * n + k] as usize;
                    &table[s * o..(s + 1) * o]
                };
                for (r, out) in out.chunks_exact_mut(o).enumerate() {
                    let first = row(0, r);
                    if parts.len() == 1 {
                        for (v, a) in out.iter_mut().zip(first) {
                            *v += a;
                        }
                    } else {
                        for ((v, a), b) in out.iter_mut().zip(first).zip(row(1, r)) {
                            *v += a + b;
                        }
                    }
                }
            }
        }
    }
}
