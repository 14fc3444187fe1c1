//! QTC_C double-cross relations (QTC_B, QTC_C1, QTC_C2) between pairs of 2-D tracks.
//!
//! Every kernel works on ndarray views of shape (T, N, 2) and knows nothing of Python.
//! Geometry follows the definitions in the README ("QTC definitions"); norms use
//! `sqrt(x*x + y*y)` and angles `atan2` so that the pure-Python reference (which uses the
//! same libm calls) agrees bit for bit.

use ndarray::{Array3, Array4, ArrayD, ArrayView1, ArrayView2, ArrayView3, ArrayViewD, Axis, Zip};
use rayon::prelude::*;

/// Symbol value of the "impossible" state (the paper's choice: a value outside {-1, 0, +1}).
pub const IMPOSSIBLE: i8 = 10;

/// Which QTC calculus: the first 2, 4 or 6 symbols.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    B,
    C1,
    C2,
}

impl Variant {
    /// Number of symbols m.
    pub fn symbols(self) -> usize {
        match self {
            Variant::B => 2,
            Variant::C1 => 4,
            Variant::C2 => 6,
        }
    }

    /// Number of real states, 3^m (the impossible state has this index).
    pub fn real_states(self) -> u16 {
        3u16.pow(self.symbols() as u32)
    }

