//! Unit tests: the assembly against dense normal equations, the column groups of the ordering.

use super::*;
use proptest::prelude::*;

/// Rows from `(columns, values)` lists (columns ascending and distinct).
fn rows_of(list: &[(Vec<u32>, Vec<f64>)]) -> Rows {
    let mut r = Rows {
        ptr: vec![0],
        ..Default::default()
    };
    for (c, v) in list {
        r.cols.extend(c);
        r.vals.extend(v);
        r.ptr.push(r.cols.len());
    }
    r
}

/// Dense `A^T A + l2 I` over the component's local unknowns, and its structural pattern
/// (entries that some row couples, plus the diagonal).
fn dense(rows: &Rows, comp: &Component, local_of: &[u32], l2: f64) -> (Vec<f64>, Vec<bool>) {
    let n = comp.unknowns.len();
    let mut d = vec![0.0; n * n];
    let mut pat = vec![false; n * n];
    for i in 0..n {
        d[i * n + i] = l2;
        pat[i * n + i] = true;
    }
    for &k in &comp.rows {
        let (c, v) = rows.row(k as usize);
        for (&ci, &vi) in c.iter().zip(v) {
            for (&cj, &vj) in c.iter().zip(v) {
                let (i, j) = (
                    local_of[ci as usize] as usize,
                    local_of[cj as usize] as usize,
                );
                d[i * n + j] += vi * vj;
                pat[i * n + j] = true;
            }
        }
    }
    (d, pat)
}

/// Assembles every component of `rows` and checks it against the dense normal equations:
/// `fwd`/`inv` are inverse permutations, each column holds exactly the structural upper
/// entries of `P N P^T` in ascending row order with the diagonal last, values agree to
/// rounding (the sums are the same terms in another order), and `full()` is `P N P^T`.
fn check(rows: &Rows, n: usize, l2: f64) {
    let comps = components(rows, n);
    let mut local_of = vec![0u32; n];
    for c in &comps {
        for (i, &u) in c.unknowns.iter().enumerate() {
            local_of[u as usize] = i as u32;
        }
    }
    for comp in &comps {
        let (mat, _) = assemble(rows, comp, &local_of, l2);
        let m = comp.unknowns.len();
        let (d, pat) = dense(rows, comp, &local_of, l2);
        assert_eq!(mat.n, m);
        for k in 0..m {
            assert_eq!(
                mat.inv[mat.fwd[k]], k,
                "fwd and inv are inverse permutations"
            );
        }
        let scale = d.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
        for j in 0..m {
            let r = &mat.row_idx[mat.col_ptr[j]..mat.col_ptr[j + 1]];
            let v = &mat.vals[mat.col_ptr[j]..mat.col_ptr[j + 1]];
            assert!(r.windows(2).all(|w| w[0] < w[1]), "rows ascending");
            assert_eq!(r.last(), Some(&j), "diagonal last");
            let want: Vec<usize> = (0..=j)
                .filter(|&i| pat[mat.fwd[i] * m + mat.fwd[j]])
                .collect();
            assert_eq!(r, want.as_slice(), "column {j} pattern");
            for (&i, &x) in r.iter().zip(v) {
                let e = d[mat.fwd[i] * m + mat.fwd[j]];
                assert!((x - e).abs() <= 1e-12 * scale, "({i}, {j}): {x} vs {e}");
            }
        }
        let (fp, fr, fv) = mat.full();
        let mut full = vec![0.0; m * m];
        for j in 0..m {
            assert!(fr[fp[j]..fp[j + 1]].windows(2).all(|w| w[0] < w[1]));
            for p in fp[j]..fp[j + 1] {
                full[fr[p] * m + j] = fv[p];
            }
        }
        for i in 0..m {
            for j in 0..m {
                let e = d[mat.fwd[i] * m + mat.fwd[j]];
                assert!((full[i * m + j] - e).abs() <= 1e-12 * scale);
            }
        }
    }
}

/// A chain of 2 x 2 bilinear-like rows over unknown pairs, repeated rows (merged into
/// blocks) and pairs of unknowns that always appear together (merged for COLAMD).
#[test]
fn assembly_matches_dense_normal_equations() {
    let mut list = Vec::new();
    for s in 0..6u32 {
        let c = vec![2 * s, 2 * s + 1, 2 * s + 2, 2 * s + 3];
        for t in [0.25, 0.5, 0.75] {
            list.push((c.clone(), vec![0.5 * t, 0.5 * (1.0 - t), -0.5 * t, -0.5]));
        }
    }
    // A second component: a single unknown tied to nothing but itself.
    list.push((vec![20], vec![1.0]));
    check(&rows_of(&list), 21, 0.01);
}

