//! Radial clusters and training samples (Sec. III-C of the paper).
//!
//! A *sample* is (ego r, window start s): r is present for the whole window of
//! `history + future` steps starting at s; its *members* are the other agents within the
//! radius R of r (distance <= R, both present) at any step of the membership span (the history,
//! or the whole window), ordered by distance to r at the last history step (absent ones after
//! the present ones, ties and absentees by column index), capped and padded to n* with fake
//! members (-1). [`frame_samples`] builds the same clusters for the one window that ends at the
//! last step of a buffer, with no future steps: the causal, online case.
//!
//! The neighbour search uses a uniform grid with cell = R (sorted cell keys, 3 x 3 cells per
//! agent), parallel over time steps; samples are built in parallel over window starts. The
//! window kernels gather positions relative to the ego's last history position and turn them
//! into QTC indices through one function ([`labels_into`]), which also scores predicted
//! coordinates, so true and predicted labels follow the identical rules.
//!
//! Distances are `sqrt(dx * dx + dy * dy)` so that the pure-Python reference agrees bit for bit.

use ndarray::{Array2, Array3, Array4, ArrayView1, ArrayView2, ArrayView3, Axis};
use rayon::prelude::*;

use crate::error::{filled, shape_str, shaped, KernelError, KernelResult};
use crate::qtc::{self, is_present, QtcParams};

// Below these sizes a kernel runs on the calling thread: waking the pool costs more than the
// work (the online predictor's one window of a few steps and a few dozen samples; on a busy
// machine a wake-up can take milliseconds).
const MIN_STEPS: usize = 8;
const MIN_SAMPLES: usize = 64;

/// Which steps make an agent a member of a cluster.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Membership {
    /// Within R of the ego at any history step (no look-ahead).
    History,
    /// Within R at any step of the window (history and future; leaks who will enter).
    Window,
}

/// Parameters of [`build_samples`]. The Python wrapper checks them (radius > 0 and finite,
/// history >= 1, future >= 1, stride >= 1, max_members >= 1); the kernel itself only needs
/// the window to fit in the scene ([`SampleSpec::window`]) and treats stride 0 as 1 and
/// history 0 as no samples.
#[derive(Clone, Copy, Debug)]
pub struct SampleSpec {
    pub radius: f64,
    pub history: usize,
    pub future: usize,
    pub stride: usize,
    pub max_members: Option<usize>,
    pub membership: Membership,
}

/// The samples: ego and start (S,), members (S, n*) with -1 for fake members.
#[derive(Debug)]
pub struct SampleSet {
    pub ego: Vec<i64>,
    pub start: Vec<i64>,
    pub members: Array2<i64>,
}

#[inline]
fn point(tracks: &ArrayView3<f64>, t: usize, a: usize) -> [f64; 2] {
    [tracks[[t, a, 0]], tracks[[t, a, 1]]]
}

#[inline]
fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    (dx * dx + dy * dy).sqrt()
}

/// Neighbours within R of every agent at one step, in compressed rows.
#[derive(Debug, Default)]
struct StepNeighbours {
    offsets: Vec<u32>,
    list: Vec<u32>,
}

impl StepNeighbours {
    #[inline]
    fn of(&self, a: usize) -> &[u32] {
        if self.offsets.is_empty() {
            return &[];
        }
        &self.list[self.offsets[a] as usize..self.offsets[a + 1] as usize]
    }
}

#[inline]
fn cell(v: f64, radius: f64) -> i64 {
    // Cells a millionth wider than R: two points at most R apart then always lie in
    // neighbouring cells (with width R, -4e-17 and R fell two cells apart by rounding).
    // Saturating float -> int cast: huge coordinates share an edge cell, and the exact
    // distance test below still decides.
    (v / (radius * (1.0 + 1e-6))).floor() as i64
}

