//! many linear forms at once: `out_i = a_i · x` for every row `a_i` of a matrix, eight rows
//! in the lanes of one vector (rows grouped by [`GROUP`], each group stored column by
//! column). each row is summed exactly as [`crate::linalg::dot`] sums it (four partial sums,
//! the tail, the same order), so the results have the bits of the row-by-row products; the
//! lanes only run eight such sums side by side (the compiler turns the lane loops into vector
//! instructions of the kernel the caller is compiled for). [`RowGroups::fused_dots`] is
//! the exception: one running sum per dot, fused multiply-adds, for forms whose rounding is
//! free.

// the kernels index several parallel lane arrays by the same lane: explicit indices read best.
#![allow(clippy::needless_range_loop)]

use super::lanes::Lanes;
use super::Kernel;

/// the rows of one vector of lanes.
pub const GROUP: usize = 8;

/// the vectors that [`RowGroups::dots_many`] takes through the matrix together (four partial
/// sums each: sixteen vector registers).
pub const TILE: usize = 4;

/// the groups of columns (`[f64; GROUP]`, 64 bytes each) from which [`RowGroups::dots_many`]
/// reads the matrix once per tile (below, the matrix stays in the L1 cache and one vector at
/// a time is as fast).
const TILED: usize = 512;

/// a `rows × cols` matrix by groups of [`GROUP`] rows, column by column within a group
/// (rows past `rows` are zero). each column of a group is one 64-byte aligned [`Lanes`]: a
/// vector load that never splits a cache line (split AVX-512 loads ran the norm kernel about
/// 1.5 times slower).
#[derive(Debug, Clone, Default)]
pub struct RowGroups {
    rows: usize,
    cols: usize,
    data: Vec<Lanes<GROUP>>,
    /// the columns `lo..hi` of each group outside which its entries are all zero (an upper
    /// trapezoidal matrix: its groups start further and further right), skipped by
    /// [`RowGroups::fused_dots`].
    span: Vec<(usize, usize)>,
}

