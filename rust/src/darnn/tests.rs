//! The kernel's arithmetic against f64 (the network itself is compared with torch in
//! `tests/test_fast.py`).

use super::math;

/// `len` pseudo-random scores in (-scale / 2, scale / 2), every `every`-th one of `specials`
/// instead (infinities, NaN, ties): the rows of the decoding's and the feedback's bit tests.
pub(super) fn scores_with_specials(
    len: usize,
    seed: u64,
    every: usize,
    specials: &[f32],
    scale: f32,
) -> Vec<f32> {
    let mut seed = seed;
    (0..len)
        .map(|i| {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            let u = (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
            if i % every == 0 {
                specials[(seed >> 20) as usize % specials.len()]
            } else {
                u * scale
            }
        })
        .collect()
}

fn ulps(a: f32, b: f64) -> f64 {
    let b32 = b as f32;
    ((a - b32).abs() as f64) / (b32.abs().max(f32::MIN_POSITIVE) as f64 * f32::EPSILON as f64)
}

#[test]
fn exp_within_a_few_ulp() {
    let mut worst = 0.0f64;
    for i in -865_000..=887_000 {
        let x = i as f32 * 1e-4;
        worst = worst.max(ulps(math::exp(x), (x as f64).exp()));
    }
    assert!(worst < 3.0, "exp: {worst} ulp");
    assert_eq!(math::exp(-200.0), 0.0);
    assert_eq!(math::exp(100.0), f32::INFINITY);
    assert!(math::exp(f32::NAN).is_nan());
    assert_eq!(math::exp(0.0), 1.0);
}

#[test]
fn tanh_and_sigmoid_close_to_f64() {
    let (mut t_abs, mut t_rel, mut s_abs) = (0.0f64, 0.0f64, 0.0f64);
    for i in -200_000..=200_000 {
        let x = i as f32 * 1e-4;
        let want = (x as f64).tanh();
        let got = math::tanh(x) as f64;
        t_abs = t_abs.max((got - want).abs());
        if want != 0.0 {
            t_rel = t_rel.max(((got - want) / want).abs());
        }
        let sig = 1.0 / (1.0 + (-(x as f64)).exp());
        s_abs = s_abs.max((math::sigmoid(x) as f64 - sig).abs());
    }
    assert!(
        t_abs < 2e-7 && t_rel < 6e-7,
        "tanh: {t_abs} abs, {t_rel} rel"
    );
    assert!(s_abs < 2e-7, "sigmoid: {s_abs}");
    assert_eq!(math::tanh(50.0), 1.0);
    assert_eq!(math::tanh(-50.0), -1.0);
    assert!(math::tanh(f32::NAN).is_nan());
    assert_eq!(math::tanh(0.0), 0.0);
    assert!(math::tanh(-0.0).is_sign_negative());
    // near 0 tanh x = x to the last digit (one formula everywhere: e^x - 1 keeps them)
    assert_eq!(math::tanh(1e-30), 1e-30);
    assert_eq!(math::tanh(-3e-8), -3e-8);
    let worst = (-400_000..=400_000)
        .map(|i| {
            let x = i as f32 * 2.5e-5;
            ulps(math::tanh(x), (x as f64).tanh())
        })
        .fold(0.0f64, f64::max);
    assert!(worst < 2.6, "tanh: {worst} ulp");
}

#[test]
fn gemm_matches_the_naive_product() {
    for &(rows, k, n) in &[
        (1, 3, 5),
        (4, 16, 16),
        (7, 45, 256),
        (9, 64, 18),
        (5, 1, 33),
        (1, 64, 256),
        (3, 64, 152),
        (1, 128, 64),
        (8, 64, 152),
        (6, 16, 31),
        (6, 128, 256),
        (10, 64, 408),
        (12, 45, 256),
        (13, 19, 16),
        (8, 64, 18),
        (4, 5, 23),
    ] {
        let x: Vec<f32> = (0..rows * k)
            .map(|i| ((i * 7919) % 97) as f32 / 97.0 - 0.5)
            .collect();
        let w: Vec<f32> = (0..k * n)
            .map(|i| ((i * 104_729) % 89) as f32 / 89.0 - 0.5)
            .collect();
        let mut out: Vec<f32> = (0..rows * n).map(|i| i as f32 * 0.01).collect();
        let mut want = out.clone();
        for i in 0..rows {
            for j in 0..n {
                let mut acc = 0.0f64;
                for kk in 0..k {
                    acc += x[i * k + kk] as f64 * w[kk * n + j] as f64;
                }
                want[i * n + j] += acc as f32;
            }
        }
        let start = out.clone();
        let packed = math::pack(&w, k, n);
        let operand = |lo: usize, hi: usize| math::Packed {
            data: &packed,
            rows: k,
            n,
            lo,
            k: hi - lo,
        };
        math::gemm_acc(&x, operand(0, k), &mut out);
        for (a, b) in out.iter().zip(&want) {
            assert!(
                (a - b).abs() < 1e-5 * (1.0 + b.abs()),
                "{rows}x{k}x{n}: {a} vs {b}"
            );
        }
        // the same sums whatever the tile: each row alone (the one-row path) gives the bits
        // the row got among the others (6- and 4-row tiles, their 8- and end-columns)
        for i in 0..rows {
            let mut alone = start[i * n..(i + 1) * n].to_vec();
            math::gemm_acc(&x[i * k..(i + 1) * k], operand(0, k), &mut alone);
            assert_eq!(alone, out[i * n..(i + 1) * n], "{rows}x{k}x{n}, row {i}");
        }
        // a range of rows of the packed matrix is the product with those rows alone
        if k >= 2 {
            let (lo, hi) = (k / 3, k - 1);
            let sub: Vec<f32> = w[lo * n..hi * n].to_vec();
            let xs: Vec<f32> = (0..rows * (hi - lo)).map(|i| x[i] * 0.5).collect();
            let (mut a, mut b) = (start.clone(), start.clone());
            math::gemm_acc(&xs, operand(lo, hi), &mut a);
            let sub_packed = math::pack(&sub, hi - lo, n);
            let whole = math::Packed {
                data: &sub_packed,
                rows: hi - lo,
                n,
                lo: 0,
                k: hi - lo,
            };
            math::gemm_acc(&xs, whole, &mut b);
            assert_eq!(a, b, "{rows}x{k}x{n}, rows {lo}..{hi}");
        }
    }
}

fn random_network(
    n: usize,
    th: usize,
    f: usize,
    h: usize,
    o: usize,
    fb: super::Feedback,
) -> super::Network {
    use super::{Mat, Weights};
    let mut seed = 12345u64;
    let mut vals = |len: usize| -> Vec<f32> {
        (0..len)
            .map(|_| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.3
            })
            .collect()
    };
    let mat = |data: Vec<f32>, rows: usize, cols: usize| Mat::new(data, rows, cols, "m").unwrap();
    let (ai, at, g) = (th, h, 4 * h);
    let w = Weights {
        w_e: mat(vals(2 * h * ai), 2 * h, ai),
        u_e: mat(vals(th * f * ai), th * f, ai),
        u_e_bias: vals(ai),
        v_e: vals(ai),
        enc_ih: mat(vals(n * f * g), n * f, g),
        enc_hh: mat(vals(h * g), h, g),
        enc_bias: vals(g),
        u_d: mat(vals(h * at), h, at),
        u_d_bias: vals(at),
        w_d: mat(vals(2 * h * at), 2 * h, at),
        v_d: vals(at),
        dec_prev: mat(vals(n * f * g), n * f, g),
        dec_hh: mat(vals(h * g), h, g),
        ctx: mat(vals(h * (g + n * o)), h, g + n * o),
        ctx_bias: vals(g + n * o),
        out_d: mat(vals(h * n * o), h, n * o),
    };
    super::Network::new(w, th, n, fb).unwrap()
}

