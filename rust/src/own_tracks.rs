//! F^ts's strangers in their own frame (`masi_model/evaluation/own_frame.py`): a member that
//! never came within `near_m` of the ego over the history, and that is itself the ego of a
//! window of the same step (same part and start), takes that window's ego track, moved by its
//! position relative to this ego. Everything else is copied as it is.
//!
//! Arithmetic as the numpy reference (`masi_fast.reference.cluster.strangers_own_tracks`):
//! squared gaps `dx * dx + dy * dy` in f64 from the f32 history, compared with `near_m²`;
//! the moved track `own + anchor` in f64. The first window of a (part, ego, start) is its own.

use std::collections::HashMap;

use ndarray::{Array4, ArrayView1, ArrayView2, ArrayView3, ArrayView4};

use crate::error::{shape_str, KernelError, KernelResult};

/// The windows' identities: part (scene), ego column, first step, members' columns (-1 fake).
pub struct WindowIds<'a> {
    pub part: ArrayView1<'a, i64>,
    pub ego: ArrayView1<'a, i64>,
    pub start: ArrayView1<'a, i64>,
    pub members: ArrayView2<'a, i64>,
}

/// `coords` (B, T_f, 1 + n*, 2) with every stranger's track from its own window.
///
/// # Errors
/// [`KernelError::Shape`] when the arrays do not share B and n* or have the wrong axes.
pub fn strangers_own_tracks(
    coords: ArrayView4<f64>,
    x: ArrayView4<f32>,
    x_mask: ArrayView3<bool>,
    anchor: ArrayView3<f32>,
    ids: &WindowIds,
    near_m: f64,
) -> KernelResult<Array4<f64>> {
    let (b, future, slots, xy) = coords.dim();
    let (xb, history, xs, xxy) = x.dim();
    let n = ids.members.ncols();
    let ok = xy == 2
        && slots >= 1
        && xxy == 2
        && (xb, xs) == (b, slots)
        && x_mask.dim() == (b, history, slots)
        && anchor.dim() == (b, slots, 2)
        && [
            ids.part.len(),
            ids.ego.len(),
            ids.start.len(),
            ids.members.nrows(),
        ] == [b; 4]
        && n + 1 == slots;
    if !ok {
        return Err(KernelError::Shape(format!(
            "coords (B, T_f, 1 + n*, 2), x (B, T_h, 1 + n*, 2), x_mask (B, T_h, 1 + n*), anchor \
             (B, 1 + n*, 2), part / ego / start (B,) and members (B, n*) must agree, got {}, {}, \
             {}, {}, {}, {}, {} and {}",
            shape_str(coords.shape()),
            shape_str(x.shape()),
            shape_str(x_mask.shape()),
            shape_str(anchor.shape()),
            shape_str(ids.part.shape()),
            shape_str(ids.ego.shape()),
            shape_str(ids.start.shape()),
            shape_str(ids.members.shape()),
        )));
    }
    let mut out = coords.to_owned();
    let mut first: HashMap<(i64, i64, i64), usize> = HashMap::with_capacity(b);
    for i in 0..b {
        first
            .entry((ids.part[i], ids.ego[i], ids.start[i]))
            .or_insert(i);
    }
    let limit = near_m * near_m;
    for i in 0..b {
        for j in 0..n {
            let m = ids.members[[i, j]];
            if m < 0 {
                continue;
            }
            let Some(&own) = first.get(&(ids.part[i], m, ids.start[i])) else {
                continue;
            };
            let mut closest = f64::INFINITY;
            for t in 0..history {
                if !(x_mask[[i, t, 0]] && x_mask[[i, t, 1 + j]]) {
                    continue;
                }
                let dx = f64::from(x[[i, t, 1 + j, 0]]) - f64::from(x[[i, t, 0, 0]]);
                let dy = f64::from(x[[i, t, 1 + j, 1]]) - f64::from(x[[i, t, 0, 1]]);
                closest = closest.min(dx * dx + dy * dy);
            }
            if closest > limit {
                let shift = [
                    f64::from(anchor[[i, 1 + j, 0]]),
                    f64::from(anchor[[i, 1 + j, 1]]),
                ];
                for t in 0..future {
                    for c in 0..2 {
                        out[[i, t, 1 + j, c]] = coords[[own, t, 0, c]] + shift[c];
                    }
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array1, Array2, Array3};

    /// The kernel on owned arrays, `near_m` 1.2; `ids` = part, ego, start.
    fn run(
        coords: &Array4<f64>,
        x: &Array4<f32>,
        mask: &Array3<bool>,
        anchor: &Array3<f32>,
        ids: &[Array1<i64>; 3],
        members: &Array2<i64>,
    ) -> KernelResult<Array4<f64>> {
        let ids = WindowIds {
            part: ids[0].view(),
            ego: ids[1].view(),
            start: ids[2].view(),
            members: members.view(),
        };
        strangers_own_tracks(
            coords.view(),
            x.view(),
            mask.view(),
            anchor.view(),
            &ids,
            1.2,
        )
    }

    #[test]
    fn a_stranger_takes_its_own_track_and_a_companion_keeps_its_own() {
        // window 0: ego 5 with members 7 (2 m away, has window 1) and 8 (1 m away, window 2)
        let coords = Array4::from_shape_fn((3, 2, 3, 2), |(i, t, s, c)| {
            (100 * i + 10 * t + 2 * s + c) as f64
        });
        let mut x = Array4::<f32>::zeros((3, 2, 3, 2));
        for t in 0..2 {
            x[[0, t, 1, 0]] = 2.0;
            x[[0, t, 2, 0]] = 1.0;
        }
        let mask = Array3::from_elem((3, 2, 3), true);
        let anchor = x.index_axis(ndarray::Axis(1), 1).to_owned();
        let (part, start) = (Array1::zeros(3), Array1::from_elem(3, 4));
        let ego = Array1::from(vec![5, 7, 8]);
        let members = Array2::from_shape_vec((3, 2), vec![7, 8, -1, -1, -1, -1]).unwrap();
        let ids = [part, ego, start];
        let out = run(&coords, &x, &mask, &anchor, &ids, &members).unwrap();
        for t in 0..2 {
            assert_eq!(out[[0, t, 1, 0]], coords[[1, t, 0, 0]] + 2.0);
            assert_eq!(out[[0, t, 1, 1]], coords[[1, t, 0, 1]]);
            assert_eq!(out[[0, t, 2, 0]], coords[[0, t, 2, 0]]);
        }
        let mut changed = out.clone();
        changed
            .slice_mut(ndarray::s![0, .., 1, ..])
            .assign(&coords.slice(ndarray::s![0, .., 1, ..]));
        assert_eq!(changed, coords);
    }

    #[test]
    fn shapes_that_disagree_are_refused() {
        let coords = Array4::<f64>::zeros((2, 2, 3, 2));
        let x = Array4::<f32>::zeros((2, 2, 4, 2));
        let mask = Array3::from_elem((2, 2, 3), true);
        let anchor = Array3::<f32>::zeros((2, 3, 2));
        let ids = [Array1::zeros(2), Array1::zeros(2), Array1::zeros(2)];
        let members = Array2::<i64>::zeros((2, 2));
        let got = run(&coords, &x, &mask, &anchor, &ids, &members);
        assert!(matches!(got, Err(KernelError::Shape(_))));
    }
}
