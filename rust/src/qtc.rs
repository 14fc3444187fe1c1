//! QTC_C double-cross relations (QTC_B, QTC_C1, QTC_C2, and QTC_BC through [`crate::bc`])
//! between pairs of 2-D tracks.
//!
//! Every kernel works on ndarray views of shape (T, N, 2) and knows nothing of Python.
//! Geometry follows the definitions in the README ("QTC definitions"); norms use
//! `sqrt(x*x + y*y)` and angles `atan2` so that the pure-Python reference (which uses the
//! same libm calls) agrees bit for bit.

use ndarray::{
    Array2, Array3, Array4, ArrayD, ArrayView1, ArrayView2, ArrayView3, ArrayViewD, Axis, Zip,
};
use rayon::prelude::*;

use crate::error::{shaped, KernelError, KernelResult};

/// Symbol value of the "impossible" state (the paper's choice: a value outside {-1, 0, +1}).
pub const IMPOSSIBLE: i8 = 10;

/// Which QTC calculus: the first 2, 4 or 6 symbols, or QTC_BC (see [`crate::bc`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    B,
    C1,
    C2,
    /// C1 states within `distance_threshold`, their B part beyond (QSRlib's `qtcbcs`).
    BC,
}

impl Variant {
    /// Number of symbols m.
    pub fn symbols(self) -> usize {
        match self {
            Variant::B => 2,
            Variant::C1 | Variant::BC => 4,
            Variant::C2 => 6,
        }
    }

    /// Number of real states, 3^m (9 + 81 for BC); the impossible state has this index.
    pub fn real_states(self) -> u16 {
        match self {
            Variant::BC => crate::bc::IMPOSSIBLE_INDEX,
            _ => 3u16.pow(self.symbols() as u32),
        }
    }

    /// Dictionary size: 3^m real states plus the impossible one.
    pub fn dictionary_size(self) -> u16 {
        self.real_states() + 1
    }

    /// The name the Python API uses: "b", "c1", "c2" or "bc".
    pub fn name(self) -> &'static str {
        match self {
            Variant::B => "b",
            Variant::C1 => "c1",
            Variant::C2 => "c2",
            Variant::BC => "bc",
        }
    }

    pub fn from_symbols(m: usize) -> Option<Variant> {
        match m {
            2 => Some(Variant::B),
            4 => Some(Variant::C1),
            6 => Some(Variant::C2),
            _ => None,
        }
    }
}

/// How q1/q2 (towards/away) are measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Definition {
    /// The seed paper: compare d(k0, l1) with d(k1, l1).
    Paper,
    /// STRANDS QSRlib `qtccs`: project v_k on the line k0 -> l0 drawn at t-1.
    Qsrlib,
}

/// Parameters of one encoding.
#[derive(Clone, Copy, Debug)]
pub struct QtcParams {
    pub variant: Variant,
    pub definition: Definition,
    /// Distances / displacements within this many metres count as 0.
    pub threshold: f64,
    /// Angle differences (radians) within this count as 0 in q6.
    pub angle_threshold: f64,
    /// QTC_BC only: pairs farther apart than this at t get their QTC_B state.
    pub distance_threshold: f64,
}

#[inline(always)]
fn norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// -1, 0 or +1 for `value`, 0 when |value| <= threshold (NaN gives 0).
#[inline(always)]
fn sign_within(value: f64, threshold: f64) -> i8 {
    if value > threshold {
        1
    } else if value < -threshold {
        -1
    } else {
        0
    }
}

/// The motion of one agent from t-1 to t.
#[derive(Clone, Copy, Debug)]
struct Motion {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
    vx: f64,
    vy: f64,
    speed: f64,
}

impl Motion {
    #[inline(always)]
    fn new(p0: [f64; 2], p1: [f64; 2]) -> Motion {
        let (vx, vy) = (p1[0] - p0[0], p1[1] - p0[1]);
        Motion {
            x0: p0[0],
            y0: p0[1],
            x1: p1[0],
            y1: p1[1],
            vx,
            vy,
            speed: norm(vx, vy),
        }
    }
}

/// Below this relative gap between the cosines of theta_k and theta_l, q6 is decided by the
/// literal `atan2` comparison instead of the cosine shortcut (see [`symbols`]).
const ANGLE_MARGIN: f64 = 1e-9;
/// The cosine shortcut is only used while every factor is far from under/overflow.
const SAFE_LO: f64 = 1e-90;
const SAFE_HI: f64 = 1e90;

#[inline(always)]
fn safe(v: f64) -> bool {
    (v > SAFE_LO) & (v < SAFE_HI)
}

/// q6 by its definition: sign of theta_k - theta_l, each the angle in [0, pi] between the
/// agent's move and the line to the other agent's position at t-1.
#[inline(never)]
fn angle_symbol(k: &Motion, l: &Motion, angle_threshold: f64) -> i8 {
    let (dx, dy) = (l.x0 - k.x0, l.y0 - k.y0);
    let (ex, ey) = (k.x0 - l.x0, k.y0 - l.y0);
    let theta_k = (k.vx * dy - k.vy * dx).abs().atan2(k.vx * dx + k.vy * dy);
    let theta_l = (l.vx * ey - l.vy * ex).abs().atan2(l.vx * ex + l.vy * ey);
    sign_within(theta_k - theta_l, angle_threshold)
}