fn coords_network() -> super::Network {
    let fb = super::Feedback::Coords {
        residual: super::Residual::Velocity,
        motion: true,
        heading: true,
    };
    random_network(3, 4, 5, 8, 2, fb)
}

fn walk(b: usize) -> (ndarray::Array4<f32>, ndarray::Array3<bool>) {
    let x = ndarray::Array4::from_shape_fn((b, 4, 3, 2), |(i, t, k, d)| {
        ((i * 7 + t * 3 + k * 5 + d) % 11) as f32 * 0.1 - 0.5
    });
    let mask = ndarray::Array3::from_shape_fn((b, 4, 3), |(i, t, k)| (i + t + k) % 5 != 0);
    (x, mask)
}

#[test]
fn a_sample_is_predicted_alike_alone_and_in_any_batch() {
    // within the kernel a sample's arithmetic never depends on the others (tiles or edges,
    // chunks or threads): what keeps online and offline predictions equal
    let net = coords_network();
    let (x, mask) = walk(13);
    let all = net.forward_coords(x.view(), mask.view(), 6).unwrap();
    for i in [0, 5, 12] {
        let one = net
            .forward_coords(
                x.slice(ndarray::s![i..i + 1, .., .., ..]),
                mask.slice(ndarray::s![i..i + 1, .., ..]),
                6,
            )
            .unwrap();
        assert_eq!(
            one.index_axis(ndarray::Axis(0), 0),
            all.index_axis(ndarray::Axis(0), i)
        );
    }
    assert!(all.iter().all(|v| v.is_finite()));
}