impl RowGroups {
    /// the matrix of entries `a(i, j)`.
    pub fn new(rows: usize, cols: usize, a: impl Fn(usize, usize) -> f64) -> Self {
        let groups = rows.div_ceil(GROUP);
        let mut data = vec![Lanes([0.0; GROUP]); groups * cols];
        for g in 0..groups {
            for j in 0..cols {
                for r in 0..GROUP {
                    let i = g * GROUP + r;
                    if i < rows {
                        data[g * cols + j].0[r] = a(i, j);
                    }
                }
            }
        }
        let span = data
            .chunks_exact(cols.max(1))
            .map(|group| {
                let nonzero = |c: &Lanes<GROUP>| c.0.iter().any(|&x| x != 0.0);
                match group.iter().position(nonzero) {
                    Some(lo) => (lo, cols - group.iter().rev().position(nonzero).unwrap_or(0)),
                    None => (0, 0),
                }
            })
            .collect();
        Self {
            rows,
            cols,
            data,
            span,
        }
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    /// `out[i] = crate::linalg::dot(a_i, x)` for every row (the same bits).
    #[inline(always)]
    pub fn dots(&self, x: &[f64], out: &mut [f64]) {
        let cols = self.cols;
        let x = &x[..cols];
        let body = cols / 4 * 4;
        for (g, group) in self.data.chunks_exact(cols).enumerate() {
            let mut acc = [[0.0f64; GROUP]; 4];
            // column j into partial sum j % 4, four columns at a time (constant indices: the
            // partial sums stay in registers).
            for (cols, xs) in group[..body].chunks_exact(4).zip(x[..body].chunks_exact(4)) {
                for k in 0..4 {
                    for r in 0..GROUP {
                        acc[k][r] += cols[k].0[r] * xs[k];
                    }
                }
            }
            let mut tail = [0.0f64; GROUP];
            for (col, &xj) in group[body..].iter().zip(&x[body..]) {
                for r in 0..GROUP {
                    tail[r] += col.0[r] * xj;
                }
            }
            let base = g * GROUP;
            for r in 0..GROUP.min(self.rows - base) {
                out[base + r] = (acc[0][r] + acc[1][r]) + (acc[2][r] + acc[3][r]) + tail[r];
            }
        }
    }

    /// [`RowGroups::dots`] of the `count` vectors `x[c cols..(c + 1) cols]` into
    /// `out[c rows..(c + 1) rows]` (the same bits). a matrix larger than the L1 cache is read
    /// once per [`TILE`] vectors instead of once per vector.
    #[inline(always)]
    pub fn dots_many(&self, x: &[f64], count: usize, out: &mut [f64]) {
        let (rows, cols) = (self.rows, self.cols);
        let tiles = if self.data.len() >= TILED {
            count / TILE
        } else {
            0
        };
        let body = cols / 4 * 4;
        for tile in 0..tiles {
            let xs: [&[f64]; TILE] =
                std::array::from_fn(|c| &x[(tile * TILE + c) * cols..][..cols]);
            let x4: [&[[f64; 4]]; TILE] = std::array::from_fn(|c| xs[c][..body].as_chunks().0);
            for (g, group) in self.data.chunks_exact(cols).enumerate() {
                // the four partial sums of `dots` of each vector (four named arrays: the
                // compiler keeps them in registers).
                let [mut a0, mut a1, mut a2, mut a3] = [[[0.0f64; GROUP]; TILE]; 4];
                for (j, a) in group[..body].chunks_exact(4).enumerate() {
                    four_columns(a, &x4, j, [&mut a0, &mut a1, &mut a2, &mut a3]);
                }
                let mut tail = [[0.0f64; GROUP]; TILE];
                for (j, col) in group[body..].iter().enumerate() {
                    for c in 0..TILE {
                        let xj = xs[c][body + j];
                        for r in 0..GROUP {
                            tail[c][r] += col.0[r] * xj;
                        }
                    }
                }
                let base = g * GROUP;
                for c in 0..TILE {
                    let o = &mut out[(tile * TILE + c) * rows..][..rows];
                    for r in 0..GROUP.min(rows - base) {
                        o[base + r] = (a0[c][r] + a1[c][r]) + (a2[c][r] + a3[c][r]) + tail[c][r];
                    }
                }
            }
        }
        for c in tiles * TILE..count {
            self.dots(&x[c * cols..][..cols], &mut out[c * rows..][..rows]);
        }
    }
}

/// columns `4 j .. 4 j + 4` of a group (`a`) on [`TILE`] vectors (`x4[c][j]`, their four
/// entries there): column `4 j + k` into the partial sum `k` of each vector (`acc[k][c]`), as
/// [`RowGroups::dots`] adds it for one vector (a product, then a sum).
#[inline(always)]
fn four_columns(
    a: &[Lanes<GROUP>],
    x4: &[&[[f64; 4]]; TILE],
    j: usize,
    acc: [&mut [[f64; GROUP]; TILE]; 4],
) {
    let [a0, a1, a2, a3] = acc;
    for c in 0..TILE {
        let xc = x4[c][j];
        for r in 0..GROUP {
            a0[c][r] += a[0].0[r] * xc[0];
        }
        for r in 0..GROUP {
            a1[c][r] += a[1].0[r] * xc[1];
        }
        for r in 0..GROUP {
            a2[c][r] += a[2].0[r] * xc[2];
        }
        for r in 0..GROUP {
            a3[c][r] += a[3].0[r] * xc[3];
        }
    }
}

/// `a b + c`: one fused multiply-add with `FUSED` (inside a kernel compiled with FMA), a
/// product and a sum without.
#[inline(always)]
fn madd<const FUSED: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FUSED {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// the vectors that [`RowGroups::fused_dots`] takes through the matrix together.
pub const FUSED_TILE: usize = 8;

impl RowGroups {
    /// `out[c rows + i] = a_i · x[c cols..(c + 1) cols]` for the `count` vectors, each dot
    /// one running sum over the columns in order, with fused multiply-adds except with the
    /// portable `kernel`: `fused_dots_many` compiled for the kernel (a fused
    /// multiply-add outside code compiled with FMA is a call to libm's `fma`). the two vector
    /// kernels give the same bits.
    pub fn fused_dots(
        &self,
        kernel: Kernel,
        x: &[f64],
        count: usize,
        xt: &mut Vec<[f64; FUSED_TILE]>,
        out: &mut [f64],
    ) {
        match kernel {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx2` is only ever chosen when the CPU has AVX2 and FMA.
            Kernel::Avx2 => unsafe { fused_dots_avx2(self, x, count, xt, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx512` is only ever chosen when the CPU has AVX-512 and FMA.
            Kernel::Avx512 => unsafe { fused_dots_avx512(self, x, count, xt, out) },
            _ => self.fused_dots_many::<false, false>(x, count, xt, out),
        }
    }

    /// `out[c rows + i] = a_i · x[c cols..(c + 1) cols]` for the `count` vectors, each dot
    /// one running sum over the columns in order (`FUSED`: fused multiply-adds), the matrix
    /// read once per tile of [`FUSED_TILE`] vectors: by two groups of rows and the whole tile
    /// per pass when `WIDE` (32 accumulators: AVX-512's registers), else by one group and
    /// half the tile (8 accumulators: AVX2's 16 registers hold them with the operands). the
    /// order of the sums does not depend on `WIDE`. not the bits of [`RowGroups::dots`]: for
    /// the forms whose rounding is free. `xt` is working memory. private: called with
    /// `FUSED` from code not compiled with FMA, each multiply-add would be a call to libm's
    /// `fma` ([`RowGroups::fused_dots`] compiles it for the kernel).
    #[inline(always)]
    fn fused_dots_many<const FUSED: bool, const WIDE: bool>(
        &self,
        x: &[f64],
        count: usize,
        xt: &mut Vec<[f64; FUSED_TILE]>,
        out: &mut [f64],
    ) {
        let (rows, cols) = (self.rows, self.cols);
        let mut first = 0;
        while first < count {
            let tile = (count - first).min(FUSED_TILE);
            // the tile's vectors side by side, column by column (unused ones zero; a full
            // tile overwrites every entry, so `xt` is only cleared for a partial one).
            xt.resize(cols, [0.0; FUSED_TILE]);
            if tile == FUSED_TILE {
                let x = &x[first * cols..(first + FUSED_TILE) * cols];
                for (j, t) in xt.iter_mut().enumerate() {
                    for (c, tc) in t.iter_mut().enumerate() {
                        *tc = x[c * cols + j];
                    }
                }
            } else {
                xt.iter_mut().for_each(|t| *t = [0.0; FUSED_TILE]);
                for c in 0..tile {
                    for (t, &xj) in xt.iter_mut().zip(&x[(first + c) * cols..][..cols]) {
                        t[c] = xj;
                    }
                }
            }
            let groups = self.data.len() / cols.max(1);
            // the columns of a group outside its span are zero: a sum without them is the
            // same (for a finite x), one running sum per dot.
            let group = |g: usize| &self.data[g * cols..(g + 1) * cols];
            let mut store = |g: usize, c0: usize, acc: &[[f64; GROUP]]| {
                let base = g * GROUP;
                let len = GROUP.min(rows - base);
                for (c, acc) in acc.iter().enumerate().take(tile.saturating_sub(c0)) {
                    out[(first + c0 + c) * rows + base..][..len].copy_from_slice(&acc[..len]);
                }
            };
            if WIDE {
                for p in 0..groups.div_ceil(2) {
                    let both = 2 * p + 1 < groups;
                    let second = if both { 2 * p + 1 } else { 2 * p };
                    let (lo, hi) = union(self.span[2 * p], self.span[second]);
                    let acc = fused_pair::<FUSED>(
                        &group(2 * p)[lo..hi],
                        &group(second)[lo..hi],
                        &xt[lo..hi],
                    );
                    for (h, acc) in acc.iter().enumerate().take(1 + both as usize) {
                        store(2 * p + h, 0, acc);
                    }
                }
            } else {
                for g in 0..groups {
                    let (lo, hi) = self.span[g];
                    for half in 0..(tile.div_ceil(HALF_TILE)) {
                        let acc =
                            fused_half::<FUSED>(&group(g)[lo..hi], &xt[lo..hi], half * HALF_TILE);
                        store(g, half * HALF_TILE, &acc);
                    }
                }
            }
            first += tile;
        }
    }
}

/// the columns of two spans together (an empty span joins nothing).
#[inline(always)]
fn union(a: (usize, usize), b: (usize, usize)) -> (usize, usize) {
    match (a.0 < a.1, b.0 < b.1) {
        (true, true) => (a.0.min(b.0), a.1.max(b.1)),
        (true, false) => a,
        (false, _) => b,
    }
}

/// the vectors of one pass of `RowGroups::fused_dots_many` when not `WIDE`.
const HALF_TILE: usize = FUSED_TILE / 2;

/// `RowGroups::fused_dots_many` compiled with AVX2 and FMA (one group by four vectors).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fused_dots_avx2(
    m: &RowGroups,
    x: &[f64],
    count: usize,
    xt: &mut Vec<[f64; FUSED_TILE]>,
    out: &mut [f64],
) {
    m.fused_dots_many::<true, false>(x, count, xt, out)
}

/// `RowGroups::fused_dots_many` compiled with AVX-512 and FMA (two groups by eight vectors).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn fused_dots_avx512(
    m: &RowGroups,
    x: &[f64],
    count: usize,
    xt: &mut Vec<[f64; FUSED_TILE]>,
    out: &mut [f64],
) {
    m.fused_dots_many::<true, true>(x, count, xt, out)
}