/// State of k against l, both present: its dictionary index (as an exact f64) and whether q6
/// (M = 6) still has to be settled by [`angle_symbol`] (then the index counts q6 as 0).
///
/// Every expression mirrors the pure-Python reference operation by operation (same
/// subtractions, `sqrt(x*x + y*y)`), so the two agree bit for bit; quantities the reference
/// computes from the swapped pair (q2, q4) are exact negations or the same squares here.
///
/// q6 shortcut: theta is decreasing in cos(theta) on [0, pi], and cos(theta_k) - cos(theta_l)
/// = f / (|v_k| |v_l| |d|) with f = (v_k . d)|v_l| - (v_l . -d)|v_k|. Its rounding error is a
/// few ulps of |v_k||v_l||d|, and the `atan2` values of the reference are within a few ulps of
/// the true angles, so when |f| exceeds ANGLE_MARGIN * |v_k||v_l||d| (and angle_threshold is
/// 0) the sign of f decides q6 exactly as the `atan2` comparison does; otherwise (near-ties,
/// extreme magnitudes, angle_threshold > 0) the caller evaluates `atan2` as the reference does.
#[inline(always)]
fn pair_code<const M: usize, const PAPER: bool>(
    k: &Motion,
    l: &Motion,
    threshold: f64,
    angle_threshold: f64,
) -> (f64, bool) {
    // Every symbol is computed as its digit q + 1 in {0, 1, 2}, as f64 so that the whole
    // computation runs in f64 lanes and vectorises; the index sum is exact in f64.
    let (dx, dy) = (l.x0 - k.x0, l.y0 - k.y0); // l0 - k0
    let (ex, ey) = (k.x0 - l.x0, k.y0 - l.y0); // k0 - l0
    let dist = norm(dx, dy);
    let line = dist != 0.0; // k0 == l0 (or |l0 - k0| underflows): no reference line
    let (q1, q2) = if PAPER {
        // + when the move increased the distance to the other's new position.
        let after = norm(l.x1 - k.x1, l.y1 - k.y1); // d(k1, l1) = d(l1, k1)
        let before_k = norm(l.x1 - k.x0, l.y1 - k.y0); // d(k0, l1)
        let before_l = norm(k.x1 - l.x0, k.y1 - l.y0); // d(l0, k1)
        (
            digit(after - before_k, threshold),
            digit(after - before_l, threshold),
        )
    } else {
        // Displacement along the unit vector to the other; moving along it is "towards" (-).
        let along_k = (k.vx * dx + k.vy * dy) / dist;
        let along_l = (l.vx * ex + l.vy * ey) / dist;
        (
            digit_if(line, -along_k, threshold),
            digit_if(line, -along_l, threshold),
        )
    };
    let mut code = q1 * 3.0 + q2;
    if M == 2 {
        return (code, false);
    }
    // cross(v, d) / |d| > 0: v points to the right of the directed line.
    let perp_k = (k.vx * dy - k.vy * dx) / dist;
    let perp_l = (l.vx * ey - l.vy * ex) / dist;
    code = code * 3.0 + digit_if(line, perp_k, threshold);
    code = code * 3.0 + digit_if(line, perp_l, threshold);
    if M == 4 {
        return (code, false);
    }
    code = code * 3.0 + digit(k.speed - l.speed, threshold);
    let (q6, open) = q6_digit(k, l, (dx, dy), (ex, ey), dist, threshold, angle_threshold);
    (code * 3.0 + q6, open)
}

/// The q6 digit of the shortcut (see [`pair_code`]) and whether the pair is left open for the
/// exact `atan2` path: `d` = l0 - k0, `e` = k0 - l0, `dist` = |d|.
#[inline(always)]
fn q6_digit(
    k: &Motion,
    l: &Motion,
    (dx, dy): (f64, f64),
    (ex, ey): (f64, f64),
    dist: f64,
    threshold: f64,
    angle_threshold: f64,
) -> (f64, bool) {
    // Non-short-circuit `&` / `|` keep the loop branch-free.
    let zero = (k.x0 == l.x0) & (k.y0 == l.y0) | (k.speed <= threshold) | (l.speed <= threshold);
    let f = (k.vx * dx + k.vy * dy) * l.speed - (l.vx * ex + l.vy * ey) * k.speed;
    let scale = k.speed * l.speed * dist;
    let decided = (angle_threshold == 0.0)
        & safe(k.speed)
        & safe(l.speed)
        & safe(dist)
        & (f.abs() > ANGLE_MARGIN * scale);
    // f > 0: cos(theta_k) > cos(theta_l), k's move is closer to its line: q6 = - (digit 0).
    let q6 = if zero | !decided {
        1.0
    } else if f > 0.0 {
        0.0
    } else {
        2.0
    };
    (q6, !zero & !decided)
}