/// Unknowns 0 and 1 appear in exactly the same rows: they are placed next to each other.
#[test]
fn indistinguishable_unknowns_are_consecutive() {
    let list = vec![
        (vec![0, 1, 2], vec![0.3, 0.7, -1.0]),
        (vec![2, 3], vec![1.0, -1.0]),
        (vec![0, 1, 4], vec![0.6, 0.4, -1.0]),
        (vec![3, 4], vec![0.5, -0.5]),
    ];
    let rows = rows_of(&list);
    let comps = components(&rows, 5);
    assert_eq!(comps.len(), 1);
    let local_of: Vec<u32> = (0..5).collect();
    let (mat, _) = assemble(&rows, &comps[0], &local_of, 0.1);
    assert_eq!(mat.inv[0].abs_diff(mat.inv[1]), 1, "fwd = {:?}", mat.fwd);
    check(&rows, 5, 0.1);
}

proptest! {
    /// Random sparse rows (1 to 8 distinct columns out of 30, random weights): assembly
    /// agrees with the dense normal equations for every component.
    #[test]
    fn assembly_matches_dense_on_random_rows(
        raw in proptest::collection::vec(
            (proptest::collection::btree_set(0u32..30, 1..8), -1.0f64..1.0), 1..40),
        l2 in 1e-4f64..1.0,
    ) {
        let list: Vec<(Vec<u32>, Vec<f64>)> = raw
            .iter()
            .map(|(set, w)| {
                let c: Vec<u32> = set.iter().copied().collect();
                let v = (0..c.len()).map(|i| w + 0.1 * i as f64 + 0.05).collect();
                (c, v)
            })
            .collect();
        check(&rows_of(&list), 30, l2);
    }
}

/// One [`Symbolic`] reused over matrices of one pattern (a 1-D Laplacian plus a varying
/// diagonal, as a Gauss-Newton loop refactorizes): each solve has a residual at rounding level
/// against the matrix it was given, gives the same bits as a fresh [`cholesky`] of that matrix,
/// and the same bits on any thread; a too-small budget is refused before numeric work, and a
/// matrix that is not positive definite fails with its reason.
#[test]
fn symbolic_reuse_solves_each_matrix() {
    let n = 40;
    let upper = |shift: f64| {
        let (mut ptr, mut rows, mut vals) = (vec![0usize], Vec::new(), Vec::new());
        for j in 0..n {
            if j > 0 {
                rows.push(j - 1);
                vals.push(-1.0);
            }
            rows.push(j);
            vals.push(2.0 + shift * (1.0 + (j % 7) as f64));
            ptr.push(rows.len());
        }
        (ptr, rows, vals)
    };
    let (p0, r0, _) = upper(0.5);
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, &p0, None, &r0);
    let sym = Symbolic::new(pattern, Ordering::Amd, 1, 1 << 20).unwrap();
    assert!(sym.factor_bytes() > 0);
    let rhs = Mat::<f64>::from_fn(n, 1, |i, _| (i as f64 * 0.37).sin());
    for shift in [0.5, 0.01, 3.0] {
        let (p, r, v) = upper(shift);
        let a = SparseColMatRef::new(SymbolicSparseColMatRef::new_checked(n, n, &p, None, &r), &v);
        let x = sym.solve(a, &rhs).unwrap().x;
        for i in 0..n {
            let diag = 2.0 + shift * (1.0 + (i % 7) as f64);
            let mut ax = diag * x[(i, 0)];
            if i > 0 {
                ax -= x[(i - 1, 0)];
            }
            if i + 1 < n {
                ax -= x[(i + 1, 0)];
            }
            assert!((ax - rhs[(i, 0)]).abs() < 1e-12, "shift {shift}, row {i}");
        }
        let fresh = cholesky(a, &rhs, Ordering::Amd, 1 << 20).unwrap().x;
        let other = std::thread::scope(|s| s.spawn(|| sym.solve(a, &rhs).unwrap().x).join());
        for i in 0..n {
            assert_eq!(x[(i, 0)].to_bits(), fresh[(i, 0)].to_bits());
            assert_eq!(
                x[(i, 0)].to_bits(),
                other.as_ref().unwrap()[(i, 0)].to_bits()
            );
        }
    }
    let refused = Symbolic::new(pattern, Ordering::Amd, 1, 16).unwrap_err();
    assert_eq!(refused.reason, Fallback::OverBudget);
    assert_eq!(refused.numeric_seconds, 0.0);
    // A matrix of the pattern that is not positive definite: the factorization says so.
    let (p, r, v) = upper(-5.0);
    let a = SparseColMatRef::new(SymbolicSparseColMatRef::new_checked(n, n, &p, None, &r), &v);
    let failed = sym.solve(a, &rhs).unwrap_err();
    assert_eq!(failed.reason, Fallback::Factorization);
    assert!(
        failed.to_string().starts_with("numeric factorization"),
        "{failed}"
    );
}
