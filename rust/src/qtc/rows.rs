//! The vectorised hot loop: tracks as struct-of-arrays, one step's span of pairs (k, l) as
//! dictionary indices (SSE2 or AVX2, the few open pairs then by the exact scalar path), and a
//! step's N x N block (the upper triangle computed, the lower one mirrored).

use ndarray::ArrayView3;

use super::symbols::{is_present, pair_code, pair_code_zero, settled, Motion};
use super::QtcParams;

/// Tracks in struct-of-arrays form, one row of N per step: positions, the motion into each
/// step (t >= 1) and whether the agent misses a point at t-1 or t.
pub(super) struct Soa {
    pub(super) n: usize,
    x: Vec<f64>,
    y: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    speed: Vec<f64>,
    pub(super) missing: Vec<bool>,
}

impl Soa {
    pub(super) fn new(tracks: ArrayView3<f64>) -> Soa {
        let (t_len, n, _) = tracks.dim();
        let len = t_len * n;
        let mut x = Vec::with_capacity(len);
        let mut y = Vec::with_capacity(len);
        for step in tracks.outer_iter() {
            for agent in step.outer_iter() {
                x.push(agent[0]);
                y.push(agent[1]);
            }
        }
        let (mut vx, mut vy, mut speed) = (vec![0.0; len], vec![0.0; len], vec![0.0; len]);
        let mut missing = vec![true; len];
        for i in n..len {
            let m = Motion::new([x[i - n], y[i - n]], [x[i], y[i]]);
            vx[i] = m.vx;
            vy[i] = m.vy;
            speed[i] = m.speed;
            missing[i] = !(is_present([x[i - n], y[i - n]]) && is_present([x[i], y[i]]));
        }
        Soa {
            n,
            x,
            y,
            vx,
            vy,
            speed,
            missing,
        }
    }

    /// Motion of agent `i` into step `t >= 1`.
    #[inline(always)]
    pub(super) fn motion(&self, t: usize, i: usize) -> Motion {
        let (a, b) = ((t - 1) * self.n + i, t * self.n + i);
        Motion {
            x0: self.x[a],
            y0: self.y[a],
            x1: self.x[b],
            y1: self.y[b],
            vx: self.vx[b],
            vy: self.vy[b],
            speed: self.speed[b],
        }
    }
}

/// One step's agents as struct-of-arrays slices of length N (motion from t-1 to t).
pub(super) struct StepView<'a> {
    x0: &'a [f64],
    y0: &'a [f64],
    x1: &'a [f64],
    y1: &'a [f64],
    vx: &'a [f64],
    vy: &'a [f64],
    speed: &'a [f64],
    missing: &'a [bool],
}

impl StepView<'_> {
    #[inline(always)]
    fn motion(&self, i: usize) -> Motion {
        Motion {
            x0: self.x0[i],
            y0: self.y0[i],
            x1: self.x1[i],
            y1: self.y1[i],
            vx: self.vx[i],
            vy: self.vy[i],
            speed: self.speed[i],
        }
    }
}

impl Soa {
    /// The agents of step `t >= 1`.
    pub(super) fn step(&self, t: usize) -> StepView<'_> {
        let (prev, cur) = ((t - 1) * self.n..t * self.n, t * self.n..(t + 1) * self.n);
        StepView {
            x0: &self.x[prev.clone()],
            y0: &self.y[prev],
            x1: &self.x[cur.clone()],
            y1: &self.y[cur.clone()],
            vx: &self.vx[cur.clone()],
            vy: &self.vy[cur.clone()],
            speed: &self.speed[cur.clone()],
            missing: &self.missing[cur],
        }
    }
}

/// The hot loop: indices of the pairs (k, l), l in lo..hi, into `out[..hi - lo]`, with
/// `flags[j] = 1` where the pair needs the exact scalar path (an open q6, or a near-tie of
/// the `ZERO` shortcuts). No calls, no branches that matter: it vectorises.
#[inline(always)]
fn span_body<const M: usize, const PAPER: bool, const ZERO: bool>(
    s: &StepView,
    k: usize,
    lo: usize,
    hi: usize,
    p: &QtcParams,
    out: &mut [u16],
    flags: &mut [u8],
) -> bool {
    let impossible = 3u16.pow(M as u32);
    let km = s.motion(k);
    let k_missing = s.missing[k];
    let len = hi - lo;
    let (x0, y0, x1, y1) = (&s.x0[lo..hi], &s.y0[lo..hi], &s.x1[lo..hi], &s.y1[lo..hi]);
    let (vx, vy, speed) = (&s.vx[lo..hi], &s.vy[lo..hi], &s.speed[lo..hi]);
    let missing = &s.missing[lo..hi];
    let (out, flags) = (&mut out[..len], &mut flags[..len]);
    let mut any = false;
    for j in 0..len {
        let lm = Motion {
            x0: x0[j],
            y0: y0[j],
            x1: x1[j],
            y1: y1[j],
            vx: vx[j],
            vy: vy[j],
            speed: speed[j],
        };
        let (code, open) = if ZERO {
            pair_code_zero::<M, PAPER>(&km, &lm, p.angle_threshold)
        } else {
            pair_code::<M, PAPER>(&km, &lm, p.threshold, p.angle_threshold)
        };
        let gone = k_missing | missing[j] | (lo + j == k);
        // code is an integer in 0..3^M: adding 2^52 puts it in the low mantissa bits, an
        // exact conversion that vectorises (unlike the saturating `as` cast).
        let idx = (code + TWO_POW_52).to_bits() as u16;
        out[j] = if gone { impossible } else { idx };
        let open = open & !gone;
        flags[j] = open as u8;
        any |= open;
    }
    any
}