/// Pairs within `radius` at one step via a uniform grid (cells just wider than radius).
fn neighbours_at(row: ArrayView2<f64>, radius: f64) -> StepNeighbours {
    let n = row.dim().0;
    let mut cells: Vec<(i64, i64, u32)> = (0..n)
        .filter(|&a| !(row[[a, 0]].is_nan() || row[[a, 1]].is_nan()))
        .map(|a| {
            (
                cell(row[[a, 0]], radius),
                cell(row[[a, 1]], radius),
                a as u32,
            )
        })
        .collect();
    cells.sort_unstable();
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for &(cx, cy, a) in &cells {
        let pa = [row[[a as usize, 0]], row[[a as usize, 1]]];
        for dx in -1i64..=1 {
            let Some(x) = cx.checked_add(dx) else {
                continue;
            };
            for dy in -1i64..=1 {
                let Some(y) = cy.checked_add(dy) else {
                    continue;
                };
                let lo = cells.partition_point(|&(qx, qy, _)| (qx, qy) < (x, y));
                let hi = lo + cells[lo..].partition_point(|&(qx, qy, _)| (qx, qy) == (x, y));
                for &(_, _, b) in &cells[lo..hi] {
                    if b == a {
                        continue;
                    }
                    let pb = [row[[b as usize, 0]], row[[b as usize, 1]]];
                    if distance(pa, pb) <= radius {
                        pairs.push((a, b));
                    }
                }
            }
        }
    }
    let mut offsets = vec![0u32; n + 1];
    for &(a, _) in &pairs {
        offsets[a as usize + 1] += 1;
    }
    for i in 0..n {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut list = vec![0u32; pairs.len()];
    for &(a, b) in &pairs {
        list[fill[a as usize] as usize] = b;
        fill[a as usize] += 1;
    }
    StepNeighbours { offsets, list }
}

/// Samples of one window start: egos and their (uncapped) member lists, flattened.
#[derive(Default)]
struct StartSamples {
    egos: Vec<u32>,
    offsets: Vec<usize>,
    members: Vec<u32>,
}

impl SampleSpec {
    /// The window history + future, checked to fit in a scene of `t_len` steps.
    ///
    /// # Errors
    /// [`KernelError::Value`] when the sum overflows or exceeds `t_len`.
    pub fn window(&self, t_len: usize) -> KernelResult<usize> {
        let (history, future) = (self.history, self.future);
        let w = history.checked_add(future).ok_or_else(|| {
            KernelError::Value(format!(
                "history + future overflows: history={history}, future={future}"
            ))
        })?;
        if w > t_len {
            return Err(KernelError::Value(format!(
                "the window history + future = {w} steps is longer than the scene (tracks has \
                 T = {t_len} steps)"
            )));
        }
        Ok(w)
    }
}

/// `Err(KernelError::Shape)` unless `flags` has one entry per agent column (`what` names it).
fn check_flags(flags: usize, n: usize, what: &str) -> KernelResult<()> {
    if flags != n {
        return Err(KernelError::Shape(format!(
            "{what} must have shape (N,) = ({n},), one flag per agent column, got ({flags},)"
        )));
    }
    Ok(())
}

/// Enumerate every sample of a scene (see the module docs). `is_static` has length N.
///
/// # Errors
/// [`KernelError::Shape`] when tracks is not (T, N, 2) or `is_static` not (N,);
/// [`KernelError::Value`] when the window overflows or is longer than the scene;
/// [`KernelError::Size`] when the (S, n*) member array does not fit in memory (e.g. a huge
/// `max_members`).
pub fn build_samples(
    tracks: ArrayView3<f64>,
    is_static: ArrayView1<bool>,
    spec: &SampleSpec,
) -> KernelResult<SampleSet> {
    let (t_len, n) = qtc::check_tracks(&tracks, "tracks")?;
    check_flags(is_static.len(), n, "static")?;
    let w = spec.window(t_len)?;
    let starts: Vec<usize> = if spec.history == 0 {
        Vec::new()
    } else {
        (0..=t_len - w).step_by(spec.stride.max(1)).collect()
    };
    let can_be_ego: Vec<bool> = is_static.iter().map(|&s| !s).collect();
    samples_at(tracks, &can_be_ego, spec, &starts)
}

/// The samples of the one window of `history` steps that ends at the last step of `tracks`,
/// with no future steps: what an online predictor can build at that step. The members follow
/// the history rule of [`build_samples`] (found over the window, ordered at its last step,
/// capped and padded to n*), so for the same window and n* they are those of
/// `build_samples(.., Membership::History)`; an ego is any agent with `can_be_ego` that is
/// present at every step of the window. No samples when `history` is 0.
///
/// # Errors
/// [`KernelError::Shape`] when tracks is not (T, N, 2) or `can_be_ego` not (N,);
/// [`KernelError::Value`] when `history` exceeds T; [`KernelError::Size`] when the (S, n*)
/// member array does not fit in memory.
pub fn frame_samples(
    tracks: ArrayView3<f64>,
    can_be_ego: ArrayView1<bool>,
    radius: f64,
    history: usize,
    max_members: Option<usize>,
) -> KernelResult<SampleSet> {
    let (t_len, n) = qtc::check_tracks(&tracks, "tracks")?;
    check_flags(can_be_ego.len(), n, "egos")?;
    if history > t_len {
        return Err(KernelError::Value(format!(
            "history = {history} steps is longer than the buffer (tracks has T = {t_len} steps)"
        )));
    }
    let spec = SampleSpec {
        radius,
        history,
        future: 0,
        stride: 1,
        max_members,
        membership: Membership::History,
    };
    let starts: Vec<usize> = if history == 0 {
        Vec::new()
    } else {
        vec![t_len - history]
    };
    let flags: Vec<bool> = can_be_ego.iter().copied().collect();
    samples_at(tracks, &flags, &spec, &starts)
}

/// The samples of the windows starting at `starts` (each inside the scene): egos are the
/// agents with `can_be_ego` present for the whole window, members as in the module docs.
fn samples_at(
    tracks: ArrayView3<f64>,
    can_be_ego: &[bool],
    spec: &SampleSpec,
    starts: &[usize],
) -> KernelResult<SampleSet> {
    let (t_len, n, _) = tracks.dim();
    check_flags(can_be_ego.len(), n, "the ego flags")?;
    let w = spec.history + spec.future;
    if starts.iter().any(|&s0| s0 + w > t_len) {
        return Err(KernelError::Value(format!(
            "a window of {w} steps does not fit in tracks of T = {t_len}"
        )));
    }
    let span = match spec.membership {
        Membership::History => spec.history,
        Membership::Window => w,
    };
    let scene = Windows {
        tracks,
        present: presence_counts(tracks),
        neighbours: neighbours_of_spans(tracks, starts, span, spec.radius),
        can_be_ego,
        history: spec.history,
        window: w,
        span,
    };
    let per_start: Vec<StartSamples> = starts
        .par_iter()
        .map_init(
            || (vec![false; n], Vec::new()),
            |(seen, cand), &s0| scene.samples_of_start(s0, seen, cand),
        )
        .collect();
    assemble(&per_start, starts, spec.max_members)
}

/// What the samples of every start are read from.
struct Windows<'a> {
    tracks: ArrayView3<'a, f64>,
    /// Presence prefix counts, (T + 1) x N: agent a is present at every step of s0..s1 iff
    /// `present[s1 * N + a] - present[s0 * N + a] == s1 - s0`.
    present: Vec<u32>,
    /// The neighbours within R at each step some membership span covers (empty elsewhere).
    neighbours: Vec<StepNeighbours>,
    can_be_ego: &'a [bool],
    history: usize,
    window: usize,
    span: usize,
}