    /// Dictionary size: 3^m real states plus the impossible one.
    pub fn dictionary_size(self) -> u16 {
        self.real_states() + 1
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
}

#[inline]
fn norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// -1, 0 or +1 for `value`, 0 when |value| <= threshold (NaN gives 0).
#[inline]
fn sign_within(value: f64, threshold: f64) -> i8 {
    if value > threshold {
        1
    } else if value < -threshold {
        -1
    } else {
        0
    }
}

#[inline]
fn is_present(p: [f64; 2]) -> bool {
    !(p[0].is_nan() || p[1].is_nan())
}

/// q1 for k against l (q2 is the same call with k and l swapped).
#[inline]
fn towards_away(k0: [f64; 2], k1: [f64; 2], l0: [f64; 2], l1: [f64; 2], p: &QtcParams) -> i8 {
    match p.definition {
        Definition::Paper => {
            // + when k's move increased its distance to l's new position.
            let before = norm(l1[0] - k0[0], l1[1] - k0[1]);
            let after = norm(l1[0] - k1[0], l1[1] - k1[1]);
            sign_within(after - before, p.threshold)
        }
        Definition::Qsrlib => {
            let (dx, dy) = (l0[0] - k0[0], l0[1] - k0[1]);
            let d = norm(dx, dy);
            if d == 0.0 {
                return 0;
            }
            let (vx, vy) = (k1[0] - k0[0], k1[1] - k0[1]);
            // Displacement along the unit vector k0 -> l0; moving along it is "towards" (-).
            let along = (vx * dx + vy * dy) / d;
            sign_within(-along, p.threshold)
        }
    }
}

/// q3 for k against the directed line k0 -> l0: + when k moves to its right.
#[inline]
fn left_right(k0: [f64; 2], k1: [f64; 2], l0: [f64; 2], p: &QtcParams) -> i8 {
    let (dx, dy) = (l0[0] - k0[0], l0[1] - k0[1]);
    let d = norm(dx, dy);
    if d == 0.0 {
        return 0;
    }
    let (vx, vy) = (k1[0] - k0[0], k1[1] - k0[1]);
    // cross(v, d) > 0 means v points to the right of d.
    let perp = (vx * dy - vy * dx) / d;
    sign_within(perp, p.threshold)
}

/// Angle in [0, pi] between the move of k and the line k0 -> l0.
#[inline]
fn angle_to_line(k0: [f64; 2], k1: [f64; 2], l0: [f64; 2]) -> f64 {
    let (dx, dy) = (l0[0] - k0[0], l0[1] - k0[1]);
    let (vx, vy) = (k1[0] - k0[0], k1[1] - k0[1]);
    let cross = vx * dy - vy * dx;
    let dot = vx * dx + vy * dy;
    cross.abs().atan2(dot)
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
    out[0] = towards_away(k0, k1, l0, l1, p);
    out[1] = towards_away(l0, l1, k0, k1, p);
    if m == 2 {
        return;
    }
    out[2] = left_right(k0, k1, l0, p);
    out[3] = left_right(l0, l1, k0, p);
    if m == 4 {
        return;
    }
    let speed_k = norm(k1[0] - k0[0], k1[1] - k0[1]);
    let speed_l = norm(l1[0] - l0[0], l1[1] - l0[1]);
    out[4] = sign_within(speed_k - speed_l, p.threshold);
    let coincident = k0[0] == l0[0] && k0[1] == l0[1];
    out[5] = if coincident || speed_k <= p.threshold || speed_l <= p.threshold {
        0
    } else {
        let theta_k = angle_to_line(k0, k1, l0);
        let theta_l = angle_to_line(l0, l1, k0);
        sign_within(theta_k - theta_l, p.angle_threshold)
    };
}

#[inline]
fn point(row: &ArrayView2<f64>, agent: usize) -> [f64; 2] {
    [row[[agent, 0]], row[[agent, 1]]]
}

/// Symbols of every ordered pair at every step: (T, N, N, m). Step 0, the diagonal and
/// pairs with a missing point are impossible. Parallel over time steps.
pub fn encode_all(tracks: ArrayView3<f64>, p: &QtcParams) -> Array4<i8> {
    let (t_len, n, _) = tracks.dim();
    let m = p.variant.symbols();
    let mut out = Array4::<i8>::from_elem((t_len, n, n, m), IMPOSSIBLE);
    out.axis_iter_mut(Axis(0))
        .into_par_iter()
        .enumerate()
        .skip(1)
        .for_each(|(t, mut step)| {
            let prev = tracks.index_axis(Axis(0), t - 1);
            let cur = tracks.index_axis(Axis(0), t);
            for k in 0..n {
                let (k0, k1) = (point(&prev, k), point(&cur, k));
                for l in 0..n {
                    if k == l {
                        continue;
                    }
                    let mut lane = step.slice_mut(ndarray::s![k, l, ..]);
                    let lane = lane.as_slice_mut().expect("fresh array is contiguous");
                    pair_state(k0, k1, point(&prev, l), point(&cur, l), p, lane);
                }
            }
        });
    out
}

/// Symbols of the listed ordered pairs (P, 2) at every step: (T, P, m). Pair indices must
/// already be validated (0 <= k, l < N).
pub fn encode_pairs(
    tracks: ArrayView3<f64>,
    pairs: ArrayView2<usize>,
    p: &QtcParams,
) -> Array3<i8> {
    let t_len = tracks.dim().0;
    let n_pairs = pairs.dim().0;
    let m = p.variant.symbols();
    let mut out = Array3::<i8>::from_elem((t_len, n_pairs, m), IMPOSSIBLE);
    out.axis_iter_mut(Axis(0))
        .into_par_iter()
        .enumerate()
        .skip(1)
        .for_each(|(t, mut step)| {
            let prev = tracks.index_axis(Axis(0), t - 1);
            let cur = tracks.index_axis(Axis(0), t);
            for (i, pair) in pairs.outer_iter().enumerate() {
                let (k, l) = (pair[0], pair[1]);
                if k == l {
                    continue;
                }
                let mut lane = step.row_mut(i);
                let lane = lane.as_slice_mut().expect("fresh array is contiguous");
                pair_state(
                    point(&prev, k),
                    point(&cur, k),
                    point(&prev, l),
                    point(&cur, l),
                    p,
                    lane,
                );
            }
        });
    out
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

/// Indices of a symbol array whose last axis is the m symbols. Returns the position (flat,
/// over the leading axes) of the first invalid state on error.
pub fn indices_of(symbols: ArrayViewD<i8>) -> Result<ArrayD<u16>, usize> {
    let lead: Vec<usize> = symbols.shape()[..symbols.ndim() - 1].to_vec();
    let lanes = symbols.lanes(Axis(symbols.ndim() - 1));
    let mut out = ArrayD::<u16>::zeros(lead);
    let mut bad: Option<usize> = None;
    for (pos, (o, lane)) in out.iter_mut().zip(lanes).enumerate() {
        match state_index(lane) {
            Some(i) => *o = i,
            None => {
                bad.get_or_insert(pos);
            }
        }
    }
    match bad {
        Some(pos) => Err(pos),
        None => Ok(out),
    }
}

/// Dictionary indices of every ordered pair at every step, (T, N, N), without
/// materialising the symbols.
pub fn encode_all_indices(tracks: ArrayView3<f64>, p: &QtcParams) -> Array3<u16> {
    let (t_len, n, _) = tracks.dim();
    let m = p.variant.symbols();
    let impossible = p.variant.real_states();
    let mut out = Array3::<u16>::from_elem((t_len, n, n), impossible);
    out.axis_iter_mut(Axis(0))
        .into_par_iter()
        .enumerate()
        .skip(1)
        .for_each(|(t, mut step)| {
            let prev = tracks.index_axis(Axis(0), t - 1);
            let cur = tracks.index_axis(Axis(0), t);
            let mut buf = [0i8; 6];
            for k in 0..n {
                let (k0, k1) = (point(&prev, k), point(&cur, k));
                for l in 0..n {
                    if k == l {
                        continue;
                    }
                    pair_state(k0, k1, point(&prev, l), point(&cur, l), p, &mut buf[..m]);
                    step[[k, l]] = state_index(ArrayView1::from(&buf[..m])).unwrap_or(impossible);
                }
            }
        });
    out
}

/// Conceptual distance between two states given by index: sum over symbols of |q_a - q_b|,
/// impossible symbols taken literally as 10 (the paper's arithmetic).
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
        .map(|(&x, &y)| (x as i16 - y as i16).unsigned_abs())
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
}
