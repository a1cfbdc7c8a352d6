//! Banded linear systems `A x = b` (`A` n × n with `kl` sub- and `ku` super-diagonals), by
//! Gaussian elimination with partial pivoting (the algorithm of LAPACK's `dgbtf2`/`dgbtrs`):
//! O(n kl (kl + ku)) operations, storage for the band plus the `kl` diagonals of fill-in that
//! row interchanges create. Used by the spline fits, whose systems are banded.

/// An LU factorisation `P A = L U` of a banded matrix, kept for many right-hand sides.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct BandedLu {
    n: usize,
    kl: usize,
    ku: usize,
    /// Column-major band storage: `A(i, j)` at `ab[(kl + ku + i − j) + j · rows]`.
    ab: Vec<f64>,
    rows: usize,
    pivots: Vec<usize>,
}

impl BandedLu {
    /// A zero n × n matrix with `kl` sub- and `ku` super-diagonals, to be filled by
    /// [`BandedLu::set`] and factored by [`BandedLu::factor`].
    pub fn zeros(n: usize, kl: usize, ku: usize) -> Self {
        let rows = 2 * kl + ku + 1;
        BandedLu { n, kl, ku, ab: vec![0.0; rows * n], rows, pivots: (0..n).collect() }
    }

    #[inline]
    fn at(&self, i: usize, j: usize) -> usize {
        self.kl + self.ku + i - j + j * self.rows
    }

    #[cfg(test)]
    /// Set `A(i, j)` (inside the band: `j ≤ i + ku`, `i ≤ j + kl`).
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(j <= i + self.ku && i <= j + self.kl, "({i}, {j}) is outside the band");
        let k = self.at(i, j);
        self.ab[k] = v;
    }

    /// Add `v` to `A(i, j)` (inside the band).
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(j <= i + self.ku && i <= j + self.kl, "({i}, {j}) is outside the band");
        let k = self.at(i, j);
        self.ab[k] += v;
    }

    /// Factor in place; `false` if a pivot is exactly zero (a singular matrix).
    pub fn factor(&mut self) -> bool {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        let mut ju = 0;
        for j in 0..n {
            let km = kl.min(n - 1 - j);
            let mut p = 0;
            let mut best = 0.0;
            for r in 0..=km {
                let v = self.ab[self.at(j + r, j)].abs();
                if v > best {
                    best = v;
                    p = r;
                }
            }
            self.pivots[j] = j + p;
            if best == 0.0 {
                return false;
            }
            ju = ju.max((j + ku + p).min(n - 1));
            if p != 0 {
                for c in j..=ju {
                    let (a, b) = (self.at(j, c), self.at(j + p, c));
                    self.ab.swap(a, b);
                }
            }
            let pivot = self.ab[self.at(j, j)];
            for r in 1..=km {
                let k = self.at(j + r, j);
                self.ab[k] /= pivot;
            }
            for c in j + 1..=ju {
                let u = self.ab[self.at(j, c)];
                if u == 0.0 {
                    continue;
                }
                for r in 1..=km {
                    let l = self.ab[self.at(j + r, j)];
                    let k = self.at(j + r, c);
                    self.ab[k] -= l * u;
                }
            }
        }
        true
    }

    /// Solve `A x = b` in place (after [`BandedLu::factor`]).
    pub fn solve(&self, b: &mut [f64]) {
        let (n, kl) = (self.n, self.kl);
        for j in 0..n {
            let p = self.pivots[j];
            if p != j {
                b.swap(j, p);
            }
            let km = kl.min(n - 1 - j);
            for r in 1..=km {
                b[j + r] -= self.ab[self.at(j + r, j)] * b[j];
            }
        }
        let kv = self.kl + self.ku;
        for j in (0..n).rev() {
            b[j] /= self.ab[self.at(j, j)];
            for i in j.saturating_sub(kv)..j {
                b[i] -= self.ab[self.at(i, j)] * b[j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_banded_system_that_needs_pivoting() {
        // A tridiagonal-plus system with a zero on the diagonal (pivoting required).
        let n = 7;
        let (kl, ku) = (2, 1);
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut lu = BandedLu::zeros(n, kl, ku);
        for i in 0..n {
            for j in i.saturating_sub(kl)..(i + ku + 1).min(n) {
                let v = if i == j && i == 0 { 0.0 } else { 1.0 + (3 * i + 5 * j) as f64 % 7.0 - 3.0 };
                dense[(i, j)] = v;
                lu.set(i, j, v);
            }
        }
        assert!(lu.factor());
        let x_true: Vec<f64> = (0..n).map(|k| 0.5 + k as f64).collect();
        let b = &dense * nalgebra::DVector::from_vec(x_true.clone());
        let mut x: Vec<f64> = b.iter().copied().collect();
        lu.solve(&mut x);
        for (a, b) in x.iter().zip(&x_true) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }
}