/// Presence prefix counts per agent (see [`Windows::present`]).
fn presence_counts(tracks: ArrayView3<f64>) -> Vec<u32> {
    let (t_len, n, _) = tracks.dim();
    let mut count = vec![0u32; (t_len + 1) * n];
    for t in 0..t_len {
        for a in 0..n {
            let here = is_present(point(&tracks, t, a)) as u32;
            count[(t + 1) * n + a] = count[t * n + a] + here;
        }
    }
    count
}

/// Neighbour lists of the steps some membership span `s0 .. s0 + span` covers, in parallel.
fn neighbours_of_spans(
    tracks: ArrayView3<f64>,
    starts: &[usize],
    span: usize,
    radius: f64,
) -> Vec<StepNeighbours> {
    let t_len = tracks.dim().0;
    let mut needed = vec![false; t_len];
    for &s0 in starts {
        needed[s0..s0 + span].iter_mut().for_each(|x| *x = true);
    }
    (0..t_len)
        .into_par_iter()
        .with_min_len(MIN_STEPS)
        .map(|t| {
            if needed[t] {
                neighbours_at(tracks.index_axis(Axis(0), t), radius)
            } else {
                StepNeighbours::default()
            }
        })
        .collect()
}

impl Windows<'_> {
    /// The egos of the window starting at `s0` and their members, ordered (uncapped).
    /// `seen` (N, all false) and `cand` are scratch, left as they were found.
    fn samples_of_start(
        &self,
        s0: usize,
        seen: &mut [bool],
        cand: &mut Vec<(bool, f64, u32)>,
    ) -> StartSamples {
        let n = self.can_be_ego.len();
        let (w, last) = (self.window, s0 + self.history - 1);
        let mut out = StartSamples {
            offsets: vec![0],
            ..Default::default()
        };
        for r in 0..n {
            let stays = self.present[(s0 + w) * n + r] - self.present[s0 * n + r] == w as u32;
            if !(self.can_be_ego[r] && stays) {
                continue;
            }
            cand.clear();
            let pr = point(&self.tracks, last, r);
            for nb in &self.neighbours[s0..s0 + self.span] {
                for &h in nb.of(r) {
                    if !seen[h as usize] {
                        seen[h as usize] = true;
                        let ph = point(&self.tracks, last, h as usize);
                        let absent = !is_present(ph);
                        let d = if absent { 0.0 } else { distance(pr, ph) };
                        cand.push((absent, d, h));
                    }
                }
            }
            // Present before absent, then by distance, then by column.
            cand.sort_unstable_by(|a, b| {
                a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2))
            });
            for &(_, _, h) in cand.iter() {
                seen[h as usize] = false;
                out.members.push(h);
            }
            out.egos.push(r as u32);
            out.offsets.push(out.members.len());
        }
        out
    }
}

