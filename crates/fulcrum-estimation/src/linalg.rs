//! Small fixed-size Cholesky factorisation and solves: nalgebra's generic ones dominated the EKF
//! step in a profile (its adjoint triangular solve alone took a quarter of the time).

// Triangular index arithmetic reads like the textbook algorithms; iterator chains would hide it.
#![allow(clippy::needless_range_loop)]

use nalgebra::SMatrix;

/// A lower Cholesky factor `L` (`S = L Lᵀ`) with the reciprocals of its diagonal, so the solves
/// multiply instead of divide (the divisions were a third of the EKF step). Stored as columns
/// (`l[j][i]` = `L[i, j]`), the layout of nalgebra's static matrices, so that loops over plain
/// arrays with constant bounds compile without bounds checks.
pub(crate) struct CholeskyLower<const N: usize> {
    l: [[f64; N]; N],
    inv_diag: [f64; N],
}

impl<const N: usize> CholeskyLower<N> {
    /// `L` as a matrix.
    #[cfg(test)]
    pub(crate) fn matrix(&self) -> SMatrix<f64, N, N> {
        SMatrix::from_data(nalgebra::ArrayStorage(self.l))
    }
}

/// The lower Cholesky factor of a symmetric positive-definite matrix, reading only its lower
/// triangle; `None` if it is not positive definite (or holds NaN).
pub(crate) fn cholesky_lower<const N: usize>(s: &SMatrix<f64, N, N>) -> Option<CholeskyLower<N>> {
    let s = &s.data.0;
    let mut l = [[0.0; N]; N];
    let mut inv_diag = [0.0; N];
    for j in 0..N {
        let mut d = s[j][j];
        for k in 0..j {
            d -= l[k][j] * l[k][j];
        }
        if !(d > 0.0) {
            return None;
        }
        let ljj = d.sqrt();
        let inv = 1.0 / ljj;
        l[j][j] = ljj;
        inv_diag[j] = inv;
        for i in (j + 1)..N {
            let mut v = s[j][i];
            for k in 0..j {
                v -= l[k][i] * l[k][j];
            }
            l[j][i] = v * inv;
        }
    }
    Some(CholeskyLower { l, inv_diag })
}

/// Solves `L Y = B`.
pub(crate) fn solve_lower<const N: usize, const M: usize>(
    c: &CholeskyLower<N>,
    b: &SMatrix<f64, N, M>,
) -> SMatrix<f64, N, M> {
    let mut y = b.data.0;
    for col in y.iter_mut() {
        for i in 0..N {
            let mut v = col[i];
            for k in 0..i {
                v -= c.l[k][i] * col[k];
            }
            col[i] = v * c.inv_diag[i];
        }
    }
    SMatrix::from_data(nalgebra::ArrayStorage(y))
}

/// Solves `Lᵀ X = Y`.
pub(crate) fn solve_lower_transposed<const N: usize, const M: usize>(
    c: &CholeskyLower<N>,
    y: &SMatrix<f64, N, M>,
) -> SMatrix<f64, N, M> {
    let mut x = y.data.0;
    for col in x.iter_mut() {
        for i in (0..N).rev() {
            let mut v = col[i];
            for k in (i + 1)..N {
                v -= c.l[i][k] * col[k];
            }
            col[i] = v * c.inv_diag[i];
        }
    }
    SMatrix::from_data(nalgebra::ArrayStorage(x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix5, SMatrix};
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn solves_random_spd_systems(a in proptest::array::uniform25(-1.0f64..1.0),
                                     b in proptest::array::uniform30(-1.0f64..1.0)) {
            let a = Matrix5::from_row_slice(&a);
            // A Aᵀ + I/10 is symmetric positive definite with condition number ≤ ~250.
            let s = a * a.transpose() + Matrix5::identity() * 0.1;
            let b = SMatrix::<f64, 5, 6>::from_row_slice(&b);
            let l = cholesky_lower(&s).expect("SPD");
            prop_assert!((l.matrix() * l.matrix().transpose() - s).amax() < 1e-12);
            let x = solve_lower_transposed(&l, &solve_lower(&l, &b));
            prop_assert!((s * x - b).amax() < 1e-10);
        }
    }

    #[test]
    fn refuses_indefinite_and_nan() {
        assert!(cholesky_lower(&Matrix5::from_diagonal_element(-1.0)).is_none());
        assert!(cholesky_lower(&Matrix5::from_diagonal_element(f64::NAN)).is_none());
    }
}
