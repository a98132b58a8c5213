//! many linear forms at once: `out_i = a_i · x` for every row `a_i` of a matrix, eight rows
//! in the lanes of one vector (rows grouped by [`GROUP`], each group stored column by
//! column). each row is summed exactly as [`crate::linalg::dot`] sums it (four partial sums,
//! the tail, the same order), so the results have the bits of the row-by-row products; the
//! lanes only run eight such sums side by side (the compiler turns the lane loops into vector
//! instructions of the kernel the caller is compiled for).

// the kernels index several parallel lane arrays by the same lane: explicit indices read best.
#![allow(clippy::needless_range_loop)]

/// the rows of one vector of lanes.
pub const GROUP: usize = 8;

/// a `rows × cols` matrix by groups of [`GROUP`] rows, column by column within a group
/// (rows past `rows` are zero).
#[derive(Debug, Clone, Default)]
pub struct RowGroups {
    rows: usize,
    cols: usize,
    data: Vec<[f64; GROUP]>,
}

impl RowGroups {
    /// the matrix of entries `a(i, j)`.
    pub fn new(rows: usize, cols: usize, a: impl Fn(usize, usize) -> f64) -> Self {
        let groups = rows.div_ceil(GROUP);
        let mut data = vec![[0.0; GROUP]; groups * cols];
        for g in 0..groups {
            for j in 0..cols {
                for r in 0..GROUP {
                    let i = g * GROUP + r;
                    if i < rows {
                        data[g * cols + j][r] = a(i, j);
                    }
                }
            }
        }
        Self { rows, cols, data }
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
                        acc[k][r] += cols[k][r] * xs[k];
                    }
                }
            }
            let mut tail = [0.0f64; GROUP];
            for (col, &xj) in group[body..].iter().zip(&x[body..]) {
                for r in 0..GROUP {
                    tail[r] += col[r] * xj;
                }
            }
            let base = g * GROUP;
            for r in 0..GROUP.min(self.rows - base) {
                out[base + r] = (acc[0][r] + acc[1][r]) + (acc[2][r] + acc[3][r]) + tail[r];
            }
        }
    }

    /// `out[i] = Σ_c crate::linalg::dot(a_i[c L..(c + 1) L], x[c L..(c + 1) L])` summed in
    /// order from zero, `L = chunk` (a multiple of 4 that divides the columns): the sums of a
    /// row taken chunk by chunk.
    #[inline(always)]
    pub fn chunked_dots(&self, x: &[f64], chunk: usize, out: &mut [f64]) {
        let cols = self.cols;
        debug_assert!(chunk.is_multiple_of(4) && cols.is_multiple_of(chunk));
        let x = &x[..cols];
        for (g, group) in self.data.chunks_exact(cols).enumerate() {
            let mut s = [0.0f64; GROUP];
            for (cols, xs) in group.chunks_exact(chunk).zip(x.chunks_exact(chunk)) {
                let mut acc = [[0.0f64; GROUP]; 4];
                for (cols, xs) in cols.chunks_exact(4).zip(xs.chunks_exact(4)) {
                    for k in 0..4 {
                        for r in 0..GROUP {
                            acc[k][r] += cols[k][r] * xs[k];
                        }
                    }
                }
                for r in 0..GROUP {
                    // `+ 0.0`: the empty tail of `dot`.
                    s[r] += (acc[0][r] + acc[1][r]) + (acc[2][r] + acc[3][r]) + 0.0;
                }
            }
            let (base, len) = (g * GROUP, GROUP.min(self.rows - g * GROUP));
            out[base..base + len].copy_from_slice(&s[..len]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::dot;

    fn fill(k: usize) -> f64 {
        ((k as f64 * 0.618_033_988_7).fract() - 0.5) * (1.0 + (k % 7) as f64 * 1e3)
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
        for (rows, cols) in [(13, 32), (91, 192), (3, 16)] {
            let a = |i: usize, j: usize| fill(i * 37 + j * 11);
            let x: Vec<f64> = (0..cols).map(|j| fill(j * 5 + 2)).collect();
            let m = RowGroups::new(rows, cols, a);
            let mut out = vec![f64::NAN; rows];
            m.chunked_dots(&x, 16, &mut out);
            for (i, o) in out.iter().enumerate() {
                let row: Vec<f64> = (0..cols).map(|j| a(i, j)).collect();
                let mut s = 0.0;
                for (w, z) in row.chunks_exact(16).zip(x.chunks_exact(16)) {
                    s += dot(w, z);
                }
                assert_eq!(o.to_bits(), s.to_bits(), "row {i}");
            }
        }
    }
}