/// The samples of every start in one [`SampleSet`], ordered by start then ego, members capped
/// and padded to n* (`max_members`, default the largest cluster, at least 1).
///
/// # Errors
/// [`KernelError::Size`] when the (S, n*) member array does not fit in memory.
fn assemble(
    per_start: &[StartSamples],
    starts: &[usize],
    max_members: Option<usize>,
) -> KernelResult<SampleSet> {
    let largest = per_start
        .iter()
        .flat_map(|p| p.offsets.windows(2).map(|o| o[1] - o[0]))
        .max()
        .unwrap_or(0);
    let n_star = max_members.unwrap_or(largest.max(1));
    let total: usize = per_start.iter().map(|p| p.egos.len()).sum();
    let mut ego = Vec::with_capacity(total);
    let mut start = Vec::with_capacity(total);
    let cells = filled(
        total.checked_mul(n_star),
        -1i64,
        "build_samples members (S, n*)",
    )?;
    let mut members: Array2<i64> = shaped((total, n_star), cells, "build_samples members")?;
    let mut row = 0;
    for (p, &s0) in per_start.iter().zip(starts) {
        for (i, &r) in p.egos.iter().enumerate() {
            ego.push(r as i64);
            start.push(s0 as i64);
            let list = &p.members[p.offsets[i]..p.offsets[i + 1]];
            for (j, &h) in list.iter().take(n_star).enumerate() {
                members[[row, j]] = h as i64;
            }
            row += 1;
        }
    }
    Ok(SampleSet {
        ego,
        start,
        members,
    })
}

/// One validated sample: ego column, window start, member columns (-1 = fake).
#[derive(Clone, Copy)]
pub struct SampleRef<'a> {
    pub ego: usize,
    pub start: usize,
    pub members: ArrayView1<'a, i64>,
}

/// A scene as one contiguous (T, N, 2) buffer.
struct Scene<'a> {
    data: &'a [f64],
    n: usize,
}

impl Scene<'_> {
    #[inline]
    fn at(&self, t: usize, a: usize) -> [f64; 2] {
        let i = (t * self.n + a) * 2;
        [self.data[i], self.data[i + 1]]
    }
}

/// Positions of steps `first .. first + len` (steps < 0 are NaN) of the ego (slot 0) and the
/// members (slot 1 + j) minus the ego's position at `anchor`, NaN where absent or fake,
/// written into `out` laid out as (len, 1 + n*, 2). With `skip_fake`, the slots of fake
/// members are left untouched (for callers that never read them).
fn fill_relative(
    scene: &Scene,
    sample: SampleRef,
    first: isize,
    anchor: usize,
    skip_fake: bool,
    out: &mut [f64],
) {
    let a = scene.at(anchor, sample.ego);
    let slots = 1 + sample.members.len();
    let len = out.len() / (2 * slots);
    for slot in 0..slots {
        let agent = if slot == 0 {
            sample.ego as i64
        } else {
            sample.members[slot - 1]
        };
        if skip_fake && agent < 0 {
            continue;
        }
        for i in 0..len {
            let t = first + i as isize;
            let p = if t < 0 || agent < 0 {
                [f64::NAN, f64::NAN]
            } else {
                scene.at(t as usize, agent as usize)
            };
            // A point with one NaN coordinate is absent as a whole.
            let p = if is_present(p) {
                p
            } else {
                [f64::NAN, f64::NAN]
            };
            let o = (i * slots + slot) * 2;
            out[o] = p[0] - a[0];
            out[o + 1] = p[1] - a[1];
        }
    }
}

/// QTC indices of one coordinate window `coords` laid out as (T, slots, 2), written into
/// `out` as (T-1, slots-1): entry [τ-1, j] is the state of (slot 0, slot 1 + j) for the
/// motion τ-1 -> τ; impossible where a point is NaN or the distance at τ exceeds `radius`.
///
/// `active[j] == false` declares member j fake: its column is impossible without reading its
/// coordinates (which would be NaN, giving the same answer).
pub(crate) fn labels_into(
    coords: &[f64],
    slots: usize,
    active: Option<&ArrayView1<i64>>,
    radius: f64,
    p: &QtcParams,
    out: &mut [u16],
) {
    let t_len = coords.len() / (2 * slots);
    let m = p.variant.symbols();
    let impossible = p.variant.real_states();
    let at = |t: usize, s: usize| {
        let i = (t * slots + s) * 2;
        [coords[i], coords[i + 1]]
    };
    let mut buf = [0i8; 6];
    let members = slots - 1;
    out.fill(impossible);
    for j in 0..members {
        if active.is_some_and(|a| a[j] < 0) {
            continue;
        }
        for tau in 1..t_len {
            let (l0, l1) = (at(tau - 1, 1 + j), at(tau, 1 + j));
            if !(is_present(l0) && is_present(l1)) {
                continue;
            }
            let (k0, k1) = (at(tau - 1, 0), at(tau, 0));
            if !(is_present(k0) && is_present(k1)) || distance(k1, l1) > radius {
                continue;
            }
            qtc::pair_state(k0, k1, l0, l1, p, &mut buf[..m]);
            out[(tau - 1) * members + j] =
                qtc::state_index(ArrayView1::from(&buf[..m])).unwrap_or(impossible);
        }
    }
}

