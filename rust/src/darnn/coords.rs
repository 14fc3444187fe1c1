//! F^ts's inputs and outputs around the network, as `masi_model/model/motion.py` computes them
//! (the torch path; `tests/test_fast.py` holds the two equal): the ego's heading frame, the
//! per-step features, each series' last position and velocity, and the rotation back.
//!
//! Coordinates (B, T_h, n, 2) are relative to the ego's last position, series 0 is the ego,
//! `mask` (B, T_h, n) is true where a point is real (missing points hold a fill value).

use ndarray::{Array3, Array4, ArrayView3, ArrayView4, ArrayViewMut4, Axis};

/// What the network reads and what the residual rule starts from, in the heading frame.
pub struct Prepared {
    pub feats: Array4<f32>,
    pub start: Array3<f32>,
    pub velocity: Array3<f32>,
    /// (cos, sin) of each sample's heading angle (None without the heading frame).
    pub rotation: Option<Vec<(f32, f32)>>,
}

/// `motion.heading`, `motion.rotate(x, -angle)`, `motion.features` and `motion.last_state`
/// (the start is each series' last seen point, for every residual rule: a missing last
/// point's fill value is no position).
pub fn prepare(
    x: ArrayView4<f32>,
    mask: ArrayView3<bool>,
    heading: bool,
    motion: bool,
) -> Prepared {
    let (b, th, n, _) = x.dim();
    let mut x = x.to_owned();
    let rotation = heading.then(|| {
        let rot: Vec<(f32, f32)> = (0..b).map(|i| heading_of(x.view(), mask, i)).collect();
        // rotate by -angle: cos(-a) = cos a, sin(-a) = -sin a
        for (i, &(c, s)) in rot.iter().enumerate() {
            rotate(x.index_axis_mut(Axis(0), i), c, -s);
        }
        rot
    });
    let f = if motion { 5 } else { 2 };
    let mut feats = Array4::<f32>::zeros((b, th, n, f));
    let mut start = Array3::<f32>::zeros((b, n, 2));
    let mut velocity = Array3::<f32>::zeros((b, n, 2));
    for i in 0..b {
        for k in 0..n {
            let mut last = None;
            for t in 0..th {
                let (px, py, seen) = (x[[i, t, k, 0]], x[[i, t, k, 1]], mask[[i, t, k]]);
                if seen {
                    last = Some(t);
                }
                if !motion {
                    feats[[i, t, k, 0]] = px;
                    feats[[i, t, k, 1]] = py;
                    continue;
                }
                let m = if seen { 1.0 } else { 0.0 };
                feats[[i, t, k, 0]] = px * m;
                feats[[i, t, k, 1]] = py * m;
                if t > 0 {
                    let both = if seen && mask[[i, t - 1, k]] {
                        1.0
                    } else {
                        0.0
                    };
                    feats[[i, t, k, 2]] = (px - x[[i, t - 1, k, 0]]) * both;
                    feats[[i, t, k, 3]] = (py - x[[i, t - 1, k, 1]]) * both;
                }
                feats[[i, t, k, 4]] = m;
            }
            if let Some(t) = last {
                start[[i, k, 0]] = x[[i, t, k, 0]];
                start[[i, k, 1]] = x[[i, t, k, 1]];
            }
            if th >= 2 && mask[[i, th - 1, k]] && mask[[i, th - 2, k]] {
                velocity[[i, k, 0]] = x[[i, th - 1, k, 0]] - x[[i, th - 2, k, 0]];
                velocity[[i, k, 1]] = x[[i, th - 1, k, 1]] - x[[i, th - 2, k, 1]];
            }
        }
    }
    Prepared {
        feats,
        start,
        velocity,
        rotation,
    }
}

/// (cos, sin) of the angle of sample i's ego velocity over its last two steps; angle 0 where
/// either point is missing or the ego did not move.
fn heading_of(x: ArrayView4<f32>, mask: ArrayView3<bool>, i: usize) -> (f32, f32) {
    let th = x.shape()[1];
    if th < 2 || !(mask[[i, th - 1, 0]] && mask[[i, th - 2, 0]]) {
        return (1.0, 0.0);
    }
    let vx = x[[i, th - 1, 0, 0]] - x[[i, th - 2, 0, 0]];
    let vy = x[[i, th - 1, 0, 1]] - x[[i, th - 2, 0, 1]];
    if vx.abs() + vy.abs() <= 0.0 {
        return (1.0, 0.0);
    }
    let angle = vy.atan2(vx);
    (angle.cos(), angle.sin())
}

/// Every point of one sample (.., 2) turned counter-clockwise by the angle of (c, s), the
/// operation order of `motion.rotate`.
fn rotate<D: ndarray::Dimension>(mut points: ndarray::ArrayViewMut<f32, D>, c: f32, s: f32) {
    let last = Axis(points.ndim() - 1);
    for mut p in points.lanes_mut(last) {
        let (px, py) = (p[0], p[1]);
        p[0] = c * px - s * py;
        p[1] = s * px + c * py;
    }
}

/// Predictions (B, T_f, n, 2) back from the heading frame.
pub fn rotate_back(mut preds: ArrayViewMut4<f32>, rotation: &[(f32, f32)]) {
    for (i, &(c, s)) in rotation.iter().enumerate() {
        rotate(preds.index_axis_mut(Axis(0), i), c, s);
    }
}
