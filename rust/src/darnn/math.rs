//! The arithmetic of the DA-RNN's steps on plain f32 slices, written so that the compiler
//! vectorises it: a register-tiled matrix product for the small products of one step (a
//! general sgemm packs both operands on every call, which costs more than these products),
//! and branch-free `exp` and `tanh` (libm's are scalar calls, and one decoder step takes
//! hundreds per sample). Every function is `#[inline(always)]`, so it is compiled into each
//! caller, the AVX2 + FMA copies of the step loop (`super::Network::run_chunk`) and of the
//! factored decoding (`super::decode`) among them: the same operations in the same order on
//! every CPU, only wider. The products' sums are fused
//! multiply-adds (`f32::mul_add`, one rounding), one instruction with FMA and a (slow but
//! equal) library call without it.

/// `out (rows, n) += x (rows, k) w (k, n)`, all row-major. Each output adds its sum over k,
/// taken in order from zero, whatever the tile: tiles of 4 rows x 16 columns keep their
/// sums in registers (the compiler vectorises the 16 columns), then 4 x 8 where 8 or more
/// columns are left (an output layer of 8 members: 152 = 9 x 16 + 8 columns, which one row at
/// a time took as long as the 144 before them), then the 4 x 16 tile that ends at the last
/// column (F^ts's 18 = 16 + 2); the rows left go one row and one column block at a time
/// ([`edge`]).
#[inline(always)]
pub fn gemm_acc(x: &[f32], k: usize, w: &[f32], n: usize, out: &mut [f32]) {
    if k == 0 || n == 0 {
        return;
    }
    let rows = (x.len() / k).min(out.len() / n);
    let mut i = 0;
    while i + 4 <= rows {
        let xs = [0, 1, 2, 3].map(|r| &x[(i + r) * k..(i + r + 1) * k]);
        let mut j = 0;
        while j + TILE <= n {
            add_tile(tile4::<TILE>(xs, w, n, j), out, i * n + j, n);
            j += TILE;
        }
        if j + HALF <= n {
            add_tile(tile4::<HALF>(xs, w, n, j), out, i * n + j, n);
            j += HALF;
        }
        if j < n && n >= TILE {
            // the last 1-7 columns: the tile that ends at n, of which only they are added (the
            // columns before them are summed again, alike, and dropped)
            let sums = tile4::<TILE>(xs, w, n, n - TILE);
            let skip = TILE - (n - j);
            for (r, s) in sums.iter().enumerate() {
                for (o, v) in out[(i + r) * n + j..(i + r + 1) * n]
                    .iter_mut()
                    .zip(&s[skip..])
                {
                    *o += v;
                }
            }
        } else {
            for (r, xr) in xs.iter().enumerate() {
                edge(xr, w, n, j, &mut out[(i + r) * n..(i + r + 1) * n]);
            }
        }
        i += 4;
    }
    for r in i..rows {
        edge(
            &x[r * k..(r + 1) * k],
            w,
            n,
            0,
            &mut out[r * n..(r + 1) * n],
        );
    }
}

const TILE: usize = 16;
const HALF: usize = 8;

/// The sums over k of 4 rows times columns `j .. j + T` of w.
#[inline(always)]
fn tile4<const T: usize>(xs: [&[f32]; 4], w: &[f32], n: usize, j: usize) -> [[f32; T]; 4] {
    let (mut a0, mut a1, mut a2, mut a3) = ([0.0f32; T], [0.0; T], [0.0; T], [0.0; T]);
    let rows = xs[0].iter().zip(xs[1]).zip(xs[2]).zip(xs[3]);
    for ((((&v0, &v1), &v2), &v3), wrow) in rows.zip(w.chunks_exact(n)) {
        let Some(wr) = wrow.get(j..j + T) else {
            break;
        };
        for c in 0..T {
            a0[c] = v0.mul_add(wr[c], a0[c]);
            a1[c] = v1.mul_add(wr[c], a1[c]);
            a2[c] = v2.mul_add(wr[c], a2[c]);
            a3[c] = v3.mul_add(wr[c], a3[c]);
        }
    }
    [a0, a1, a2, a3]
}

/// `out[at + r n ..][..T] += sums[r]` for the tile's 4 rows.
#[inline(always)]
fn add_tile<const T: usize>(sums: [[f32; T]; 4], out: &mut [f32], at: usize, n: usize) {
    for (r, s) in sums.iter().enumerate() {
        for (o, v) in out[at + r * n..at + r * n + T].iter_mut().zip(s) {
            *o += v;
        }
    }
}

/// One row's columns `from..n` (the same sums as [`tile4`]): a tile row's last columns (fewer
/// than HALF) in one block of TILE; a whole row (a chunk's last rows, one ego's sample) in
/// blocks of ROW_TILE columns whose sums stay in registers, then the rest in one block (a
/// wider block spills its sums to memory, and the loads and stores cost more than the
/// products: 1.5-3x slower for one row).
#[inline(always)]
fn edge(xr: &[f32], w: &[f32], n: usize, from: usize, out: &mut [f32]) {
    if n - from < TILE {
        edge_block::<TILE>(xr, w, n, from, out);
        return;
    }
    let mut j = from;
    while j + ROW_TILE <= n {
        row_tile(xr, w, n, j, out);
        j += ROW_TILE;
    }
    if j < n {
        edge_block::<ROW_TILE>(xr, w, n, j, out);
    }
}

const ROW_TILE: usize = 64;