/// Relative coordinates of the listed samples: (B, W, 1 + n*, 2), anchor = the ego at the
/// last history step. Samples must be validated (columns in range, window inside the scene).
///
/// # Errors
/// [`KernelError::Size`] when the output does not fit in memory.
pub fn coord_windows(
    tracks: ArrayView3<f64>,
    samples: &[SampleRef],
    history: usize,
    future: usize,
    n_star: usize,
) -> KernelResult<Array4<f64>> {
    let per = window_cells(history, future, n_star, "coord_windows")?[0];
    let w = history + future; // within 64 bits: checked by window_cells
    let tracks = tracks.as_standard_layout();
    let scene = Scene {
        data: tracks.as_slice().unwrap_or(&[]),
        n: tracks.dim().1,
    };
    let mut data = filled(
        samples.len().checked_mul(per),
        0.0f64,
        "coord_windows (B, W, 1 + n*, 2)",
    )?;
    if per > 0 && !samples.is_empty() {
        data.par_chunks_mut(per)
            .zip(samples.par_iter())
            .with_min_len(MIN_SAMPLES)
            .for_each(|(o, &smp)| {
                fill_relative(
                    &scene,
                    smp,
                    smp.start as isize,
                    (smp.start + history).saturating_sub(1),
                    false,
                    o,
                )
            });
    }
    shaped((samples.len(), w, 1 + n_star, 2), data, "coord_windows")
}

/// The values per sample of a window of `history + future` steps and `n_star` members: its
/// coordinates (W (1 + n*) 2), its labels (W n*) and the labels' buffer ((W + 1) (1 + n*) 2),
/// or a [`KernelError::Size`] when one of them passes 64 bits (a hand-built `Samples` may hold
/// any sizes, and an empty batch allocates nothing that would catch them).
fn window_cells(
    history: usize,
    future: usize,
    n_star: usize,
    what: &str,
) -> KernelResult<[usize; 3]> {
    let w = history.checked_add(future);
    let series = n_star.checked_add(1);
    let sizes = w.zip(series).and_then(|(w, s)| {
        Some([
            w.checked_mul(s)?.checked_mul(2)?,
            w.checked_mul(n_star)?,
            w.checked_add(1)?.checked_mul(s)?.checked_mul(2)?,
        ])
    });
    sizes.ok_or_else(|| {
        KernelError::Size(format!(
            "{what}: windows of {history} + {future} steps and {n_star} members are too large"
        ))
    })
}

/// QTC indices of a batch of coordinate windows (B, T, 1 + n*, 2) -> (B, T-1, n*), the rules
/// of [`labels_into`]. T >= 1 and 1 + n* >= 1.
///
/// # Errors
/// [`KernelError::Shape`] for coords of another shape; [`KernelError::Size`] when the output
/// does not fit in memory.
pub fn qtc_from_coords(
    coords: ndarray::ArrayView4<f64>,
    radius: f64,
    p: &QtcParams,
) -> KernelResult<Array3<u16>> {
    let (b, t_len, slots, xy) = coords.dim();
    if xy != 2 || t_len < 1 || slots < 1 {
        return Err(KernelError::Shape(format!(
            "coords must have shape (B, T, 1 + n*, 2) with T >= 1 and at least the ego slot, \
             got {}",
            shape_str(coords.shape())
        )));
    }
    let coords = coords.as_standard_layout();
    let flat = coords.as_slice().unwrap_or(&[]);
    let (t_out, members) = (t_len.saturating_sub(1), slots.saturating_sub(1));
    let per_in = t_len * slots * 2;
    let per_out = t_out * members;
    let mut data = filled(
        b.checked_mul(per_out),
        0u16,
        "qtc_from_coords (B, T - 1, n*)",
    )?;
    if per_out > 0 {
        data.par_chunks_mut(per_out)
            .zip(flat.par_chunks(per_in))
            .with_min_len(MIN_SAMPLES)
            .for_each(|(o, c)| labels_into(c, slots, None, radius, p, o));
    }
    shaped((b, t_out, members), data, "qtc_from_coords")
}