const TWO_POW_52: f64 = 4_503_599_627_370_496.0;

/// [`span_body`] compiled for AVX2 (4 f64 lanes instead of SSE2's 2). Bit-identical: the
/// same IEEE operations, no FMA contraction (Rust never fuses a*b + c on its own).
///
/// # Safety
/// The CPU must support AVX2 (callers check [`has_avx2`] at run time). The body is safe code;
/// only the target feature makes the call unsafe.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn span_avx2<const M: usize, const PAPER: bool, const ZERO: bool>(
    s: &StepView,
    k: usize,
    lo: usize,
    hi: usize,
    p: &QtcParams,
    out: &mut [u16],
    flags: &mut [u8],
) -> bool {
    span_body::<M, PAPER, ZERO>(s, k, lo, hi, p, out, flags)
}

pub(super) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Indices of the pairs (k, l), l in lo..hi, at one step into `out[..hi - lo]`, q6 settled.
/// `out` and `flags` must hold at least hi - lo values.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn span_indices<const M: usize, const PAPER: bool>(
    s: &StepView,
    k: usize,
    lo: usize,
    hi: usize,
    p: &QtcParams,
    avx2: bool,
    out: &mut [u16],
    flags: &mut [u8],
) {
    let zero = p.threshold == 0.0;
    #[cfg(target_arch = "x86_64")]
    let any = if avx2 {
        // SAFETY: `avx2` is only true when `has_avx2()` detected the feature at run time.
        unsafe {
            if zero {
                span_avx2::<M, PAPER, true>(s, k, lo, hi, p, out, flags)
            } else {
                span_avx2::<M, PAPER, false>(s, k, lo, hi, p, out, flags)
            }
        }
    } else if zero {
        span_body::<M, PAPER, true>(s, k, lo, hi, p, out, flags)
    } else {
        span_body::<M, PAPER, false>(s, k, lo, hi, p, out, flags)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let any = {
        let _ = avx2;
        if zero {
            span_body::<M, PAPER, true>(s, k, lo, hi, p, out, flags)
        } else {
            span_body::<M, PAPER, false>(s, k, lo, hi, p, out, flags)
        }
    };
    if !any {
        return;
    }
    // The few pairs left open: the exact scalar path, as the reference computes them.
    let km = s.motion(k);
    for (j, (o, &f)) in out[..hi - lo].iter_mut().zip(&flags[..hi - lo]).enumerate() {
        if f != 0 {
            *o = settled::<M, PAPER>(&km, &s.motion(lo + j), p);
        }
    }
}

/// Side of the square tiles in which the mirrored lower triangle is transposed.
const MIRROR_TILE: usize = 32;

/// The N x N index block of step t >= 1: the upper triangle row by row, the lower one as the
/// mirrored states, transposed tile by tile (cache-sized).
#[allow(clippy::too_many_arguments)]
pub(super) fn step_block<const M: usize, const PAPER: bool>(
    s: &StepView,
    n: usize,
    p: &QtcParams,
    avx2: bool,
    mirror: &[u16],
    flags: &mut [u8],
    block: &mut [u16],
) {
    let impossible = 3u16.pow(M as u32);
    for k in 0..n {
        let row = &mut block[k * n..(k + 1) * n];
        row[k] = impossible;
        span_indices::<M, PAPER>(s, k, k + 1, n, p, avx2, &mut row[k + 1..], flags);
    }
    for kb in (0..n).step_by(MIRROR_TILE) {
        for lb in (kb..n).step_by(MIRROR_TILE) {
            for l in lb..(lb + MIRROR_TILE).min(n) {
                for k in kb..(kb + MIRROR_TILE).min(l) {
                    block[l * n + k] = mirror[block[k * n + l] as usize];
                }
            }
        }
    }
}
