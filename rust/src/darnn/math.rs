//! The arithmetic of the DA-RNN's steps on plain f32 slices, written so that the compiler
//! vectorises it: a register-tiled matrix product for the small products of one step, its
//! weights packed once when the network is made (a general sgemm packs both operands on
//! every call, which costs more than these products),
//! and branch-free `exp` and `tanh` (libm's are scalar calls, and one decoder step takes
//! hundreds per sample). Every function is `#[inline(always)]`, so it is compiled into each
//! caller, the AVX-512 and AVX2 + FMA copies of the step loop (`super::Network::run_chunk`)
//! and of the factored decoding (`super::decode`) among them: the same operations in the
//! same order at every level ([`Isa`]), only wider. The products' sums are fused
//! multiply-adds (`f32::mul_add`, one rounding), one instruction with FMA and a (slow but
//! equal) library call without it.

use std::sync::atomic::{AtomicU8, Ordering};

/// The vector instructions a kernel path is compiled for, from none to the widest.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// Plain Rust (`mul_add` a library call where there is no FMA).
    Plain,
    /// AVX2 and FMA: 256-bit lanes.
    Avx2,
    /// AVX-512F as well: 512-bit lanes.
    Avx512,
}

impl Isa {
    /// Every level, from none to the widest.
    pub const ALL: [Isa; 3] = [Isa::Plain, Isa::Avx2, Isa::Avx512];

    /// Its name: "plain", "avx2" or "avx512".
    pub fn name(self) -> &'static str {
        match self {
            Isa::Plain => "plain",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// The level of a name ([`Isa::name`]).
    pub fn parse(name: &str) -> Option<Isa> {
        Isa::ALL.into_iter().find(|l| l.name() == name)
    }
}

/// The widest [`Isa`] the paths may use (all of them unless lowered by [`cap_isa`]).
static CAP: AtomicU8 = AtomicU8::new(Isa::Avx512 as u8);

/// The widest instruction set both the CPU has and [`CAP`] allows. Every level computes the
/// same operations in the same order (only more lanes at once), so on one machine the same
/// bits for every value that is not NaN (a NaN stays NaN; its sign bit, which the compiler
/// leaves unspecified, may differ between levels).
#[inline(always)]
pub fn isa() -> Isa {
    let cap = CAP.load(Ordering::Relaxed);
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            if cap >= Isa::Avx512 as u8 && std::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if cap >= Isa::Avx2 as u8 {
                return Isa::Avx2;
            }
        }
    }
    let _ = cap;
    Isa::Plain
}

/// Lowers (or raises back) the widest [`Isa`] the kernels use, for the whole process: to
/// compare the levels (tests, benches) or to keep a CPU off wide vectors that slow its clock.
pub fn cap_isa(level: Isa) {
    CAP.store(level as u8, Ordering::Relaxed);
}

/// Columns per block of a packed matrix: one AVX-512 register, two AVX ones.
const TILE: usize = 16;

/// `w` (k, n, row-major) in blocks of [`TILE`] columns, the last one padded with zeros: block
/// jb holds its k rows of TILE values one after another. A tile's product then reads one
/// contiguous run of memory instead of k rows a whole matrix row apart (measured on the
/// decoder's 128 x 256 product: 62 against 93 GFLOP/s, the strided reads streamed from L2).
pub fn pack(w: &[f32], k: usize, n: usize) -> Vec<f32> {
    let blocks = n.div_ceil(TILE);
    let mut out = vec![0.0f32; blocks * k * TILE];
    for jb in 0..blocks {
        let (j, width) = (jb * TILE, TILE.min(n - jb * TILE));
        for r in 0..k {
            out[(jb * k + r) * TILE..][..width].copy_from_slice(&w[r * n + j..r * n + j + width]);
        }
    }
    out
}

/// The row-major values (k, n) of [`pack`]'s blocks.
pub fn unpack(packed: &[f32], k: usize, n: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; k * n];
    for jb in 0..n.div_ceil(TILE) {
        let (j, width) = (jb * TILE, TILE.min(n - jb * TILE));
        for r in 0..k {
            out[r * n + j..r * n + j + width]
                .copy_from_slice(&packed[(jb * k + r) * TILE..][..width]);
        }
    }
    out
}

/// Rows `lo .. lo + k` of a packed matrix of `rows` rows and `n` columns: the right operand
/// of [`gemm_acc`].
#[derive(Clone, Copy)]
pub struct Packed<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub n: usize,
    pub lo: usize,
    pub k: usize,
}