/// the dots of one group of rows (`a`, column by column) with the [`HALF_TILE`] vectors of
/// `xt` from `c0` on: one running sum per row and vector.
#[inline(always)]
fn fused_half<const FUSED: bool>(
    a: &[Lanes<GROUP>],
    xt: &[[f64; FUSED_TILE]],
    c0: usize,
) -> [[f64; GROUP]; HALF_TILE] {
    let z = [0.0f64; GROUP];
    let (mut a0, mut a1, mut a2, mut a3) = (z, z, z, z);
    for (ca, xj) in a.iter().zip(xt) {
        let xj = &xj[c0..c0 + HALF_TILE];
        for r in 0..GROUP {
            a0[r] = madd::<FUSED>(ca.0[r], xj[0], a0[r]);
            a1[r] = madd::<FUSED>(ca.0[r], xj[1], a1[r]);
            a2[r] = madd::<FUSED>(ca.0[r], xj[2], a2[r]);
            a3[r] = madd::<FUSED>(ca.0[r], xj[3], a3[r]);
        }
    }
    [a0, a1, a2, a3]
}

/// the dots of two groups of rows (`a`, `b`, column by column) with the [`FUSED_TILE`]
/// vectors of `xt` (column by column): one running sum per row and vector (sixteen named
/// arrays: the compiler keeps them in registers and runs the rows in the lanes).
#[inline(always)]
fn fused_pair<const FUSED: bool>(
    a: &[Lanes<GROUP>],
    b: &[Lanes<GROUP>],
    xt: &[[f64; FUSED_TILE]],
) -> [[[f64; GROUP]; FUSED_TILE]; 2] {
    let z = [0.0f64; GROUP];
    let (mut a0, mut a1, mut a2, mut a3, mut a4, mut a5, mut a6, mut a7) = (z, z, z, z, z, z, z, z);
    let (mut b0, mut b1, mut b2, mut b3, mut b4, mut b5, mut b6, mut b7) = (z, z, z, z, z, z, z, z);
    for ((ca, cb), xj) in a.iter().zip(b).zip(xt) {
        for r in 0..GROUP {
            a0[r] = madd::<FUSED>(ca.0[r], xj[0], a0[r]);
            a1[r] = madd::<FUSED>(ca.0[r], xj[1], a1[r]);
            a2[r] = madd::<FUSED>(ca.0[r], xj[2], a2[r]);
            a3[r] = madd::<FUSED>(ca.0[r], xj[3], a3[r]);
            a4[r] = madd::<FUSED>(ca.0[r], xj[4], a4[r]);
            a5[r] = madd::<FUSED>(ca.0[r], xj[5], a5[r]);
            a6[r] = madd::<FUSED>(ca.0[r], xj[6], a6[r]);
            a7[r] = madd::<FUSED>(ca.0[r], xj[7], a7[r]);
            b0[r] = madd::<FUSED>(cb.0[r], xj[0], b0[r]);
            b1[r] = madd::<FUSED>(cb.0[r], xj[1], b1[r]);
            b2[r] = madd::<FUSED>(cb.0[r], xj[2], b2[r]);
            b3[r] = madd::<FUSED>(cb.0[r], xj[3], b3[r]);
            b4[r] = madd::<FUSED>(cb.0[r], xj[4], b4[r]);
            b5[r] = madd::<FUSED>(cb.0[r], xj[5], b5[r]);
            b6[r] = madd::<FUSED>(cb.0[r], xj[6], b6[r]);
            b7[r] = madd::<FUSED>(cb.0[r], xj[7], b7[r]);
        }
    }
    [
        [a0, a1, a2, a3, a4, a5, a6, a7],
        [b0, b1, b2, b3, b4, b5, b6, b7],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::dot;

    fn fill(k: usize) -> f64 {
        ((k as f64 * 0.618_033_988_7).fract() - 0.5) * (1.0 + (k % 7) as f64 * 1e3)
    }

    #[test]
    fn fused_dots_are_the_dots_to_round_off() {
        // tiles of eight, a rest, one or two groups of rows, an odd group count.
        for (rows, cols, count) in [
            (1, 3, 1),
            (8, 5, 9),
            (13, 16, 8),
            (91, 192, 11),
            (91, 91, 3),
        ] {
            let a = |i: usize, j: usize| fill(i * 131 + j * 7 + 3);
            let x: Vec<f64> = (0..cols * count).map(|j| fill(j * 17 + 1)).collect();
            let m = RowGroups::new(rows, cols, a);
            for fused in [false, true] {
                let mut out = vec![f64::NAN; rows * count];
                if fused {
                    m.fused_dots_many::<true, true>(&x, count, &mut Vec::new(), &mut out);
                } else {
                    m.fused_dots_many::<false, false>(&x, count, &mut Vec::new(), &mut out);
                }
                for c in 0..count {
                    for i in 0..rows {
                        let row: Vec<f64> = (0..cols).map(|j| a(i, j)).collect();
                        let xc = &x[c * cols..(c + 1) * cols];
                        let exact = dot(&row, xc);
                        let scale: f64 = row.iter().zip(xc).map(|(p, q)| (p * q).abs()).sum();
                        let got = out[c * rows + i];
                        assert!(
                            (got - exact).abs() <= 4.0 * cols as f64 * f64::EPSILON * scale,
                            "{rows}x{cols} vector {c} row {i} fused {fused}: {got} vs {exact}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn fused_dots_have_the_same_bits_in_both_layouts_and_vector_kernels() {
        for (rows, cols, count) in [(8, 5, 9), (13, 16, 8), (91, 192, 11), (17, 30, 3)] {
            let a = |i: usize, j: usize| fill(i * 131 + j * 7 + 3);
            let x: Vec<f64> = (0..cols * count).map(|j| fill(j * 17 + 1)).collect();
            let m = RowGroups::new(rows, cols, a);
            let run = |f: &dyn Fn(&mut Vec<f64>)| {
                let mut out = vec![f64::NAN; rows * count];
                f(&mut out);
                out.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            };
            let wide = run(&|o| m.fused_dots_many::<true, true>(&x, count, &mut Vec::new(), o));
            let half = run(&|o| m.fused_dots_many::<true, false>(&x, count, &mut Vec::new(), o));
            assert_eq!(wide, half, "{rows}x{cols}, {count} vectors");
            for kernel in [Kernel::Avx2, Kernel::Avx512]
                .into_iter()
                .filter(|k| k.available())
            {
                let got = run(&|o| m.fused_dots(kernel, &x, count, &mut Vec::new(), o));
                assert_eq!(
                    got,
                    wide,
                    "{} {rows}x{cols}, {count} vectors",
                    kernel.name()
                );
            }
            let portable =
                run(&|o| m.fused_dots_many::<false, true>(&x, count, &mut Vec::new(), o));
            let p2 = run(&|o| m.fused_dots(Kernel::Portable, &x, count, &mut Vec::new(), o));
            assert_eq!(portable, p2, "portable {rows}x{cols}, {count} vectors");
        }
    }

    /// an upper trapezoidal matrix (rows zero before their index, as the norm map's), a
    /// group of zero rows and trailing zero columns: the dots that skip the zero columns of
    /// each group have the bits of one running sum over every column, in every layout and
    /// kernel (a zero term leaves a finite sum as it is).
    #[test]
    fn fused_dots_skip_the_zero_columns_of_each_group_with_the_same_bits() {
        for (rows, cols, count) in [(91, 192, 11), (13, 30, 9), (24, 40, 3), (1, 4, 2)] {
            let a = |i: usize, j: usize| {
                let zero = j < i || (8..16).contains(&i) || j + 3 >= cols;
                if zero {
                    0.0
                } else {
                    fill(i * 131 + j * 7 + 3)
                }
            };
            let m = RowGroups::new(rows, cols, a);
            let groups = rows.div_ceil(GROUP);
            assert_eq!(m.span.len(), groups);
            for (g, &(lo, hi)) in m.span.iter().enumerate() {
                if g == 1 {
                    assert_eq!((lo, hi), (0, 0), "group {g} of {rows} x {cols}");
                } else {
                    assert_eq!(
                        (lo, hi),
                        ((g * GROUP).min(cols - 3), cols - 3),
                        "group {g} of {rows} x {cols}"
                    );
                }
            }
            let x: Vec<f64> = (0..cols * count).map(|j| fill(j * 17 + 1)).collect();
            let reference = |fused: bool| -> Vec<u64> {
                let mut out = Vec::with_capacity(rows * count);
                for c in 0..count {
                    for i in 0..rows {
                        let xc = &x[c * cols..(c + 1) * cols];
                        let s = (0..cols).fold(0.0f64, |s, j| {
                            if fused {
                                a(i, j).mul_add(xc[j], s)
                            } else {
                                a(i, j) * xc[j] + s
                            }
                        });
                        out.push(s.to_bits());
                    }
                }
                out
            };
            let run = |f: &dyn Fn(&mut Vec<f64>)| {
                let mut out = vec![f64::NAN; rows * count];
                f(&mut out);
                out.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            };
            let (fused, plain) = (reference(true), reference(false));
            let wide = run(&|o| m.fused_dots_many::<true, true>(&x, count, &mut Vec::new(), o));
            let half = run(&|o| m.fused_dots_many::<true, false>(&x, count, &mut Vec::new(), o));
            assert_eq!(wide, fused, "wide {rows}x{cols}");
            assert_eq!(half, fused, "half {rows}x{cols}");
            let p = run(&|o| m.fused_dots_many::<false, false>(&x, count, &mut Vec::new(), o));
            assert_eq!(p, plain, "portable {rows}x{cols}");
            for kernel in [Kernel::Avx2, Kernel::Avx512]
                .into_iter()
                .filter(|k| k.available())
            {
                let got = run(&|o| m.fused_dots(kernel, &x, count, &mut Vec::new(), o));
                assert_eq!(got, fused, "{} {rows}x{cols}", kernel.name());
            }
        }
    }

    #[test]
    fn row_groups_give_the_bits_of_row_by_row_dots() {
        for (rows, cols) in [(1, 1), (13, 13), (19, 22), (91, 91), (9, 7)] {
            let a = |i: usize, j: usize| fill(i * 131 + j * 7 + 3);
            let x: Vec<f64> = (0..cols).map(|j| fill(j * 17 + 1)).collect();
            let m = RowGroups::new(rows, cols, a);
            let mut out = vec![f64::NAN; rows];
            m.dots(&x, &mut out);
            for (i, o) in out.iter().enumerate() {
                let row: Vec<f64> = (0..cols).map(|j| a(i, j)).collect();
                assert_eq!(
                    o.to_bits(),
                    dot(&row, &x).to_bits(),
                    "row {i} of {rows} x {cols}"
                );
            }
        }
    }

    #[test]
    fn many_vectors_give_the_bits_of_one_at_a_time() {
        for (rows, cols, count) in [(13, 13, 8), (19, 22, 7), (91, 91, 8), (9, 7, 3), (3, 4, 5)] {
            let m = RowGroups::new(rows, cols, |i, j| fill(i * 131 + j * 7 + 3));
            let x: Vec<f64> = (0..cols * count).map(|j| fill(j * 17 + 1)).collect();
            let mut many = vec![f64::NAN; rows * count];
            m.dots_many(&x, count, &mut many);
            for c in 0..count {
                let mut one = vec![f64::NAN; rows];
                m.dots(&x[c * cols..(c + 1) * cols], &mut one);
                for (i, (a, b)) in many[c * rows..(c + 1) * rows].iter().zip(&one).enumerate() {
                    assert_eq!(a.to_bits(), b.to_bits(), "dots: row {i}, vector {c}");
                }
            }
        }
    }
}
