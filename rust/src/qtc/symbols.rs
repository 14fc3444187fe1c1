//! One pair's QTC state for one motion (t-1 -> t): the scalar definition ([`pair_state`]),
//! and the digit arithmetic the vectorised kernels share with it (`pair_code`, its
//! zero-threshold shortcut `pair_code_zero`, the exact q6 path `angle_symbol`).

use super::dictionary::index_to_symbols;
use super::{Definition, QtcParams, Variant, IMPOSSIBLE};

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
pub(super) struct Motion {
    pub(super) x0: f64,
    pub(super) y0: f64,
    pub(super) x1: f64,
    pub(super) y1: f64,
    pub(super) vx: f64,
    pub(super) vy: f64,
    pub(super) speed: f64,
}

impl Motion {
    #[inline(always)]
    pub(super) fn new(p0: [f64; 2], p1: [f64; 2]) -> Motion {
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
/// literal `atan2` comparison instead of the cosine shortcut (see [`pair_code`]).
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
pub(super) fn angle_symbol(k: &Motion, l: &Motion, angle_threshold: f64) -> i8 {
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
pub(super) fn pair_code<const M: usize, const PAPER: bool>(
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
pub(super) fn pair_code_zero<const M: usize, const PAPER: bool>(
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
pub(super) fn settled<const M: usize, const PAPER: bool>(
    k: &Motion,
    l: &Motion,
    p: &QtcParams,
) -> u16 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qtc::testing::{params, Rng};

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
