//! The sparse Cholesky factor of bearing-linalg on bearing Laplacians: the predicted size
//! of the factor that the memory budget relies on, against the factor itself.

use bearing_linalg::cholesky::{predicted_factor_entries, SparseCholesky};

#[test]
fn predicted_factor_size_of_block_laplacians_is_close() {
    // blocks of d unknowns: the prediction (from the scalar pattern) is an upper bound,
    // within a quarter of the factor
    for g in [
        bearing_core::generators::lattice_2d(60, 50, 10.0).unwrap(),
        bearing_core::generators::lattice_3d(12, 10, 8, 1.0).unwrap(),
    ] {
        let f = g.formation().unwrap();
        let bff = bearing_core::paper::laplacian::bearing_laplacian_ff(&f);
        let predicted =
            predicted_factor_entries(bff.nrows, &bff.indptr, &bff.indices, g.dim).unwrap();
        let actual = SparseCholesky::new(&bff.to_csr(), g.dim)
            .unwrap()
            .factor_entries();
        let ratio = predicted as f64 / actual as f64;
        assert!((1.0..1.25).contains(&ratio), "{predicted} vs {actual}");
    }
}