/// Relative gap of two squared distances below which the sign of the gap of their square
/// roots is left to the exact path (sqrt is monotonic but can map neighbours to one value).
const TIE_MARGIN: f64 = 1e-12;
/// A nonzero v with v^2 > QUOTIENT_MARGIN * |d|^2 keeps its sign in the quotient v / |d|
/// (|v / |d|| > 1e-140 cannot round to zero); smaller ones are left to the exact path.
const QUOTIENT_MARGIN: f64 = 1e-280;

/// [`pair_code`] for `threshold == 0`, without the square roots and divisions. Each symbol
/// is read off a quantity with the same sign as the one the definition compares with 0:
/// d(k1, l1)^2 - d(k0, l1)^2 for q1 (paper), v_k . d and cross(v_k, d) for q1 (qsrlib) and
/// q3, instead of the differences of roots and the quotients by |d|. Where the two could
/// disagree (relative gaps within TIE_MARGIN, quotients that could underflow, overflow to
/// inf/NaN) the returned flag sends the pair to the exact path ([`settled`]), like an open q6.
// `!(a > b)` is meant: it is true for NaN, which must open the pair.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
fn pair_code_zero<const M: usize, const PAPER: bool>(
    k: &Motion,
    l: &Motion,
    angle_threshold: f64,
) -> (f64, bool) {
    let (dx, dy) = (l.x0 - k.x0, l.y0 - k.y0); // l0 - k0
    let (ex, ey) = (k.x0 - l.x0, k.y0 - l.y0); // k0 - l0
    let dist2 = dx * dx + dy * dy;
    let line = dist2 != 0.0; // sqrt(x) == 0 exactly when x == 0
    let mut open = false;
    // `!(a > b)` rather than `a <= b` so that NaN opens the pair too.
    let quotient = |v: f64| -> (f64, bool) {
        let undecided = line & (v != 0.0) & !(v * v > QUOTIENT_MARGIN * dist2);
        (if line { digit(v, 0.0) } else { 1.0 }, undecided)
    };
    let (q1, q2) = if PAPER {
        let after = l.x1 - k.x1;
        let after = after * after + (l.y1 - k.y1) * (l.y1 - k.y1);
        let (bx, by) = (l.x1 - k.x0, l.y1 - k.y0);
        let before_k = bx * bx + by * by;
        let (bx, by) = (k.x1 - l.x0, k.y1 - l.y0);
        let before_l = bx * bx + by * by;
        let (gap_k, gap_l) = (after - before_k, after - before_l);
        open |= !(gap_k.abs() > TIE_MARGIN * (after + before_k));
        open |= !(gap_l.abs() > TIE_MARGIN * (after + before_l));
        (digit(gap_k, 0.0), digit(gap_l, 0.0))
    } else {
        let (a, oa) = quotient(-(k.vx * dx + k.vy * dy));
        let (b, ob) = quotient(-(l.vx * ex + l.vy * ey));
        open |= oa | ob;
        (a, b)
    };
    let mut code = q1 * 3.0 + q2;
    if M == 2 {
        return (code, open);
    }
    let (c, oc) = quotient(k.vx * dy - k.vy * dx);
    let (d, od) = quotient(l.vx * ey - l.vy * ex);
    open |= oc | od;
    code = code * 3.0 + c;
    code = code * 3.0 + d;
    if M == 4 {
        return (code, open);
    }
    code = code * 3.0 + digit(k.speed - l.speed, 0.0);
    let dist = dist2.sqrt();
    let (q6, open6) = q6_digit(k, l, (dx, dy), (ex, ey), dist, 0.0, angle_threshold);
    (code * 3.0 + q6, open | open6)
}

/// The digit q + 1 of a symbol: 2 above `threshold`, 0 below `-threshold`, else (NaN too) 1.
#[inline(always)]
fn digit(value: f64, threshold: f64) -> f64 {
    let up = if value > threshold { 1.0 } else { 0.0 };
    let down = if value < -threshold { 1.0 } else { 0.0 };
    1.0 + up - down
}

/// [`digit`] where `defined`, else 1 (the symbol 0).
#[inline(always)]
fn digit_if(defined: bool, value: f64, threshold: f64) -> f64 {
    if defined {
        digit(value, threshold)
    } else {
        1.0
    }
}

/// Dictionary index of a pair's state, q6 settled (present agents only).
#[inline(always)]
fn settled<const M: usize, const PAPER: bool>(k: &Motion, l: &Motion, p: &QtcParams) -> u16 {
    let (code, open) = pair_code::<M, PAPER>(k, l, p.threshold, p.angle_threshold);
    let idx = code as u16;
    if M == 6 && open {
        // q6 was counted as 0 (digit 1); its weight is 1.
        (idx as i32 + angle_symbol(k, l, p.angle_threshold) as i32) as u16
    } else {
        idx
    }
}

/// A point is present when neither coordinate is NaN (one NaN makes it absent as a whole).
#[inline]
pub(crate) fn is_present(p: [f64; 2]) -> bool {
    !(p[0].is_nan() || p[1].is_nan())
}