#[test]
fn wrong_shapes_are_errors_not_panics() {
    use crate::error::KernelError;
    let net = coords_network();
    let (x, mask) = walk(2);
    let short = x.slice(ndarray::s![.., ..3, .., ..]);
    assert!(matches!(
        net.forward_coords(short, mask.view(), 6),
        Err(KernelError::Shape(_))
    ));
    assert!(matches!(
        net.forward_coords(x.view(), mask.view(), 0),
        Err(KernelError::Value(_))
    ));
    let feats = ndarray::Array4::<f32>::zeros((2, 4, 3, 5));
    assert!(matches!(
        net.forward(feats.view(), None, None, 6),
        Err(KernelError::Value(_))
    ));
    let empty = net
        .forward_coords(
            x.slice(ndarray::s![..0, .., .., ..]),
            mask.slice(ndarray::s![..0, .., ..]),
            6,
        )
        .unwrap();
    assert_eq!(empty.shape(), &[0, 6, 3, 2]);
}

#[test]
fn a_skip_of_every_step_adds_at_its_own_step() {
    use super::Skip;
    use crate::error::KernelError;
    // QTC through a dictionary: n 3 series, T_h 4, F 2 features, H 8, C 5 classes
    let emb = super::Mat::new((0..10).map(|i| i as f32 * 0.1).collect(), 5, 2, "e").unwrap();
    let net = random_network(
        3,
        4,
        2,
        8,
        5,
        super::Feedback::Dictionary { embedding: emb },
    );
    let feats = ndarray::Array4::from_shape_fn((2, 4, 3, 2), |(i, t, k, d)| {
        ((i + 2 * t + 3 * k + d) % 7) as f32 * 0.1
    });
    let once = ndarray::Array4::from_shape_fn((2, 1, 3, 5), |(i, _, k, c)| (i + k + c) as f32);
    let every = once
        .broadcast((2, 6, 3, 5))
        .unwrap()
        .as_standard_layout()
        .to_owned();
    let a = net
        .forward(feats.view(), Some(Skip::Dense(once.view())), None, 6)
        .unwrap();
    let b = net
        .forward(feats.view(), Some(Skip::Dense(every.view())), None, 6)
        .unwrap();
    assert_eq!(a, b);
    // a different skip at step 3 only changes the outputs from step 3 on
    let mut later = every.clone();
    later
        .slice_mut(ndarray::s![.., 3, .., ..])
        .mapv_inplace(|v| v + 1.0);
    let c = net
        .forward(feats.view(), Some(Skip::Dense(later.view())), None, 6)
        .unwrap();
    let s = ndarray::s![.., ..3, .., ..];
    assert_eq!(a.slice(s), c.slice(s));
    let at3 = &c.slice(ndarray::s![.., 3, .., ..]) - &a.slice(ndarray::s![.., 3, .., ..]);
    assert!(at3.iter().all(|d| (d - 1.0).abs() < 1e-5));
    let bad = ndarray::Array4::<f32>::zeros((2, 4, 3, 5));
    assert!(matches!(
        net.forward(feats.view(), Some(Skip::Dense(bad.view())), None, 6),
        Err(KernelError::Shape(_))
    ));
}

