//! the block loop of the spectral step ([`crate::newmark::spectral`]): per step, for each
//! `2 x 2` block `k` of `B`, `z_k = u_k + g_f,k f + g_t,k t_b` (the predictor with the last
//! bit forces), `u_k = B_k z_k + c_0,k + c_1,k t` (the next predictor without this step's
//! forces) and the first `R` observed forms `Σ_k rows_k · u_k`. in the chunks before
//! `split`, `u_k = B_k z_k`: the stepper has moved their drive `c_0 + c_1 t` into a steady
//! part of the state (four loads less per eight blocks).
//!
//! in the chunks before `compact` every block is a pair in its rotation-scaling form, `B_k =
//! [[b_0, b_1], [-b_1, b_0]]`, in a basis that scales its bit force input `g_f,k` to `(1, 0)`
//! ([`crate::newmark::spectral`]): the loop there reads `b_0, b_1` and `g_t,k` only, four
//! loads less per block than a general chunk, with the bits of the general chunk holding
//! those values.
//!
//! two kernels: [`advance_portable`] (the scalar reference) and [`advance_avx2`] (AVX2 with
//! FMA). the summation order is fixed by [`LANES`], whatever the instruction set.

// the kernels index several parallel lane arrays by the same lane: explicit indices read best.
#![allow(clippy::needless_range_loop)]

use super::Kernel;

/// lanes of the block loop: fixed, so the summation order (and so every bit of the result)
/// does not depend on the instruction set (SSE2 runs them as four pairs, AVX-512 as one).
pub const LANES: usize = 8;
const _: () = assert!(
    LANES == 8,
    "advance_avx2 handles LANES = 8 as two 4-wide halves, advance_avx512 as one register"
);

const _: () = assert!(
    std::mem::align_of::<Blocks>() == 64 && std::mem::align_of::<BlockState>() == 64,
    "each lane array of the block loop is one 64-byte cache line"
);

/// observed linear forms: the two bit velocities, then strain, twist and `bit_u · q` (a step
/// that needs the stress and not the bit displacement computes the first four).
pub const ROWS: usize = 5;

/// the coefficients of `LANES` blocks, stored lane by lane (a layout the compiler turns into
/// vector instructions without bounds checks), 64-byte aligned: an AVX-512 load of a lane
/// array is one cache line (with 32-byte alignment, every other array of a `Vec` straddled
/// two lines, and the block loop took about 1.6 times as long).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub struct Blocks {
    /// `B`: `z1' = b[0] z1 + b[1] z2`, `z2' = b[2] z1 + b[3] z2`.
    pub b: [[f64; LANES]; 4],
    /// `Q⁻¹ E a_f` and `Q⁻¹ E a_t Ω` (with the constraint terms), first and second component.
    pub c0: [[f64; LANES]; 2],
    pub c1: [[f64; LANES]; 2],
    /// `Q⁻¹ E g_0`, `Q⁻¹ E g_1`: the bit force and torque inputs.
    pub gf: [[f64; LANES]; 2],
    pub gt: [[f64; LANES]; 2],
    /// the observed forms in the `z` basis.
    pub rows: [[[f64; LANES]; 2]; ROWS],
}

/// `z` (the predictor of the current step in the eigenbasis) and `u = B z + c` (the next one
/// without the current bit forces) of `LANES` blocks (64-byte aligned, as [`Blocks`]).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub struct BlockState {
    pub z: [[f64; LANES]; 2],
    pub u: [[f64; LANES]; 2],
}

/// the block loop with `kernel`, compact pairs in the chunks before `compact` (see the
/// module doc), the drive `c_0 + c_1 t` from chunk `split` on; returns the
/// first `R` forms.
#[inline(always)]
pub fn advance<const R: usize>(
    kernel: Kernel,
    coef: &[Blocks],
    state: &mut [BlockState],
    last: [f64; 2],
    t: f64,
    (compact, split): (usize, usize),
) -> [f64; R] {
    debug_assert!(compact <= split, "compact pairs have no drive");
    match kernel {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Kernel::Avx2` is only ever chosen when the CPU has AVX2 and FMA.
        Kernel::Avx2 => unsafe { advance_avx2::<R>(coef, state, last, t, (compact, split)) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Kernel::Avx512` is only ever chosen when the CPU has AVX-512 and FMA.
        Kernel::Avx512 => unsafe { advance_avx512::<R>(coef, state, last, t, (compact, split)) },
        _ => advance_portable::<R>(coef, state, last, t, (compact, split)),
    }
}