/// QTC indices of the listed samples: (B, W, n*). Entry [b, τ, j] is the state of
/// (ego, member j) for the motion start+τ-1 -> start+τ, computed from the same relative
/// coordinates as [`coord_windows`] (extended by step start - 1) through [`labels_into`].
///
/// # Errors
/// [`KernelError::Size`] when the output does not fit in memory.
pub fn qtc_windows(
    tracks: ArrayView3<f64>,
    samples: &[SampleRef],
    history: usize,
    future: usize,
    n_star: usize,
    radius: f64,
    p: &QtcParams,
) -> KernelResult<Array3<u16>> {
    let [_, per, buf] = window_cells(history, future, n_star, "qtc_windows")?;
    let w = history + future; // within 64 bits: checked by window_cells
    let tracks = tracks.as_standard_layout();
    let scene = Scene {
        data: tracks.as_slice().unwrap_or(&[]),
        n: tracks.dim().1,
    };
    let mut data = filled(
        samples.len().checked_mul(per),
        0u16,
        "qtc_windows (B, W, n*)",
    )?;
    // an empty batch makes no buffer (rayon would make one for no sample)
    if per > 0 && !samples.is_empty() {
        data.par_chunks_mut(per)
            .zip(samples.par_iter())
            .with_min_len(MIN_SAMPLES)
            .for_each_init(
                || vec![0.0f64; buf],
                |buf, (o, &smp)| {
                    let (first, anchor) = (
                        smp.start as isize - 1,
                        (smp.start + history).saturating_sub(1),
                    );
                    fill_relative(&scene, smp, first, anchor, true, buf);
                    labels_into(buf, 1 + n_star, Some(&smp.members), radius, p, o);
                },
            );
    }
    shaped((samples.len(), w, n_star), data, "qtc_windows")
}

/// The sample arrays (ego, start, members) of a scene of `t_len` steps and `n` agents, checked
/// to agree in length; [`SampleArrays::row`] checks one sample against the scene.
pub struct SampleArrays<'a> {
    ego: ArrayView1<'a, i64>,
    start: ArrayView1<'a, i64>,
    members: ArrayView2<'a, i64>,
    t_len: usize,
    n: usize,
    window: i64,
}

impl<'a> SampleArrays<'a> {
    /// # Errors
    /// [`KernelError::Shape`] when the arrays disagree in length, [`KernelError::Value`] when
    /// history + future overflows.
    pub fn new(
        ego: ArrayView1<'a, i64>,
        start: ArrayView1<'a, i64>,
        members: ArrayView2<'a, i64>,
        (t_len, n): (usize, usize),
        history: usize,
        future: usize,
    ) -> KernelResult<Self> {
        let count = ego.len();
        if start.len() != count || members.dim().0 != count {
            return Err(KernelError::Shape(format!(
                "samples are inconsistent: ego has {count} rows, start {}, members {}",
                start.len(),
                members.dim().0
            )));
        }
        if history == 0 {
            // The anchor is the last history step, start + history - 1.
            return Err(KernelError::Value(
                "history must be >= 1 step (the anchor is its last step), got 0".to_string(),
            ));
        }
        let window = history
            .checked_add(future)
            .and_then(|w| i64::try_from(w).ok())
            .ok_or_else(|| {
                KernelError::Value(format!("history + future = {history} + {future} overflows"))
            })?;
        Ok(SampleArrays {
            ego,
            start,
            members,
            t_len,
            n,
            window,
        })
    }

    /// Number of samples S.
    pub fn len(&self) -> usize {
        self.ego.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.ego.is_empty()
    }