#[test]
fn a_skip_as_table_rows_is_the_dense_skip_bit_for_bit() {
    use super::Skip;
    use crate::error::KernelError;
    let emb = super::Mat::new((0..10).map(|i| i as f32 * 0.1).collect(), 5, 2, "e").unwrap();
    let net = random_network(
        3,
        4,
        2,
        8,
        5,
        super::Feedback::Dictionary { embedding: emb },
    );
    let (b, future, n, o) = (10, 6, 3, 5);
    let feats = ndarray::Array4::from_shape_fn((b, 4, n, 2), |(i, t, k, d)| {
        ((i + 2 * t + 3 * k + d) % 7) as f32 * 0.1
    });
    // a persistence-like table (state s: row s) and a velocity-like one, states per step
    let table = |scale: f32| -> Vec<f32> {
        (0..7 * o)
            .map(|v| ((v * 37) % 11) as f32 * scale - 0.3)
            .collect()
    };
    let (t_last, t_prior) = (table(0.37), table(0.11));
    let last = ndarray::Array3::from_shape_fn((b, 1, n), |(i, _, k)| ((i + k) % 7) as i64);
    let prior =
        ndarray::Array3::from_shape_fn((b, future, n), |(i, t, k)| ((i * t + k) % 7) as i64);
    // the dense skip the Python side would make: prior's rows plus last's (in that order)
    let dense = ndarray::Array4::from_shape_fn((b, future, n, o), |(i, t, k, c)| {
        t_prior[prior[[i, t, k]] as usize * o + c] + t_last[last[[i, 0, k]] as usize * o + c]
    });
    let once = ndarray::Array4::from_shape_fn((b, 1, n, o), |(i, _, k, c)| {
        t_last[last[[i, 0, k]] as usize * o + c]
    });
    let rows = |parts: Vec<(&Vec<f32>, ndarray::ArrayView3<i64>)>| {
        let parts = parts.into_iter().map(|(t, s)| (&t[..], o, s)).collect();
        net.forward(feats.view(), Some(Skip::Rows(parts)), None, future)
    };
    let want = net.forward(feats.view(), Some(Skip::Dense(dense.view())), None, future);
    let got = rows(vec![(&t_prior, prior.view()), (&t_last, last.view())]);
    assert_eq!(want.unwrap(), got.unwrap());
    let want = net.forward(feats.view(), Some(Skip::Dense(once.view())), None, future);
    assert_eq!(want.unwrap(), rows(vec![(&t_last, last.view())]).unwrap());
    // a state outside its table, a table of other width, three parts: errors, not panics
    let mut wrong = prior.clone();
    wrong[[2, 3, 1]] = 7;
    assert!(matches!(
        rows(vec![(&t_prior, wrong.view())]),
        Err(KernelError::Value(_))
    ));
    wrong[[2, 3, 1]] = -1;
    assert!(matches!(
        rows(vec![(&t_prior, wrong.view())]),
        Err(KernelError::Value(_))
    ));
    let narrow = vec![(&t_last[..], o - 1, last.view())];
    assert!(matches!(
        net.forward(feats.view(), Some(Skip::Rows(narrow)), None, future),
        Err(KernelError::Shape(_))
    ));
    let three = vec![(&t_last, last.view()); 3];
    assert!(matches!(rows(three), Err(KernelError::Value(_))));
}