/// the block loop in plain Rust: the scalar reference. the operations are those of
/// [`advance_avx2`] in the same order, without its fused multiply-adds: the two agree to
/// round-off.
#[inline(always)]
pub(crate) fn advance_portable<const R: usize>(
    coef: &[Blocks],
    state: &mut [BlockState],
    last: [f64; 2],
    t: f64,
    (compact, split): (usize, usize),
) -> [f64; R] {
    let [force, torque] = last;
    let mut acc = [[0.0f64; LANES]; R];
    for (g, (c, s)) in coef.iter().zip(state.iter_mut()).enumerate() {
        let affine = g >= split;
        let mut z = [[0.0f64; LANES]; 2];
        let mut u = [[0.0f64; LANES]; 2];
        if g < compact {
            // `gf = (1, 0)`, `B_k = [[b_0, b_1], [-b_1, b_0]]`, no drive.
            for l in 0..LANES {
                z[0][l] = s.u[0][l] + (force + c.gt[0][l] * torque);
                z[1][l] = s.u[1][l] + c.gt[1][l] * torque;
            }
            for l in 0..LANES {
                let (b0, b1) = (c.b[0][l], c.b[1][l]);
                u[0][l] = b0 * z[0][l] + b1 * z[1][l];
                u[1][l] = -(b1 * z[0][l]) + b0 * z[1][l];
            }
        } else {
            for comp in 0..2 {
                for l in 0..LANES {
                    z[comp][l] = s.u[comp][l] + (c.gf[comp][l] * force + c.gt[comp][l] * torque);
                }
            }
            for comp in 0..2 {
                for l in 0..LANES {
                    let bz = c.b[2 * comp][l] * z[0][l] + c.b[2 * comp + 1][l] * z[1][l];
                    u[comp][l] = if affine {
                        bz + (c.c0[comp][l] + c.c1[comp][l] * t)
                    } else {
                        bz
                    };
                }
            }
        }
        for (r, acc) in acc.iter_mut().enumerate() {
            for l in 0..LANES {
                acc[l] += c.rows[r][0][l] * u[0][l] + c.rows[r][1][l] * u[1][l];
            }
        }
        s.z = z;
        s.u = u;
    }
    // lanes summed pairwise in a fixed order: (l, l+4), then (l, l+2), then (0, 1).
    std::array::from_fn(|r| {
        let a = &acc[r];
        let h: [f64; 4] = std::array::from_fn(|l| a[l] + a[l + 4]);
        let q = [h[0] + h[2], h[1] + h[3]];
        q[0] + q[1]
    })
}

/// [`advance_portable`] with AVX2 vectors: two `4 x f64` halves per `LANES` blocks.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn advance_avx2<const R: usize>(
    coef: &[Blocks],
    state: &mut [BlockState],
    last: [f64; 2],
    t: f64,
    (compact, split): (usize, usize),
) -> [f64; R] {
    use std::arch::x86_64::*;
    let f = _mm256_set1_pd(last[0]);
    let tq = _mm256_set1_pd(last[1]);
    let tt = _mm256_set1_pd(t);
    let mut acc = [[_mm256_setzero_pd(); 2]; R];
    macro_rules! ld {
        ($a:expr, $o:expr) => {
            _mm256_loadu_pd($a.as_ptr().add($o))
        };
    }
    for (g, (c, s)) in coef.iter().zip(state.iter_mut()).enumerate() {
        let affine = g >= split;
        for (h, o) in [(0usize, 0usize), (1, 4)] {
            let mut z = [_mm256_setzero_pd(); 2];
            let mut u = [_mm256_setzero_pd(); 2];
            if g < compact {
                // `gf = (1, 0)` (`fma(1, f, u) = u + f`, `fma(0, f, u) = u`) and `B_k = [[b_0,
                // b_1], [-b_1, b_0]]`: the bits of the general chunk with those values.
                z[0] = _mm256_fmadd_pd(ld!(c.gt[0], o), tq, _mm256_add_pd(f, ld!(s.u[0], o)));
                z[1] = _mm256_fmadd_pd(ld!(c.gt[1], o), tq, ld!(s.u[1], o));
                let (b0, b1) = (ld!(c.b[0], o), ld!(c.b[1], o));
                u[0] = _mm256_fmadd_pd(b0, z[0], _mm256_mul_pd(b1, z[1]));
                u[1] = _mm256_fnmadd_pd(b1, z[0], _mm256_mul_pd(b0, z[1]));
            } else {
                for comp in 0..2 {
                    z[comp] = _mm256_fmadd_pd(
                        ld!(c.gt[comp], o),
                        tq,
                        _mm256_fmadd_pd(ld!(c.gf[comp], o), f, ld!(s.u[comp], o)),
                    );
                }
                for comp in 0..2 {
                    u[comp] = if affine {
                        _mm256_fmadd_pd(
                            ld!(c.b[2 * comp], o),
                            z[0],
                            _mm256_fmadd_pd(
                                ld!(c.b[2 * comp + 1], o),
                                z[1],
                                _mm256_fmadd_pd(ld!(c.c1[comp], o), tt, ld!(c.c0[comp], o)),
                            ),
                        )
                    } else {
                        _mm256_fmadd_pd(
                            ld!(c.b[2 * comp], o),
                            z[0],
                            _mm256_mul_pd(ld!(c.b[2 * comp + 1], o), z[1]),
                        )
                    };
                }
            }
            for (r, acc) in acc.iter_mut().enumerate() {
                acc[h] = _mm256_fmadd_pd(
                    ld!(c.rows[r][0], o),
                    u[0],
                    _mm256_fmadd_pd(ld!(c.rows[r][1], o), u[1], acc[h]),
                );
            }
            for comp in 0..2 {
                _mm256_storeu_pd(s.z[comp].as_mut_ptr().add(o), z[comp]);
                _mm256_storeu_pd(s.u[comp].as_mut_ptr().add(o), u[comp]);
            }
        }
    }
    std::array::from_fn(|r| {
        let h = _mm256_add_pd(acc[r][0], acc[r][1]);
        let q = _mm_add_pd(_mm256_castpd256_pd128(h), _mm256_extractf128_pd::<1>(h));
        _mm_cvtsd_f64(_mm_add_sd(q, _mm_unpackhi_pd(q, q)))
    })
}