impl Packed<'_> {
    /// Block jb's rows `lo .. lo + k`, contiguous.
    #[inline(always)]
    fn block(&self, jb: usize) -> &[f32] {
        let at = (jb * self.rows + self.lo) * TILE;
        &self.data[at..at + self.k * TILE]
    }
}

/// `out (rows, n) += x (rows, k) w (k, n)`, x and out row-major. Each output adds its sum
/// over k, taken in order from zero, whatever the path: tiles of 6 rows x 2 blocks (AVX-512)
/// or x 1 block (AVX2), then 4 rows x one block (sums in registers, the 16 columns
/// vectorised), the rows left one at a time over 4 blocks at once (8 independent sums), then
/// block by block.
#[inline(always)]
pub fn gemm_acc(x: &[f32], w: Packed, out: &mut [f32]) {
    let (k, n) = (w.k, w.n);
    if k == 0 || n == 0 {
        return;
    }
    let rows = (x.len() / k).min(out.len() / n);
    let blocks = n.div_ceil(TILE);
    let mut i = 0;
    #[cfg(target_arch = "x86_64")]
    let level = isa();
    if level >= Isa::Avx2 {
        let wide = level == Isa::Avx512;
        while i + 6 <= rows {
            let xs = [0, 1, 2, 3, 4, 5].map(|r| &x[(i + r) * k..(i + r + 1) * k]);
            let mut jb = 0;
            while wide && jb + 2 <= blocks {
                // SAFETY: the CPU has AVX-512F; each row of xs has k values, as many as
                // each block has rows.
                let sums = unsafe { tile6x2(xs, w.block(jb), w.block(jb + 1)) };
                for (r, s) in sums.iter().enumerate() {
                    let row = &mut out[(i + r) * n..(i + r + 1) * n];
                    add_block(&s[0], row, jb);
                    add_block(&s[1], row, jb + 1);
                }
                jb += 2;
            }
            for jb in jb..blocks {
                // SAFETY: the CPU has AVX2 and FMA; each row of xs has k values, as many as
                // the block has rows.
                let sums = unsafe { tile6(xs, w.block(jb)) };
                for (r, s) in sums.iter().enumerate() {
                    add_block(s, &mut out[(i + r) * n..(i + r + 1) * n], jb);
                }
            }
            i += 6;
        }
    }
    while i + 4 <= rows {
        let xs = [0, 1, 2, 3].map(|r| &x[(i + r) * k..(i + r + 1) * k]);
        for jb in 0..blocks {
            let sums = tile4(xs, w.block(jb));
            for (r, s) in sums.iter().enumerate() {
                add_block(s, &mut out[(i + r) * n..(i + r + 1) * n], jb);
            }
        }
        i += 4;
    }
    for r in i..rows {
        let (xr, or) = (&x[r * k..(r + 1) * k], &mut out[r * n..(r + 1) * n]);
        let mut jb = 0;
        while jb + 4 <= blocks {
            let sums = row4([0, 1, 2, 3].map(|b| w.block(jb + b)), xr);
            for (b, s) in sums.iter().enumerate() {
                add_block(s, or, jb + b);
            }
            jb += 4;
        }
        for b in jb..blocks {
            add_block(&row1(w.block(b), xr), or, b);
        }
    }
}

/// `row[jb TILE ..] += sums`, the columns that exist.
#[inline(always)]
fn add_block(sums: &[f32; TILE], row: &mut [f32], jb: usize) {
    let (j, n) = (jb * TILE, row.len());
    for (o, v) in row[j..(j + TILE).min(n)].iter_mut().zip(sums) {
        *o += v;
    }
}

/// The sums over k of 6 rows times one block, by AVX2 and FMA: 12 sums in registers, enough
/// independent chains to keep both FMA units busy through their latency (a 4-row tile's 8
/// are not). The same fused multiply-adds in the same order as [`tile4`] and [`row1`]
/// (`mul_add` is one rounding, as `vfmadd` is), so the same bits. Written with intrinsics:
/// the compiler's own version of this loop spills its sums to the stack.
///
/// # Safety
/// The CPU must have AVX2 and FMA; every row of `xs` must hold `block.len() / TILE` values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn tile6(xs: [&[f32]; 6], block: &[f32]) -> [[f32; TILE]; 6] {
    use std::arch::x86_64::{_mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps};
    use std::arch::x86_64::{_mm256_setzero_ps, _mm256_storeu_ps};
    let k = block.len() / TILE;
    let x = xs.map(|r| r.as_ptr());
    let w = block.as_ptr();
    let mut acc = [_mm256_setzero_ps(); 12];
    for kk in 0..k {
        let w0 = _mm256_loadu_ps(w.add(kk * TILE));
        let w1 = _mm256_loadu_ps(w.add(kk * TILE + 8));
        for r in 0..6 {
            let v = _mm256_set1_ps(*x[r].add(kk));
            acc[2 * r] = _mm256_fmadd_ps(v, w0, acc[2 * r]);
            acc[2 * r + 1] = _mm256_fmadd_ps(v, w1, acc[2 * r + 1]);
        }
    }
    let mut out = [[0.0f32; TILE]; 6];
    for (r, o) in out.iter_mut().enumerate() {
        _mm256_storeu_ps(o.as_mut_ptr(), acc[2 * r]);
        _mm256_storeu_ps(o.as_mut_ptr().add(8), acc[2 * r + 1]);
    }
    out
}