#[test]
fn decoding_in_the_forward_pass_is_decode_factored_bit_for_bit() {
    use super::{decode_factored, Rule, Skip};
    for (k, b) in [(19usize, 21usize), (13, 8), (7, 1)] {
        let vectors = super::Mat::new(
            (0..k * 4)
                .map(|i| ((i * 31) % 17) as f32 * 0.1 - 0.8)
                .collect(),
            k,
            4,
            "v",
        )
        .unwrap();
        let net = random_network(3, 4, 4, 8, k, super::Feedback::Factored { vectors });
        let feats = ndarray::Array4::from_shape_fn((b, 4, 3, 4), |(i, t, s, d)| {
            ((i + 2 * t + 3 * s + d) % 7) as f32 * 0.3 - 0.9
        });
        let skip = ndarray::Array4::from_shape_fn((b, 1, 3, k), |(i, _, s, c)| {
            ((i * 5 + s * 3 + c) % 11) as f32 * 0.7 - 3.0
        });
        for rule in [Rule::Argmax, Rule::MinDistance] {
            let want = net
                .forward(feats.view(), Some(Skip::Dense(skip.view())), None, 5)
                .unwrap();
            let (scores, states, log_p) = net
                .forward_decoded(feats.view(), Some(Skip::Dense(skip.view())), 5, rule)
                .unwrap();
            assert_eq!(scores, want);
            let flat = want.view().into_shape_with_order((b * 5 * 3, k)).unwrap();
            let (s, l) = decode_factored(flat, rule).unwrap();
            assert_eq!(states.iter().copied().collect::<Vec<_>>(), s);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&log_p.iter().copied().collect::<Vec<_>>()), bits(&l));
        }
    }
    // not a factored output: an error, not a panic
    let emb = super::Mat::new((0..10).map(|i| i as f32 * 0.1).collect(), 5, 2, "e").unwrap();
    let net = random_network(
        3,
        4,
        2,
        8,
        5,
        super::Feedback::Dictionary { embedding: emb },
    );
    let feats = ndarray::Array4::<f32>::zeros((2, 4, 3, 2));
    assert!(net
        .forward_decoded(feats.view(), None, 3, Rule::Argmax)
        .is_err());
}

#[test]
fn the_folded_factored_feedback_equals_the_unfolded_one() {
    use super::Skip;
    // K = 19 (QTC_C2) and 13 (QTC_C1) with F = 16 fold (2m + 1 < F); F = 8 for K = 19 does not
    for (k, f, folds) in [(19usize, 16usize, true), (13, 16, true), (19, 8, false)] {
        let vectors = super::Mat::new(
            (0..k * f)
                .map(|i| ((i * 37) % 23) as f32 * 0.05 - 0.55)
                .collect(),
            k,
            f,
            "v",
        )
        .unwrap();
        let mut net = random_network(3, 4, f, 8, k, super::Feedback::Factored { vectors });
        assert_eq!(net.fold.is_some(), folds, "k {k}, f {f}");
        let feats = ndarray::Array4::from_shape_fn((13, 4, 3, f), |(i, t, s, d)| {
            ((i + 2 * t + 3 * s + d) % 7) as f32 * 0.3 - 0.9
        });
        let skip = ndarray::Array4::from_shape_fn((13, 1, 3, k), |(i, _, s, c)| {
            ((i * 5 + s * 3 + c) % 11) as f32 * 0.7 - 3.0
        });
        let run = |net: &super::Network| {
            net.forward(feats.view(), Some(Skip::Dense(skip.view())), None, 9)
                .unwrap()
        };
        let folded = run(&net);
        net.fold = None;
        let plain = run(&net);
        let worst = folded
            .iter()
            .zip(plain.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "k {k}, f {f}: {worst}");
    }
}

#[test]
fn unpack_inverts_pack() {
    for (k, n) in [(1usize, 1usize), (3, 16), (5, 17), (4, 40)] {
        let w: Vec<f32> = (0..k * n).map(|i| i as f32 * 0.5 - 3.0).collect();
        assert_eq!(super::math::unpack(&super::math::pack(&w, k, n), k, n), w);
    }
}