    /// Sample `i`, checked: a sample index whose ego and members are agent columns (members
    /// may be -1, fake) and whose window lies inside the scene.
    ///
    /// # Errors
    /// [`KernelError::Value`] naming the row and the offending entry.
    pub fn row(&self, i: usize) -> KernelResult<SampleRef<'a>> {
        let (count, n, t_len, w) = (self.len(), self.n, self.t_len, self.window);
        if i >= count {
            return Err(KernelError::Value(format!(
                "rows holds {i}, not a sample index (there are {count} samples)"
            )));
        }
        let (e, s0) = (self.ego[i], self.start[i]);
        if !(0..n as i64).contains(&e) {
            return Err(KernelError::Value(format!(
                "samples.ego[{i}] = {e} is not an agent column (tracks has N = {n})"
            )));
        }
        // s0 > T - w, not s0 + w > T: a huge start must not wrap around.
        if s0 < 0 || s0 > t_len as i64 - w {
            return Err(KernelError::Value(format!(
                "samples.start[{i}] = {s0}: the window of {w} steps does not fit in tracks of T = {t_len}"
            )));
        }
        let row = self.members.index_axis_move(Axis(0), i);
        if let Some(&bad) = row.iter().find(|&&v| !(-1..n as i64).contains(&v)) {
            return Err(KernelError::Value(format!(
                "samples.members[{i}] holds {bad}: members must be agent columns 0..{n} or -1 (fake)"
            )));
        }
        Ok(SampleRef {
            ego: e as usize,
            start: s0 as usize,
            members: row,
        })
    }

    /// The listed samples, each checked by [`SampleArrays::row`].
    ///
    /// # Errors
    /// The first row's error.
    pub fn rows(&self, rows: &[usize]) -> KernelResult<Vec<SampleRef<'a>>> {
        rows.iter().map(|&i| self.row(i)).collect()
    }

    /// Check every sample without collecting them (in parallel; the error names the first bad
    /// sample).
    ///
    /// # Errors
    /// The first bad sample's error.
    pub fn check_all(&self) -> KernelResult<()> {
        let all_ok = (0..self.len())
            .into_par_iter()
            .with_min_len(1024)
            .all(|i| self.row(i).is_ok());
        if all_ok {
            return Ok(());
        }
        (0..self.len()).try_for_each(|i| self.row(i).map(|_| ()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qtc::{Definition, Variant};
    use ndarray::{s, Array3};

    fn spec(radius: f64, history: usize, future: usize) -> SampleSpec {
        SampleSpec {
            radius,
            history,
            future,
            stride: 1,
            max_members: None,
            membership: Membership::History,
        }
    }

    /// Three agents on a line at x = 0, 1, 3 for 4 steps; agent 2 absent at step 3.
    fn scene() -> Array3<f64> {
        let mut t = Array3::<f64>::zeros((4, 3, 2));
        for step in 0..4 {
            t[[step, 1, 0]] = 1.0;
            t[[step, 2, 0]] = 3.0;
        }
        t[[3, 2, 0]] = f64::NAN;
        t[[3, 2, 1]] = f64::NAN;
        t
    }

    #[test]
    fn counts_and_members() {
        let tracks = scene();
        let stat = ndarray::Array1::from_elem(3, false);
        let out = build_samples(tracks.view(), stat.view(), &spec(2.0, 2, 1)).unwrap();
        // Windows of 3 steps: starts 0, 1. Agent 2 is absent at step 3 -> only start 0.
        assert_eq!(out.start, vec![0, 0, 0, 1, 1]);
        assert_eq!(out.ego, vec![0, 1, 2, 0, 1]);
        assert_eq!(out.members.dim(), (5, 2));
        assert_eq!(out.members.row(0).to_vec(), vec![1, -1]);
        // Agent 1 sees 0 (d = 1) and 2 (d = 2) -> ordered by distance.
        assert_eq!(out.members.row(1).to_vec(), vec![0, 2]);
        assert_eq!(out.members.row(2).to_vec(), vec![1, -1]);
    }

    #[test]
    fn frame_samples_are_the_history_rule_at_the_last_step() {
        let tracks = scene();
        let stat = ndarray::Array1::from_elem(3, false);
        let mut spec3 = spec(2.0, 2, 1);
        spec3.max_members = Some(2);
        let all = build_samples(tracks.view(), stat.view(), &spec3).unwrap();
        // The window of steps 0..2 (start 0) ends at step 1: the first two steps.
        let head = tracks.slice(s![..2, .., ..]);
        let ego_ok = ndarray::Array1::from_elem(3, true);
        let online = frame_samples(head, ego_ok.view(), 2.0, 2, Some(2)).unwrap();
        assert_eq!(online.start, vec![0, 0, 0]);
        assert_eq!(online.ego, vec![0, 1, 2]);
        for (i, &e) in online.ego.iter().enumerate() {
            let row = (0..all.ego.len())
                .find(|&j| all.ego[j] == e && all.start[j] == 0)
                .unwrap();
            assert_eq!(online.members.row(i), all.members.row(row));
        }
        // Agent 2 is absent at step 3: no ego of the window 2..4; ego flags are obeyed.
        let mut flags = ndarray::Array1::from_elem(3, true);
        flags[0] = false;
        let late = frame_samples(tracks.view(), flags.view(), 2.0, 2, Some(2)).unwrap();
        assert_eq!(late.ego, vec![1]);
        assert_eq!(late.start, vec![2]);
        assert_eq!(late.members.row(0).to_vec(), vec![0, 2]);
        // A window longer than the buffer and a wrong flag count are refused; history 0 has
        // no samples.
        let err = frame_samples(head, ego_ok.view(), 2.0, 3, None).unwrap_err();
        assert!(matches!(err, KernelError::Value(_)));
        let none = frame_samples(head, ego_ok.view(), 2.0, 0, None).unwrap();
        assert!(none.ego.is_empty() && none.members.dim() == (0, 1));
        let short = ndarray::Array1::from_elem(2, true);
        let err = frame_samples(head, short.view(), 2.0, 2, None).unwrap_err();
        assert!(matches!(err, KernelError::Shape(_)));
    }

    #[test]
    fn sample_rows_refuse_huge_values_without_wrapping() {
        let members = ndarray::Array2::<i64>::from_elem((1, 1), -1);
        let ego = ndarray::Array1::from(vec![0i64]);
        for s0 in [i64::MAX, i64::MAX - 1, 2, -1, i64::MIN] {
            let start = ndarray::Array1::from(vec![s0]);
            let arrays =
                SampleArrays::new(ego.view(), start.view(), members.view(), (4, 3), 2, 1).unwrap();
            assert!(
                matches!(arrays.row(0), Err(KernelError::Value(_))),
                "start {s0}"
            );
            assert!(arrays.check_all().is_err());
        }
        let start = ndarray::Array1::from(vec![0i64]);
        let r = SampleArrays::new(
            ego.view(),
            start.view(),
            members.view(),
            (4, 3),
            usize::MAX,
            2,
        );
        assert!(matches!(r, Err(KernelError::Value(_))));
        let ok = SampleArrays::new(ego.view(), start.view(), members.view(), (4, 3), 2, 1).unwrap();
        assert!(ok.row(0).is_ok() && ok.check_all().is_ok());
        assert!(matches!(ok.row(1), Err(KernelError::Value(_))));
    }

    #[test]
    fn inconsistent_sample_arrays_are_a_shape_error() {
        let members = ndarray::Array2::<i64>::from_elem((2, 1), -1);
        let ego = ndarray::Array1::from(vec![0i64, 1]);
        let start = ndarray::Array1::from(vec![0i64]);
        let r = SampleArrays::new(ego.view(), start.view(), members.view(), (4, 3), 2, 1);
        assert!(matches!(r, Err(KernelError::Shape(_))));
    }

    #[test]
    fn grid_matches_all_pairs() {
        let mut tracks = Array3::<f64>::zeros((1, 40, 2));
        for a in 0..40 {
            tracks[[0, a, 0]] = ((a * 37) % 11) as f64 * 0.7 - 3.0;
            tracks[[0, a, 1]] = ((a * 17) % 13) as f64 * 0.45 - 2.0;
        }
        let row = tracks.index_axis(Axis(0), 0);
        let nb = neighbours_at(row, 1.3);
        for a in 0..40 {
            let mut got: Vec<u32> = nb.of(a).to_vec();
            got.sort_unstable();
            let want: Vec<u32> = (0..40u32)
                .filter(|&b| {
                    b as usize != a
                        && distance(
                            point(&tracks.view(), 0, a),
                            point(&tracks.view(), 0, b as usize),
                        ) <= 1.3
                })
                .collect();
            assert_eq!(got, want);
        }
    }

    #[test]
    fn pairs_exactly_r_apart_across_a_cell_edge_are_found() {
        // -4e-17 and 1.2 were two cells of width 1.2 apart: the pair was never compared
        let mut tracks = Array3::<f64>::zeros((1, 2, 2));
        tracks[[0, 0, 0]] = 5.0;
        tracks[[0, 0, 1]] = -4e-17;
        tracks[[0, 1, 0]] = 5.0;
        tracks[[0, 1, 1]] = 1.2;
        let row = tracks.index_axis(Axis(0), 0);
        assert!(distance(point(&tracks.view(), 0, 0), point(&tracks.view(), 0, 1)) <= 1.2);
        let nb = neighbours_at(row, 1.2);
        assert_eq!((nb.of(0).to_vec(), nb.of(1).to_vec()), (vec![1], vec![0]));
    }

    #[test]
    fn window_labels_match_coords() {
        let mut tracks = scene();
        tracks[[1, 1, 0]] = 1.5;
        tracks[[2, 1, 1]] = 0.5;
        let stat = ndarray::Array1::from_elem(3, false);
        let out = build_samples(tracks.view(), stat.view(), &spec(2.0, 2, 1)).unwrap();
        let rows: Vec<usize> = (0..out.ego.len()).collect();
        let ego = ndarray::Array1::from(out.ego.clone());
        let start = ndarray::Array1::from(out.start.clone());
        let arrays =
            SampleArrays::new(ego.view(), start.view(), out.members.view(), (4, 3), 2, 1).unwrap();
        let smp = arrays.rows(&rows).unwrap();
        let p = QtcParams {
            variant: Variant::C1,
            definition: Definition::Paper,
            threshold: 0.0,
            angle_threshold: 0.0,
            distance_threshold: 0.0,
        };
        let n_star = out.members.dim().1;
        let q = qtc_windows(tracks.view(), &smp, 2, 1, n_star, 2.0, &p).unwrap();
        let c = coord_windows(tracks.view(), &smp, 2, 1, n_star).unwrap();
        let f = qtc_from_coords(c.slice(s![.., 1.., .., ..]), 2.0, &p).unwrap();
        assert_eq!(q.slice(s![.., 2.., ..]), f);
        // Step 0 is impossible; fake members are impossible throughout.
        assert!(q.slice(s![0, 0, ..]).iter().all(|&v| v == 81));
        assert!(q.slice(s![0, .., 1]).iter().all(|&v| v == 81));
        // Relative frame: the ego sits at the origin at the last history step.
        assert_eq!(c[[0, 1, 0, 0]], 0.0);
        assert_eq!(c[[0, 1, 1, 0]], 1.5);
    }
}