/// [`advance_avx2`] with AVX-512 vectors: one `8 x f64` register per `LANES` blocks, the same
/// fused multiply-adds lane by lane and the same final sums (the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
pub(crate) unsafe fn advance_avx512<const R: usize>(
    coef: &[Blocks],
    state: &mut [BlockState],
    last: [f64; 2],
    t: f64,
    (compact, split): (usize, usize),
) -> [f64; R] {
    use std::arch::x86_64::*;
    let f = _mm512_set1_pd(last[0]);
    let tq = _mm512_set1_pd(last[1]);
    let tt = _mm512_set1_pd(t);
    let mut acc = [_mm512_setzero_pd(); R];
    macro_rules! ld {
        ($a:expr) => {
            _mm512_loadu_pd($a.as_ptr())
        };
    }
    for (g, (c, s)) in coef.iter().zip(state.iter_mut()).enumerate() {
        let affine = g >= split;
        let mut z = [_mm512_setzero_pd(); 2];
        let mut u = [_mm512_setzero_pd(); 2];
        if g < compact {
            // the compact pairs: the operations of `advance_avx2`.
            z[0] = _mm512_fmadd_pd(ld!(c.gt[0]), tq, _mm512_add_pd(f, ld!(s.u[0])));
            z[1] = _mm512_fmadd_pd(ld!(c.gt[1]), tq, ld!(s.u[1]));
            let (b0, b1) = (ld!(c.b[0]), ld!(c.b[1]));
            u[0] = _mm512_fmadd_pd(b0, z[0], _mm512_mul_pd(b1, z[1]));
            u[1] = _mm512_fnmadd_pd(b1, z[0], _mm512_mul_pd(b0, z[1]));
        } else {
            for comp in 0..2 {
                z[comp] = _mm512_fmadd_pd(
                    ld!(c.gt[comp]),
                    tq,
                    _mm512_fmadd_pd(ld!(c.gf[comp]), f, ld!(s.u[comp])),
                );
            }
            for comp in 0..2 {
                u[comp] = if affine {
                    _mm512_fmadd_pd(
                        ld!(c.b[2 * comp]),
                        z[0],
                        _mm512_fmadd_pd(
                            ld!(c.b[2 * comp + 1]),
                            z[1],
                            _mm512_fmadd_pd(ld!(c.c1[comp]), tt, ld!(c.c0[comp])),
                        ),
                    )
                } else {
                    _mm512_fmadd_pd(
                        ld!(c.b[2 * comp]),
                        z[0],
                        _mm512_mul_pd(ld!(c.b[2 * comp + 1]), z[1]),
                    )
                };
            }
        }
        for (r, acc) in acc.iter_mut().enumerate() {
            *acc = _mm512_fmadd_pd(
                ld!(c.rows[r][0]),
                u[0],
                _mm512_fmadd_pd(ld!(c.rows[r][1]), u[1], *acc),
            );
        }
        for comp in 0..2 {
            _mm512_storeu_pd(s.z[comp].as_mut_ptr(), z[comp]);
            _mm512_storeu_pd(s.u[comp].as_mut_ptr(), u[comp]);
        }
    }
    // lanes (l, l+4), then (l, l+2), then (0, 1): the sums of advance_avx2.
    std::array::from_fn(|r| {
        let a = acc[r];
        let h = _mm256_add_pd(_mm512_castpd512_pd256(a), _mm512_extractf64x4_pd::<1>(a));
        let q = _mm_add_pd(_mm256_castpd256_pd128(h), _mm256_extractf128_pd::<1>(h));
        _mm_cvtsd_f64(_mm_add_sd(q, _mm_unpackhi_pd(q, q)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_and_portable_block_loops_agree() {
        // the drive in every chunk, in the second only, in none; compact pairs in no chunk,
        // in the first.
        for (compact, split) in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2)] {
            agree(compact, split);
        }
    }

    /// two chunks of pseudo-random coefficients and states, the chunks before `compact` in
    /// the compact form (`B_k = [[b_0, b_1], [-b_1, b_0]]`, `gf = (1, 0)`).
    fn fill(compact: usize) -> (Vec<Blocks>, Vec<BlockState>) {
        let mut x = 0.123456789f64;
        let mut next = || {
            x = (x * 997.0 + 0.1).fract();
            x - 0.5
        };
        let mut coef = vec![Blocks::default(); 2];
        let mut state = vec![BlockState::default(); 2];
        for c in coef.iter_mut() {
            for a in
                c.b.iter_mut()
                    .chain(&mut c.c0)
                    .chain(&mut c.c1)
                    .chain(&mut c.gf)
                    .chain(&mut c.gt)
            {
                a.iter_mut().for_each(|v| *v = next());
            }
            for r in c.rows.iter_mut() {
                r.iter_mut().flatten().for_each(|v| *v = next());
            }
        }
        for c in coef.iter_mut().take(compact) {
            c.b[2] = c.b[1].map(|v| -v);
            c.b[3] = c.b[0];
            c.gf = [[1.0; LANES], [0.0; LANES]];
        }
        for s in state.iter_mut() {
            s.u.iter_mut().flatten().for_each(|v| *v = next());
        }
        (coef, state)
    }

    /// each kernel with the chunks before `compact` taken in the compact form.
    fn run(
        kernel: Kernel,
        coef: &[Blocks],
        state: &mut [BlockState],
        compact: usize,
        split: usize,
    ) -> [f64; ROWS] {
        let (last, t) = ([1.5e5, -2e3], 61.25);
        match kernel {
            // SAFETY: the callers check `available`.
            Kernel::Avx2 => unsafe { advance_avx2::<ROWS>(coef, state, last, t, (compact, split)) },
            // SAFETY: as above.
            Kernel::Avx512 => unsafe {
                advance_avx512::<ROWS>(coef, state, last, t, (compact, split))
            },
            Kernel::Portable => advance_portable::<ROWS>(coef, state, last, t, (compact, split)),
        }
    }

    /// the kernels with the drive from chunk `split` on and compact pairs before `compact`:
    /// the vector kernels to round-off of the portable one and with each other's bits; the
    /// compact chunks with the bits of the same coefficients taken in the general form.
    fn agree(compact: usize, split: usize) {
        let (coef, state) = fill(compact);
        let kernels: Vec<Kernel> = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512]
            .into_iter()
            .filter(|k| k.available())
            .collect();
        let mut outs = Vec::new();
        for &kernel in &kernels {
            let (mut s1, mut s2) = (state.clone(), state.clone());
            let a = run(kernel, &coef, &mut s1, compact, split);
            let b = run(kernel, &coef, &mut s2, 0, split);
            assert_eq!(a, b, "{} compact {compact} split {split}", kernel.name());
            for (p, q) in s1.iter().zip(&s2) {
                assert_eq!(p.u, q.u);
                assert_eq!(p.z, q.z);
            }
            outs.push((kernel, a, s1));
        }
        let (_, a, sa) = &outs[0];
        for (kernel, b, sb) in &outs[1..] {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{x} vs {y}");
            }
            for (p, q) in sa.iter().zip(sb) {
                for (x, y) in p.u.iter().flatten().zip(q.u.iter().flatten()) {
                    assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0));
                }
            }
            if *kernel == Kernel::Avx512 {
                // the AVX-512 loop: the bits of the AVX2 one.
                let (_, c, sc) = &outs[1];
                assert_eq!(b, c);
                for (p, q) in sb.iter().zip(sc) {
                    assert_eq!(p.u, q.u);
                    assert_eq!(p.z, q.z);
                }
            }
        }
    }
}