/// Columns `j .. j + ROW_TILE` of one row (all within n).
#[inline(always)]
fn row_tile(xr: &[f32], w: &[f32], n: usize, j: usize, out: &mut [f32]) {
    let mut acc = [0.0f32; ROW_TILE];
    for (&xv, wrow) in xr.iter().zip(w.chunks_exact(n)) {
        let wr = &wrow[j..j + ROW_TILE];
        for c in 0..ROW_TILE {
            acc[c] = xv.mul_add(wr[c], acc[c]);
        }
    }
    for (o, a) in out[j..j + ROW_TILE].iter_mut().zip(&acc) {
        *o += a;
    }
}

/// Columns `j .. j + min(B, n - j)` of one row; returns where the block ends.
#[inline(always)]
fn edge_block<const B: usize>(xr: &[f32], w: &[f32], n: usize, j: usize, out: &mut [f32]) -> usize {
    let width = B.min(n - j);
    let mut acc = [0.0f32; B];
    let acc = &mut acc[..width];
    for (&xv, wrow) in xr.iter().zip(w.chunks_exact(n)) {
        for (a, &wv) in acc.iter_mut().zip(&wrow[j..j + width]) {
            *a = xv.mul_add(wv, *a);
        }
    }
    for (o, a) in out[j..j + width].iter_mut().zip(acc.iter()) {
        *o += a;
    }
    j + width
}

/// e^x for f32, within about 3 ulp over the normal range; 0 below about -87 (from -87.33 to
/// -87.0, where e^x is within 1.5x of f32's smallest normal number, too), +inf above 88.7,
/// NaN for NaN (the clamp keeps a NaN, and every step after it too: no select for it, which
/// in a loop that writes in place would be a masked store, slow on AMD's cores). [`reduce`],
/// then a degree-6 polynomial for e^r (fused multiply-adds: in the FMA-compiled callers one
/// instruction a step) and k added to the exponent bits.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let (shifted, r) = reduce(x.clamp(-87.33, 88.72));
    // Taylor coefficients 1/n! (the remainder over |r| <= 0.347 is below 1e-8 relative)
    let p = (1.0f32 / 720.0).mul_add(r, 1.0 / 120.0);
    let p = p.mul_add(r, 1.0 / 24.0);
    let p = p.mul_add(r, 1.0 / 6.0);
    let p = p.mul_add(r, 0.5);
    let p = p.mul_add(r, 1.0);
    let p = p.mul_add(r, 1.0);
    // 2^k as 2 * 2^(k - 1): k reaches 128, whose own exponent bits would be infinity
    let y = p * pow2(shifted, 126) * 2.0;
    let y = if x < -87.33 { 0.0 } else { y };
    if x > 88.72 {
        f32::INFINITY
    } else {
        y
    }
}

/// tanh for f32 through m = e^{-2|x|} - 1: tanh|x| = -m / (2 + m), within 2.6 ulp (every f32
/// checked; the old two-formula version reached 4.2); NaN for NaN.
/// With m from [`expm1_nonpositive`] the quotient keeps its digits near 0, so no second
/// formula (a series) is needed there, and one branch-free path serves every x.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let m = expm1_nonpositive(-2.0 * x.abs());
    (-m / (2.0 + m)).copysign(x)
}

/// e^x - 1 for x <= 0 (NaN for NaN, -1 below -87.3), accurate near 0: [`reduce`], then
/// e^x - 1 = 2^k q + (2^k - 1) with q = e^r - 1 = r (1 + r/2 + ...) (Taylor to r^7: below
/// 1e-8 relative over |r| <= 0.347), so for k = 0 no 1 is added and taken away.
#[inline(always)]
fn expm1_nonpositive(x: f32) -> f32 {
    let (shifted, r) = reduce(x.clamp(-87.33, 0.0));
    let p = (1.0f32 / 5040.0).mul_add(r, 1.0 / 720.0);
    let p = p.mul_add(r, 1.0 / 120.0);
    let p = p.mul_add(r, 1.0 / 24.0);
    let p = p.mul_add(r, 1.0 / 6.0);
    let p = p.mul_add(r, 0.5);
    let p = p.mul_add(r, 1.0);
    // k in [-126, 0] after the clamp: 2^k is a normal number
    let scale = pow2(shifted, 127);
    scale.mul_add(p * r, scale - 1.0)
}

/// Cody-Waite reduction of a clamped x = k ln2 + r, |r| <= ln2 / 2: (k + 1.5 * 2^23, whose low
/// mantissa bits are k itself, and r). Rounding by adding 1.5 * 2^23 leaves integer
/// operations on the bits, which vectorise; f32::round and `as i32` do not.
#[inline(always)]
fn reduce(xc: f32) -> (f32, f32) {
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let shifted = xc.mul_add(std::f32::consts::LOG2_E, SHIFT);
    let k = shifted - SHIFT;
    (shifted, k.mul_add(-LN2_LO, k.mul_add(-LN2_HI, xc)))
}

const SHIFT: f32 = 12_582_912.0;

/// 2^(k + bias - 127) from [`reduce`]'s shifted k (the caller's clamp keeps it normal).
#[inline(always)]
fn pow2(shifted: f32, bias: u32) -> f32 {
    let biased = shifted
        .to_bits()
        .wrapping_sub(0x4B40_0000)
        .wrapping_add(bias);
    f32::from_bits(biased << 23)
}

/// The logistic function 1 / (1 + e^{-x}).
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}