/// The QTC state of the motion k0 -> k1 against l0 -> l1, written into `out` (length m).
pub fn pair_state(
    k0: [f64; 2],
    k1: [f64; 2],
    l0: [f64; 2],
    l1: [f64; 2],
    p: &QtcParams,
    out: &mut [i8],
) {
    let m = p.variant.symbols();
    debug_assert_eq!(out.len(), m);
    if !(is_present(k0) && is_present(k1) && is_present(l0) && is_present(l1)) {
        out.fill(IMPOSSIBLE);
        return;
    }
    let (k, l) = (Motion::new(k0, k1), Motion::new(l0, l1));
    let idx = match (p.variant, p.definition) {
        (Variant::B, Definition::Paper) => settled::<2, true>(&k, &l, p),
        (Variant::B, Definition::Qsrlib) => settled::<2, false>(&k, &l, p),
        (Variant::C1 | Variant::BC, Definition::Paper) => settled::<4, true>(&k, &l, p),
        (Variant::C1 | Variant::BC, Definition::Qsrlib) => settled::<4, false>(&k, &l, p),
        (Variant::C2, Definition::Paper) => settled::<6, true>(&k, &l, p),
        (Variant::C2, Definition::Qsrlib) => settled::<6, false>(&k, &l, p),
    };
    let idx = match p.variant {
        Variant::BC => crate::bc::from_c1(idx, crate::bc::is_far(k1, l1, p.distance_threshold)),
        _ => idx,
    };
    // Every index the kernel produces is in the dictionary.
    let _ = index_to_symbols(idx as i64, p.variant, out);
}

/// Tracks in struct-of-arrays form, one row of N per step: positions, the motion into each
/// step (t >= 1) and whether the agent misses a point at t-1 or t.
struct Soa {
    n: usize,
    x: Vec<f64>,
    y: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    speed: Vec<f64>,
    missing: Vec<bool>,
}

impl Soa {
    fn new(tracks: ArrayView3<f64>) -> Soa {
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
    fn motion(&self, t: usize, i: usize) -> Motion {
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
struct StepView<'a> {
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
    fn step(&self, t: usize) -> StepView<'_> {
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

fn has_avx2() -> bool {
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
fn span_indices<const M: usize, const PAPER: bool>(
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

/// Index of the state of (l, k) given that of (k, l): q1 <-> q2, q3 <-> q4, q5 and q6
/// negated. Exact: the kernel computes the swapped pair from the same values (same squares,
/// exact negations), which the tests check against the reference.
fn mirror_table(variant: Variant) -> Vec<u16> {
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
fn symbol_table(variant: Variant) -> Vec<[i8; 6]> {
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

/// Side of the square tiles in which the mirrored lower triangle is transposed.
const MIRROR_TILE: usize = 32;

/// Pair-steps handed to one rayon task, at least.
const PAIRS_PER_TASK: usize = 8192;

/// How an encoding stores a state: as its dictionary index or as its m symbols.
trait Store: Sync {
    type Cell: Copy + Send + Sync;
    /// Values per state.
    fn width(&self) -> usize;
    fn put(&self, cell: &mut [Self::Cell], index: u16);
    /// A step's output cells as an index block, when the cells are indices.
    fn as_block<'a>(&self, cells: &'a mut [Self::Cell]) -> Option<&'a mut [u16]>;
}

struct Indices;

impl Store for Indices {
    type Cell = u16;
    fn width(&self) -> usize {
        1
    }
    #[inline(always)]
    fn put(&self, cell: &mut [u16], index: u16) {
        cell[0] = index;
    }
    fn as_block<'a>(&self, cells: &'a mut [u16]) -> Option<&'a mut [u16]> {
        Some(cells)
    }
}

struct Symbols<'t, const M: usize> {
    table: &'t [[i8; 6]],
}

impl<const M: usize> Store for Symbols<'_, M> {
    type Cell = i8;
    fn width(&self) -> usize {
        M
    }
    #[inline(always)]
    fn put(&self, cell: &mut [i8], index: u16) {
        cell.copy_from_slice(&self.table[index as usize][..M]);
    }
    fn as_block<'a>(&self, _: &'a mut [i8]) -> Option<&'a mut [u16]> {
        None
    }
}

