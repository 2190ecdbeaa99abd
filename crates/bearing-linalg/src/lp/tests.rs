//! Tests of `lp`: against closed forms, independent computations and laws.

use super::*;

fn optimal(outcome: LpOutcome) -> LpSolution {
    match outcome {
        LpOutcome::Optimal(s) => s,
        other => panic!("expected an optimum, got {other:?}"),
    }
}

#[test]
fn textbook_maximum_and_its_duals() {
    // max 3x + 5y, x <= 4, 2y <= 12, 3x + 2y <= 18: optimum 36 at (2, 6) with duals
    // (0, 3/2, 1) (Hillier and Lieberman's Wyndor problem).
    let a = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 2.0, 3.0, 2.0]);
    let b = [4.0, 12.0, 18.0];
    let s = optimal(maximise_inequality(&[3.0, 5.0], &a, &b, &LpOptions::default()).unwrap());
    assert!((s.objective - 36.0).abs() < 1e-12);
    assert!((s.x[0] - 2.0).abs() < 1e-12 && (s.x[1] - 6.0).abs() < 1e-12);
    for (y, want) in s.duals.iter().zip([0.0, 1.5, 1.0]) {
        assert!((y - want).abs() < 1e-12, "{:?}", s.duals);
    }
}

#[test]
fn phase_one_with_greater_or_equal_rows() {
    // min x + y, x + 2y >= 4, 3x + y >= 6: the vertex where both bind, (8/5, 6/5), 14/5.
    let a = DMatrix::from_row_slice(2, 4, &[1.0, 2.0, -1.0, 0.0, 3.0, 1.0, 0.0, -1.0]);
    let s = optimal(
        minimise(
            &[1.0, 1.0, 0.0, 0.0],
            &a,
            &[4.0, 6.0],
            &[0.0; 4],
            &[f64::INFINITY; 4],
            &LpOptions::default(),
        )
        .unwrap(),
    );
    assert!((s.objective - 2.8).abs() < 1e-12);
    assert!((s.x[0] - 1.6).abs() < 1e-12 && (s.x[1] - 1.2).abs() < 1e-12);
    // Strong duality: b . pi equals the optimum (no finite upper bounds here).
    assert!((4.0 * s.duals[0] + 6.0 * s.duals[1] - 2.8).abs() < 1e-12);
}

#[test]
fn upper_bounds_without_extra_rows() {
    // min -x - 2y, x + y + s = 3, 0 <= x <= 2, 0 <= y <= 1.5: y at its bound 1.5, x = 1.5.
    let a = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
    let upper = [2.0, 1.5, f64::INFINITY];
    let s = optimal(
        minimise(
            &[-1.0, -2.0, 0.0],
            &a,
            &[3.0],
            &[0.0; 3],
            &upper,
            &LpOptions::default(),
        )
        .unwrap(),
    );
    assert!((s.objective + 4.5).abs() < 1e-12, "{s:?}");
    assert!((s.x[0] - 1.5).abs() < 1e-12 && (s.x[1] - 1.5).abs() < 1e-12);
    // Dual optimum with bounds: b pi - sum_j u_j max(0, a_j pi - c_j) = objective.
    let pi = s.duals[0];
    let dual = 3.0 * pi
        - upper[..2]
            .iter()
            .zip([-1.0, -2.0])
            .map(|(u, c)| u * (pi - c).max(0.0))
            .sum::<f64>();
    assert!((dual + 4.5).abs() < 1e-12);
}

#[test]
fn infeasible_and_unbounded() {
    // x + y <= 1 and -x - y <= -2 (x + y >= 2) cannot both hold.
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, -1.0, -1.0]);
    let out = maximise_inequality(&[1.0, 0.0], &a, &[1.0, -2.0], &LpOptions::default());
    assert_eq!(out.unwrap(), LpOutcome::Infeasible);
    // max x with x - y <= 1: x = 1 + y grows without bound.
    let a = DMatrix::from_row_slice(1, 2, &[1.0, -1.0]);
    let out = maximise_inequality(&[1.0, 0.0], &a, &[1.0], &LpOptions::default());
    assert_eq!(out.unwrap(), LpOutcome::Unbounded);
}