#[test]
fn skip_states_out_of_the_table_in_a_chunk_are_an_error_not_a_panic() {
    // what a state written by another thread after the check looks like to a chunk
    let table = [0.5f32; 3 * 4];
    let states = ndarray::Array3::<i64>::from_elem((2, 1, 3), 1);
    let mut bad = states.clone();
    bad[[1, 0, 2]] = 3;
    let ok = super::Skip::Rows(vec![(&table[..], 4, states.view())]);
    assert!(ok.chunk(0, 2).is_ok());
    let changed = super::Skip::Rows(vec![(&table[..], 4, bad.view())]);
    assert!(changed.chunk(0, 1).is_ok()); // the sample it reads is unchanged
    assert!(matches!(
        changed.chunk(1, 2),
        Err(crate::error::KernelError::Value(_))
    ));
}

#[test]
fn every_instruction_set_gives_the_same_bits() {
    // the plain, AVX2 and AVX-512 paths (those this CPU has) of the step loop, the products'
    // tiles and the decoding: the same operations in the same order, so the same bits; a
    // hidden size of 16 makes gate products of 4 blocks (the 6 x 2-block tile) and 13
    // samples two 6-row chunks and one row
    use super::{math, Rule, Skip};
    let vectors = super::Mat::new(
        (0..19 * 16)
            .map(|i| ((i * 37) % 23) as f32 * 0.05 - 0.55)
            .collect(),
        19,
        16,
        "v",
    )
    .unwrap();
    let factored = random_network(3, 4, 16, 16, 19, super::Feedback::Factored { vectors });
    let coords = random_network(
        3,
        4,
        5,
        16,
        2,
        super::Feedback::Coords {
            residual: super::Residual::Velocity,
            motion: true,
            heading: true,
        },
    );
    let feats = ndarray::Array4::from_shape_fn((13, 4, 3, 16), |(i, t, s, d)| {
        ((i + 2 * t + 3 * s + d) % 7) as f32 * 0.3 - 0.9
    });
    let skip = ndarray::Array4::from_shape_fn((13, 1, 3, 19), |(i, _, s, c)| {
        ((i * 5 + s * 3 + c) % 11) as f32 * 0.7 - 3.0
    });
    let (x, mask) = walk(13);
    // one NaN and one infinite skip score: NaN outputs compare as NaN (their sign bit is
    // not specified), every other value bit for bit
    let mut skip = skip;
    skip[[2, 0, 1, 4]] = f32::NAN;
    skip[[5, 0, 0, 7]] = f32::NEG_INFINITY;
    let bits = |v: ndarray::ArrayViewD<f32>| {
        v.iter()
            .map(|x| if x.is_nan() { u32::MAX } else { x.to_bits() })
            .collect::<Vec<_>>()
    };
    let run = || {
        let (scores, states, log_p) = factored
            .forward_decoded(
                feats.view(),
                Some(Skip::Dense(skip.view())),
                7,
                Rule::MinDistance,
            )
            .unwrap();
        let xy = coords.forward_coords(x.view(), mask.view(), 6).unwrap();
        (
            bits(scores.view().into_dyn()),
            states.iter().copied().collect::<Vec<_>>(),
            bits(log_p.view().into_dyn()),
            bits(xy.view().into_dyn()),
        )
    };
    let widest = run();
    assert!(widest.0.contains(&u32::MAX), "a NaN score");
    // the level is process-wide: put back even if a run panics (other tests running meanwhile
    // compare only finite values, which every level gives alike)
    struct Restore;
    impl Drop for Restore {
        fn drop(&mut self) {
            math::cap_isa(math::Isa::Avx512);
        }
    }
    let _restore = Restore;
    for level in [math::Isa::Avx2, math::Isa::Plain] {
        math::cap_isa(level);
        let got = run();
        math::cap_isa(math::Isa::Avx512);
        assert!(got == widest, "{level:?} differs from {:?}", math::isa());
    }
}