/// The N x N index block of step t >= 1: the upper triangle row by row, the lower one as the
/// mirrored states, transposed tile by tile (cache-sized).
#[allow(clippy::too_many_arguments)]
fn step_block<const M: usize, const PAPER: bool>(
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

/// Fill `out`, T blocks of N x N states, with every ordered pair's state. With enough steps
/// to keep every thread busy, each task takes whole steps and computes each unordered pair
/// once (the (l, k) state is the mirror of (k, l)); otherwise each task takes (t, k) rows.
fn encode_into<const M: usize, const PAPER: bool, S: Store>(
    soa: &Soa,
    p: &QtcParams,
    out: &mut [S::Cell],
    store: &S,
) {
    let n = soa.n;
    let width = store.width();
    if n == 0 || out.is_empty() {
        return;
    }
    let t_len = out.len() / (n * n * width);
    let impossible = 3u16.pow(M as u32);
    let avx2 = has_avx2();
    if t_len > 4 * rayon::current_num_threads() {
        let mirror = mirror_table(p.variant);
        let scratch = || (vec![0u8; n], Vec::<u16>::new());
        out.par_chunks_mut(n * n * width)
            .enumerate()
            .with_min_len((PAIRS_PER_TASK / (n * n)).max(1))
            .for_each_init(scratch, |(flags, block), (t, cells)| {
                if t == 0 {
                    cells
                        .chunks_exact_mut(width)
                        .for_each(|c| store.put(c, impossible));
                    return;
                }
                let s = soa.step(t);
                if let Some(direct) = store.as_block(cells) {
                    step_block::<M, PAPER>(&s, n, p, avx2, &mirror, flags, direct);
                    return;
                }
                block.resize(n * n, 0);
                step_block::<M, PAPER>(&s, n, p, avx2, &mirror, flags, block);
                for (c, &i) in cells.chunks_exact_mut(width).zip(block.iter()) {
                    store.put(c, i);
                }
            });
    } else {
        let scratch = || (vec![0u16; n], vec![0u8; n]);
        out.par_chunks_mut(n * width)
            .enumerate()
            .with_min_len((PAIRS_PER_TASK / n).max(1))
            .for_each_init(scratch, |(idx, flags), (r, cells)| {
                let (t, k) = (r / n, r % n);
                if t == 0 {
                    cells
                        .chunks_exact_mut(width)
                        .for_each(|c| store.put(c, impossible));
                    return;
                }
                span_indices::<M, PAPER>(&soa.step(t), k, 0, n, p, avx2, idx, flags);
                for (c, &i) in cells.chunks_exact_mut(width).zip(idx.iter()) {
                    store.put(c, i);
                }
            });
    }
}

macro_rules! dispatch {
    ($p:expr, $f:ident, $($arg:expr),*) => {
        match ($p.variant, $p.definition) {
            (Variant::B, Definition::Paper) => $f::<2, true>($($arg),*),
            (Variant::B, Definition::Qsrlib) => $f::<2, false>($($arg),*),
            (Variant::C1, Definition::Paper) => $f::<4, true>($($arg),*),
            (Variant::C1, Definition::Qsrlib) => $f::<4, false>($($arg),*),
            (Variant::C2, Definition::Paper) => $f::<6, true>($($arg),*),
            (Variant::C2, Definition::Qsrlib) => $f::<6, false>($($arg),*),
            // The public encoders hand BC to crate::bc before dispatching.
            (Variant::BC, _) => unreachable!("QTC_BC is encoded by crate::bc from C1 states"),
        }
    };
}

fn all_symbols<const M: usize, const PAPER: bool>(soa: &Soa, p: &QtcParams, out: &mut [i8]) {
    let table = symbol_table(p.variant);
    encode_into::<M, PAPER, _>(soa, p, out, &Symbols::<M> { table: &table });
}

fn all_indices<const M: usize, const PAPER: bool>(soa: &Soa, p: &QtcParams, out: &mut [u16]) {
    encode_into::<M, PAPER, _>(soa, p, out, &Indices);
}

/// Symbols of every ordered pair at every step: (T, N, N, m). Step 0, the diagonal and
/// pairs with a missing point are impossible. Parallel over (t, k) rows.
pub fn encode_all(tracks: ArrayView3<f64>, p: &QtcParams) -> Array4<i8> {
    let (t_len, n, _) = tracks.dim();
    let m = p.variant.symbols();
    // Zeroed allocation (lazy pages): every cell is written exactly once.
    let mut out = vec![0i8; t_len * n * n * m];
    encode_all_into(tracks, p, &mut out);
    Array4::from_shape_vec((t_len, n, n, m), out).expect("length matches the shape")
}

/// [`encode_all`] into a caller's buffer of T * N * N * m values in (T, N, N, m) order (the
/// Python binding passes a numpy allocation, which gets transparent huge pages).
///
/// # Panics
/// If `out` has the wrong length (a bug of the caller, never of the data).
pub fn encode_all_into(tracks: ArrayView3<f64>, p: &QtcParams, out: &mut [i8]) {
    let (t_len, n, _) = tracks.dim();
    assert_eq!(
        out.len(),
        t_len * n * n * p.variant.symbols(),
        "output length"
    );
    if p.variant == Variant::BC {
        return crate::bc::encode_all_into(tracks, p, out);
    }
    let soa = Soa::new(tracks);
    dispatch!(p, all_symbols, &soa, p, out);
}

/// Dictionary indices of every ordered pair at every step, (T, N, N), without
/// materialising the symbols.
pub fn encode_all_indices(tracks: ArrayView3<f64>, p: &QtcParams) -> Array3<u16> {
    let (t_len, n, _) = tracks.dim();
    let mut out = vec![0u16; t_len * n * n];
    encode_all_indices_into(tracks, p, &mut out);
    Array3::from_shape_vec((t_len, n, n), out).expect("length matches the shape")
}

/// [`encode_all_indices`] into a caller's buffer of T * N * N values.
///
/// # Panics
/// If `out` has the wrong length (a bug of the caller, never of the data).
pub fn encode_all_indices_into(tracks: ArrayView3<f64>, p: &QtcParams, out: &mut [u16]) {
    let (t_len, n, _) = tracks.dim();
    assert_eq!(out.len(), t_len * n * n, "output length");
    if p.variant == Variant::BC {
        return crate::bc::encode_all_indices_into(tracks, p, out);
    }
    let soa = Soa::new(tracks);
    dispatch!(p, all_indices, &soa, p, out);
}

fn pairs_into<const M: usize, const PAPER: bool, S: Store>(
    soa: &Soa,
    pairs: &[(usize, usize)],
    p: &QtcParams,
    out: &mut [S::Cell],
    store: &S,
) {
    let impossible = 3u16.pow(M as u32);
    let n = soa.n;
    let width = store.width();
    if pairs.is_empty() {
        return;
    }
    out.par_chunks_mut(pairs.len() * width)
        .enumerate()
        .with_min_len((PAIRS_PER_TASK / pairs.len()).max(1))
        .for_each(|(t, cells)| {
            for (cell, &(k, l)) in cells.chunks_exact_mut(width).zip(pairs) {
                let idx = if t == 0 || k == l || soa.missing[t * n + k] || soa.missing[t * n + l] {
                    impossible
                } else {
                    settled::<M, PAPER>(&soa.motion(t, k), &soa.motion(t, l), p)
                };
                store.put(cell, idx);
            }
        });
}

fn pairs_indices<const M: usize, const PAPER: bool>(
    soa: &Soa,
    pairs: &[(usize, usize)],
    p: &QtcParams,
    out: &mut [u16],
) {
    pairs_into::<M, PAPER, _>(soa, pairs, p, out, &Indices);
}

fn pairs_symbols<const M: usize, const PAPER: bool>(
    soa: &Soa,
    pairs: &[(usize, usize)],
    p: &QtcParams,
    out: &mut [i8],
) {
    let table = symbol_table(p.variant);
    pairs_into::<M, PAPER, _>(soa, pairs, p, out, &Symbols::<M> { table: &table });
}

fn pair_list(pairs: ArrayView2<usize>) -> Vec<(usize, usize)> {
    pairs.outer_iter().map(|r| (r[0], r[1])).collect()
}

/// Dictionary indices of the listed ordered pairs (P, 2) at every step: (T, P). Pair indices
/// must already be validated (0 <= k, l < N).
pub fn encode_pairs_indices(
    tracks: ArrayView3<f64>,
    pairs: ArrayView2<usize>,
    p: &QtcParams,
) -> Array2<u16> {
    let mut out = vec![0u16; tracks.dim().0 * pairs.dim().0];
    encode_pairs_indices_into(tracks, pairs, p, &mut out);
    Array2::from_shape_vec((tracks.dim().0, pairs.dim().0), out).expect("length matches")
}

/// [`encode_pairs_indices`] into a caller's buffer of T * P values.
///
/// # Panics
/// If `out` has the wrong length (a bug of the caller, never of the data).
pub fn encode_pairs_indices_into(
    tracks: ArrayView3<f64>,
    pairs: ArrayView2<usize>,
    p: &QtcParams,
    out: &mut [u16],
) {
    assert_eq!(out.len(), tracks.dim().0 * pairs.dim().0, "output length");
    if p.variant == Variant::BC {
        return crate::bc::encode_pairs_indices_into(tracks, pairs, p, out);
    }
    let (soa, list) = (Soa::new(tracks), pair_list(pairs));
    dispatch!(p, pairs_indices, &soa, &list, p, out);
}

/// Symbols of the listed ordered pairs (P, 2) at every step: (T, P, m). Pair indices must
/// already be validated (0 <= k, l < N).
pub fn encode_pairs(
    tracks: ArrayView3<f64>,
    pairs: ArrayView2<usize>,
    p: &QtcParams,
) -> Array3<i8> {
    let (t_len, n_pairs, m) = (tracks.dim().0, pairs.dim().0, p.variant.symbols());
    let mut out = vec![0i8; t_len * n_pairs * m];
    encode_pairs_into(tracks, pairs, p, &mut out);
    Array3::from_shape_vec((t_len, n_pairs, m), out).expect("length matches")
}

/// [`encode_pairs`] into a caller's buffer of T * P * m values.
///
/// # Panics
/// If `out` has the wrong length (a bug of the caller, never of the data).
pub fn encode_pairs_into(
    tracks: ArrayView3<f64>,
    pairs: ArrayView2<usize>,
    p: &QtcParams,
    out: &mut [i8],
) {
    let len = tracks.dim().0 * pairs.dim().0 * p.variant.symbols();
    assert_eq!(out.len(), len, "output length");
    if p.variant == Variant::BC {
        return crate::bc::encode_pairs_into(tracks, pairs, p, out);
    }
    let (soa, list) = (Soa::new(tracks), pair_list(pairs));
    dispatch!(p, pairs_symbols, &soa, &list, p, out);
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

/// Symbols (..., m) of an index array, in parallel.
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
    out.par_chunks_mut(m.max(1) * 4096)
        .zip(flat.par_chunks(4096))
        .for_each(|(dst, src)| {
            for (cell, &i) in dst.chunks_exact_mut(m).zip(src) {
                cell.copy_from_slice(&table[i as usize][..m]);
            }
        });
    shaped(shape, out, "qtc_symbols")
}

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

/// Element-wise conceptual distance of two validated index arrays of the same shape.
/// With `masked`, positions whose true state (`a`) is impossible get 0.
pub fn conceptual_distance(
    a: ArrayViewD<u16>,
    b: ArrayViewD<u16>,
    variant: Variant,
    masked: bool,
) -> ArrayD<u16> {
    // A lookup table makes every element one load.
    let size = variant.dictionary_size() as usize;
    let mut table = vec![0u16; size * size];
    for i in 0..size {
        for j in 0..size {
            table[i * size + j] = index_distance(i as u16, j as u16, variant);
        }
    }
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
    use ndarray::{array, Array3};

    fn params(variant: Variant, definition: Definition) -> QtcParams {
        QtcParams {
            variant,
            definition,
            threshold: 0.0,
            angle_threshold: 0.0,
            distance_threshold: 0.0,
        }
    }

    fn state(k0: [f64; 2], k1: [f64; 2], l0: [f64; 2], l1: [f64; 2], p: &QtcParams) -> Vec<i8> {
        let mut out = vec![0; p.variant.symbols()];
        pair_state(k0, k1, l0, l1, p, &mut out);
        out
    }

    #[test]
    fn head_on_approach() {
        // k at (0,0) moving east, l at (10,0) moving west, l slower:
        //   k ->      <- l
        let p = params(Variant::C2, Definition::Paper);
        let s = state([0.0, 0.0], [1.0, 0.0], [10.0, 0.0], [9.5, 0.0], &p);
        assert_eq!(s, vec![-1, -1, 0, 0, 1, 0]);
    }

    #[test]
    fn right_and_left() {
        // l is east of k; k moves south (to the right of k0 -> l0), l moves south too,
        // which is to the left of l0 -> k0 (pointing west).
        let p = params(Variant::C1, Definition::Qsrlib);
        let s = state([0.0, 0.0], [0.0, -1.0], [5.0, 0.0], [5.0, -1.0], &p);
        assert_eq!(s, vec![0, 0, 1, -1]);
    }

    #[test]
    fn missing_point_is_impossible() {
        let p = params(Variant::C1, Definition::Paper);
        let s = state([0.0, 0.0], [f64::NAN, 0.0], [5.0, 0.0], [5.0, 1.0], &p);
        assert_eq!(s, vec![IMPOSSIBLE; 4]);
    }

    #[test]
    fn coincident_reference_line() {
        let p = params(Variant::C2, Definition::Qsrlib);
        let s = state([1.0, 1.0], [2.0, 1.0], [1.0, 1.0], [1.0, 3.0], &p);
        assert_eq!(&s[..4], &[0, 0, 0, 0]);
        assert_eq!(s[5], 0);
        assert_eq!(s[4], -1);
    }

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
    fn distance_literal_impossible() {
        // (+,+,+,+) against impossible: 4 * |1 - 10| = 36; (-,-,-,-): 4 * 11 = 44.
        assert_eq!(index_distance(80, 81, Variant::C1), 36);
        assert_eq!(index_distance(0, 81, Variant::C1), 44);
        assert_eq!(index_distance(0, 80, Variant::C1), 8);
        assert_eq!(index_distance(40, 41, Variant::C1), 1);
    }

    #[test]
    fn encode_all_marks_first_step_and_diagonal() {
        let tracks: Array3<f64> = array![[[0.0, 0.0], [5.0, 0.0]], [[1.0, 0.0], [4.0, 0.0]]];
        let p = params(Variant::C1, Definition::Paper);
        let out = encode_all(tracks.view(), &p);
        assert_eq!(out.dim(), (2, 2, 2, 4));
        assert!(out
            .slice(ndarray::s![0, .., .., ..])
            .iter()
            .all(|&q| q == IMPOSSIBLE));
        assert!(out
            .slice(ndarray::s![1, 0, 0, ..])
            .iter()
            .all(|&q| q == IMPOSSIBLE));
        assert_eq!(
            out.slice(ndarray::s![1, 0, 1, ..]).to_vec(),
            vec![-1, -1, 0, 0]
        );
        let idx = encode_all_indices(tracks.view(), &p);
        // (-, -, 0, 0) -> 0*27 + 0*9 + 1*3 + 1
        assert_eq!(idx[[1, 0, 1]], 4);
        assert_eq!(idx[[0, 0, 1]], 81);
    }

    /// A small deterministic generator (no dev-dependencies): xorshift64*.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Tracks mixing integer grid points (ties, coincident points), random walks and NaN.
    fn scene(t_len: usize, n: usize, seed: u64) -> Array3<f64> {
        let mut rng = Rng(seed);
        Array3::from_shape_fn((t_len, n, 2), |(t, i, _)| {
            let r = rng.next();
            if r < 0.03 {
                f64::NAN
            } else if (i + t) % 3 == 0 {
                (r * 6.0).floor() - 3.0
            } else {
                r * 10.0 - 5.0
            }
        })
    }

    fn all_params() -> Vec<QtcParams> {
        let mut out = Vec::new();
        for variant in [Variant::B, Variant::C1, Variant::C2] {
            for definition in [Definition::Paper, Definition::Qsrlib] {
                for (threshold, angle_threshold) in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.3)] {
                    out.push(QtcParams {
                        variant,
                        definition,
                        threshold,
                        angle_threshold,
                        distance_threshold: 0.0,
                    });
                }
            }
        }
        out
    }

    #[test]
    fn all_pairs_kernel_equals_scalar_pair_state() {
        // Long scenes take the step-parallel (mirrored) path, short ones the row path; both
        // must equal pair_state, the plain scalar definition, everywhere.
        for (t_len, n) in [(40, 7), (3, 9), (2, 1), (1, 3)] {
            let tracks = scene(t_len, n, 42 + t_len as u64);
            for p in all_params() {
                let m = p.variant.symbols();
                let out = encode_all(tracks.view(), &p);
                let idx = encode_all_indices(tracks.view(), &p);
                let mut want = vec![0i8; m];
                for t in 0..t_len {
                    for k in 0..n {
                        for l in 0..n {
                            if t == 0 || k == l {
                                want.fill(IMPOSSIBLE);
                            } else {
                                let pt =
                                    |s: usize, a: usize| [tracks[[s, a, 0]], tracks[[s, a, 1]]];
                                pair_state(
                                    pt(t - 1, k),
                                    pt(t, k),
                                    pt(t - 1, l),
                                    pt(t, l),
                                    &p,
                                    &mut want,
                                );
                            }
                            let got = out.slice(ndarray::s![t, k, l, ..]).to_vec();
                            assert_eq!(got, want, "{p:?} t={t} k={k} l={l}");
                            let lane = ArrayView1::from(&want[..]);
                            assert_eq!(Some(idx[[t, k, l]]), state_index(lane));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn pairs_kernel_equals_all_pairs() {
        let tracks = scene(30, 5, 7);
        let pairs = Array2::from_shape_fn((25, 2), |(i, j)| if j == 0 { i / 5 } else { i % 5 });
        for p in all_params() {
            let all = encode_all(tracks.view(), &p);
            let sub = encode_pairs(tracks.view(), pairs.view(), &p);
            let idx = encode_pairs_indices(tracks.view(), pairs.view(), &p);
            for t in 0..30 {
                for i in 0..25 {
                    let (k, l) = (pairs[[i, 0]], pairs[[i, 1]]);
                    assert_eq!(
                        sub.slice(ndarray::s![t, i, ..]),
                        all.slice(ndarray::s![t, k, l, ..])
                    );
                    assert_eq!(
                        Some(idx[[t, i]]),
                        state_index(sub.slice(ndarray::s![t, i, ..]))
                    );
                }
            }
        }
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

    #[test]
    fn q6_shortcut_agrees_with_atan2() {
        // Random moves: wherever the cosine test decides, it must match the atan2 comparison.
        let mut rng = Rng(3);
        let mut decided = 0;
        for _ in 0..20_000 {
            let mut pt = || [rng.next() * 4.0 - 2.0, rng.next() * 4.0 - 2.0];
            let (k, l) = (Motion::new(pt(), pt()), Motion::new(pt(), pt()));
            let (code, open) = pair_code::<6, true>(&k, &l, 0.0, 0.0);
            if !open {
                decided += 1;
                let q6 = (code as i32 % 3) as i8 - 1;
                assert_eq!(q6, angle_symbol(&k, &l, 0.0));
            }
        }
        assert!(decided > 19_000);
        // Mirror images tie exactly: the shortcut leaves them to atan2, which gives 0.
        let k = Motion::new([0.0, 0.0], [1.0, 1.0]);
        let l = Motion::new([5.0, 0.0], [4.0, 1.0]);
        let (_, open) = pair_code::<6, true>(&k, &l, 0.0, 0.0);
        assert!(open);
        assert_eq!(angle_symbol(&k, &l, 0.0), 0);
    }

    #[test]
    fn zero_threshold_shortcuts_agree_with_roots_and_quotients() {
        let mut rng = Rng(11);
        for i in 0..20_000 {
            // Every other case on a coarse grid, where exact ties are common.
            let mut pt = || {
                let (a, b) = (rng.next() * 6.0 - 3.0, rng.next() * 6.0 - 3.0);
                if i % 2 == 0 {
                    [a.round(), b.round()]
                } else {
                    [a, b]
                }
            };
            let (k, l) = (Motion::new(pt(), pt()), Motion::new(pt(), pt()));
            for paper in [true, false] {
                let ((fast, open), (exact, _)) = if paper {
                    (
                        pair_code_zero::<4, true>(&k, &l, 0.0),
                        pair_code::<4, true>(&k, &l, 0.0, 0.0),
                    )
                } else {
                    (
                        pair_code_zero::<4, false>(&k, &l, 0.0),
                        pair_code::<4, false>(&k, &l, 0.0, 0.0),
                    )
                };
                if !open {
                    assert_eq!(fast, exact, "{k:?} {l:?} paper={paper}");
                }
            }
        }
    }
}