/// Chvatal's example (Linear Programming, 1983, p. 31): from the slack basis, Dantzig's
/// rule with lowest-index tie-breaking returns to the starting basis after six degenerate
/// pivots. The optimum is 1 at x = (1, 0, 1, 0).
fn chvatal() -> (Vec<f64>, DMatrix<f64>, Vec<f64>) {
    let a = DMatrix::from_row_slice(
        3,
        4,
        &[
            0.5, -5.5, -2.5, 9.0, //
            0.5, -1.5, -0.5, 1.0, //
            1.0, 0.0, 0.0, 0.0,
        ],
    );
    (vec![10.0, -57.0, -9.0, -24.0], a, vec![0.0, 0.0, 1.0])
}

#[test]
fn dantzig_cycles_on_a_degenerate_program_and_bland_does_not() {
    let (c, a, b) = chvatal();
    let dantzig = LpOptions {
        rule: PivotRule::Dantzig,
        max_iterations: Some(1000),
    };
    let err = maximise_inequality(&c, &a, &b, &dantzig).unwrap_err();
    assert!(
        err.to_string()
            .contains("no optimum after 1000 pivots (the iteration bound")
            && err.to_string().contains("best reduced cost"),
        "{err}"
    );
    for rule in [PivotRule::Bland, PivotRule::DantzigThenBland] {
        let options = LpOptions {
            rule,
            max_iterations: Some(1000),
        };
        let s = optimal(maximise_inequality(&c, &a, &b, &options).unwrap());
        assert!((s.objective - 1.0).abs() < 1e-12, "{rule:?}: {s:?}");
        let want = [1.0, 0.0, 1.0, 0.0];
        assert!(s.x.iter().zip(want).all(|(x, w)| (x - w).abs() < 1e-12));
    }
}

#[test]
fn free_and_reflected_variables() {
    // min x - y with x free, y <= 3 (no lower bound), x - y = 1 and x + y = 5 ... the
    // rows fix x = 3, y = 2; and min -x with x free, -x <= y, y <= 3 reflected:
    // x + z = 1 with z in [-2, inf) gives x <= 3, so the optimum is x = 3, z = -2.
    let a = DMatrix::from_row_slice(2, 2, &[1.0, -1.0, 1.0, 1.0]);
    let s = optimal(
        minimise(
            &[1.0, -1.0],
            &a,
            &[1.0, 5.0],
            &[f64::NEG_INFINITY; 2],
            &[f64::INFINITY, 3.0],
            &LpOptions::default(),
        )
        .unwrap(),
    );
    assert!(
        (s.x[0] - 3.0).abs() < 1e-12 && (s.x[1] - 2.0).abs() < 1e-12,
        "{s:?}"
    );
    assert!((s.objective - 1.0).abs() < 1e-12);
    // Basic variables have zero reduced cost: pi solves A^T pi = cost.
    assert!((s.duals[0] + s.duals[1] - 1.0).abs() < 1e-12);
    assert!((-s.duals[0] + s.duals[1] + 1.0).abs() < 1e-12);
    let a = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    let s = optimal(
        minimise(
            &[-1.0, 0.0],
            &a,
            &[1.0],
            &[f64::NEG_INFINITY, -2.0],
            &[f64::INFINITY; 2],
            &LpOptions::default(),
        )
        .unwrap(),
    );
    assert!(
        (s.x[0] - 3.0).abs() < 1e-12 && (s.x[1] + 2.0).abs() < 1e-12,
        "{s:?}"
    );
    // A free variable with nothing to stop it: unbounded.
    let out = minimise(
        &[-1.0, 0.0],
        &a,
        &[1.0],
        &[f64::NEG_INFINITY; 2],
        &[f64::INFINITY; 2],
        &LpOptions::default(),
    );
    assert_eq!(out.unwrap(), LpOutcome::Unbounded);
}

#[test]
fn refuses_malformed_programs() {
    let a = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    let options = LpOptions::default();
    let (zero, inf) = ([0.0; 2], [f64::INFINITY; 2]);
    let err = minimise(&[1.0], &a, &[1.0], &zero, &inf, &options).unwrap_err();
    assert!(err.to_string().starts_with("cost"), "{err}");
    let err = minimise(&[1.0, 1.0], &a, &[1.0], &[0.0, 2.0], &[1.0, 1.0], &options).unwrap_err();
    assert!(err.to_string().starts_with("bounds[1]"), "{err}");
    let err = minimise(&[1.0, 1.0], &a, &[f64::NAN], &zero, &inf, &options).unwrap_err();
    assert!(err.to_string().starts_with("b[0]"), "{err}");
}