/// The sums over k of 6 rows times two blocks, by AVX-512: one register a row and block, 12
/// sums as in [`tile6`], each its fused multiply-adds in the same order, so the same bits;
/// the 512-bit lanes do twice a 256-bit FMA's work where the core has full-width units.
///
/// # Safety
/// The CPU must have AVX-512F; both blocks must have as many rows as every row of `xs` has
/// values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn tile6x2(xs: [&[f32]; 6], b0: &[f32], b1: &[f32]) -> [[[f32; TILE]; 2]; 6] {
    use std::arch::x86_64::{_mm512_fmadd_ps, _mm512_loadu_ps, _mm512_set1_ps};
    use std::arch::x86_64::{_mm512_setzero_ps, _mm512_storeu_ps};
    let k = b0.len().min(b1.len()) / TILE;
    let x = xs.map(|r| r.as_ptr());
    let (p0, p1) = (b0.as_ptr(), b1.as_ptr());
    let mut acc = [_mm512_setzero_ps(); 12];
    for kk in 0..k {
        let w0 = _mm512_loadu_ps(p0.add(kk * TILE));
        let w1 = _mm512_loadu_ps(p1.add(kk * TILE));
        for r in 0..6 {
            let v = _mm512_set1_ps(*x[r].add(kk));
            acc[2 * r] = _mm512_fmadd_ps(v, w0, acc[2 * r]);
            acc[2 * r + 1] = _mm512_fmadd_ps(v, w1, acc[2 * r + 1]);
        }
    }
    let mut out = [[[0.0f32; TILE]; 2]; 6];
    for (r, o) in out.iter_mut().enumerate() {
        _mm512_storeu_ps(o[0].as_mut_ptr(), acc[2 * r]);
        _mm512_storeu_ps(o[1].as_mut_ptr(), acc[2 * r + 1]);
    }
    out
}

/// The sums over k of 4 rows times one block.
#[inline(always)]
fn tile4(xs: [&[f32]; 4], block: &[f32]) -> [[f32; TILE]; 4] {
    let (mut a0, mut a1, mut a2, mut a3) = ([0.0f32; TILE], [0.0; TILE], [0.0; TILE], [0.0; TILE]);
    let rows = xs[0].iter().zip(xs[1]).zip(xs[2]).zip(xs[3]);
    for ((((&v0, &v1), &v2), &v3), wr) in rows.zip(block.chunks_exact(TILE)) {
        for c in 0..TILE {
            a0[c] = v0.mul_add(wr[c], a0[c]);
            a1[c] = v1.mul_add(wr[c], a1[c]);
            a2[c] = v2.mul_add(wr[c], a2[c]);
            a3[c] = v3.mul_add(wr[c], a3[c]);
        }
    }
    [a0, a1, a2, a3]
}

/// The sums over k of one row times 4 blocks.
#[inline(always)]
fn row4(blocks: [&[f32]; 4], xr: &[f32]) -> [[f32; TILE]; 4] {
    let mut acc = [[0.0f32; TILE]; 4];
    for (r, &xv) in xr.iter().enumerate() {
        for (a, block) in acc.iter_mut().zip(&blocks) {
            let wr = &block[r * TILE..(r + 1) * TILE];
            for c in 0..TILE {
                a[c] = xv.mul_add(wr[c], a[c]);
            }
        }
    }
    acc
}

/// The sums over k of one row times one block.
#[inline(always)]
fn row1(block: &[f32], xr: &[f32]) -> [f32; TILE] {
    let mut acc = [0.0f32; TILE];
    for (&xv, wr) in xr.iter().zip(block.chunks_exact(TILE)) {
        for c in 0..TILE {
            acc[c] = xv.mul_add(wr[c], acc[c]);
        }
    }
    acc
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
