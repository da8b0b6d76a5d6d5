//! Sparse generalized eigensolver and sparse Craig–Bampton against independent truths: the
//! dense nalgebra solver, the closed-form spectrum of a tensor-product FE Laplacian (exact
//! and near-repeated eigenvalues), the inertia of the dense pencil, and the dense
//! Craig–Bampton reduction of the beam model.

use faer::sparse::{SparseColMat, Triplet};
use nalgebra::DMatrix;

use tibiafmu::linalg::generalized_symmetric;
use tibiafmu::reduction::{sparse_craig_bampton, sparse_from_dense};
use tibiafmu::sparse::Ordering;
use tibiafmu::sparse::{lowest_modes, EigenOptions, ModeRequest, SparseEigenError};
use tibiafmu::sparse::{Analysis, PencilPattern};

#[path = "../../benches/scipy_reference.rs"]
mod scipy_reference;

/// 1D linear FE on nodes `x` (both ends fixed): interior stiffness and consistent mass.
fn fe_1d(x: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = x.len() - 2;
    let (mut k, mut m) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
    for e in 0..x.len() - 1 {
        let h = x[e + 1] - x[e];
        let ke = [[1.0 / h, -1.0 / h], [-1.0 / h, 1.0 / h]];
        let me = [[h / 3.0, h / 6.0], [h / 6.0, h / 3.0]];
        for a in 0..2 {
            for b in 0..2 {
                let (i, j) = (e + a, e + b);
                if (1..=n).contains(&i) && (1..=n).contains(&j) {
                    k[(i - 1, j - 1)] += ke[a][b];
                    m[(i - 1, j - 1)] += me[a][b];
                }
            }
        }
    }
    (k, m)
}

/// Nodes on [0, len], gently graded (nonuniform spacing) by `grade`.
fn nodes(n_el: usize, len: f64, grade: f64) -> Vec<f64> {
    (0..=n_el).map(|i| i as f64 / n_el as f64).map(|s| len * (s + grade * s * (1.0 - s))).collect()
}

/// Tensor-product (Q1) FE Laplacian on a box: `K = Kx⊗My⊗Mz + Mx⊗Ky⊗Mz + Mx⊗My⊗Kz`,
/// `M = Mx⊗My⊗Mz`. Its spectrum is every sum `λx + λy + λz` of the 1D spectra.
struct Box3 {
    k: SparseColMat<usize, f64>,
    m: SparseColMat<usize, f64>,
    exact: Vec<f64>,
    coords: Vec<[f64; 3]>,
}

fn box3(axes: [(&[f64], f64); 3]) -> Box3 {
    let one: Vec<(DMatrix<f64>, DMatrix<f64>)> = axes.iter().map(|(x, _)| fe_1d(x)).collect();
    let n: Vec<usize> = one.iter().map(|(k, _)| k.nrows()).collect();
    let idx = |i: usize, j: usize, l: usize| i + n[0] * (j + n[1] * l);
    let (mut kt, mut mt) = (Vec::new(), Vec::new());
    let near = |a: usize, b: usize| a.abs_diff(b) <= 1;
    for l in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                for c in 0..n[2] {
                    for b in 0..n[1] {
                        for a in 0..n[0] {
                            if !(near(i, a) && near(j, b) && near(l, c)) {
                                continue;
                            }
                            let (kx, mx) = (one[0].0[(i, a)], one[0].1[(i, a)]);
                            let (ky, my) = (one[1].0[(j, b)], one[1].1[(j, b)]);
                            let (kz, mz) = (one[2].0[(l, c)], one[2].1[(l, c)]);
                            let kv = kx * my * mz + mx * ky * mz + mx * my * kz;
                            let mv = mx * my * mz;
                            kt.push(Triplet::new(idx(i, j, l), idx(a, b, c), kv));
                            mt.push(Triplet::new(idx(i, j, l), idx(a, b, c), mv));
                        }
                    }
                }
            }
        }
    }
    let nn = n[0] * n[1] * n[2];
    let k = SparseColMat::try_new_from_triplets(nn, nn, &kt).unwrap();
    let m = SparseColMat::try_new_from_triplets(nn, nn, &mt).unwrap();
    let l1: Vec<Vec<f64>> = one.iter().map(|(k, m)| generalized_symmetric(k, m).unwrap().values).collect();
    let mut exact = Vec::with_capacity(nn);
    for a in &l1[0] {
        for b in &l1[1] {
            for c in &l1[2] {
                exact.push(a + b + c);
            }
        }
    }
    exact.sort_by(f64::total_cmp);
    let mut coords = vec![[0.0; 3]; nn];
    for l in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                coords[idx(i, j, l)] = [axes[0].0[i + 1], axes[1].0[j + 1], axes[2].0[l + 1]];
            }
        }
    }
    Box3 { k, m, exact, coords }
}

fn dense(a: &SparseColMat<usize, f64>) -> DMatrix<f64> {
    let d = a.to_dense();
    DMatrix::from_fn(d.nrows(), d.ncols(), |i, j| d[(i, j)])
}

fn max_orthonormality_error(b: &Box3, v: &faer::Mat<f64>) -> f64 {
    let g = v.transpose() * (&b.m * v);
    let mut e: f64 = 0.0;
    for i in 0..g.nrows() {
        for j in 0..g.ncols() {
            e = e.max((g[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    e
}

#[test]
fn lowest_modes_match_the_dense_generalized_solver() {
    // Irregular 6×7×5-element box (120 unknowns, graded spacing): the lowest 12 eigenvalues
    // against nalgebra's dense generalized solve. Tolerance 1e-8 relative: both solvers are
    // backward stable (~1e-13); the Lanczos residual tolerance 1e-10 bounds the eigenvalue
    // error by its square over the gap.
    let (x, y, z) = (nodes(6, 1.0, 0.3), nodes(7, 1.3, -0.2), nodes(5, 0.7, 0.1));
    let b = box3([(&x, 0.0), (&y, 0.0), (&z, 0.0)]);
    let full = generalized_symmetric(&dense(&b.k), &dense(&b.m)).unwrap();
    let modes = lowest_modes(&b.k, &b.m, ModeRequest::Count(12), &EigenOptions::default()).unwrap();
    assert_eq!(modes.len(), 12);
    for i in 0..12 {
        let e = modes.omega2[i] / full.values[i] - 1.0;
        assert!(e.abs() < 1e-8, "mode {i}: sparse {} dense {} ({e:e})", modes.omega2[i], full.values[i]);
        // and the closed-form tensor spectrum
        assert!((modes.omega2[i] / b.exact[i] - 1.0).abs() < 1e-8);
    }
    assert!(max_orthonormality_error(&b, &modes.vectors) < 1e-10);
    // each vector is the dense one up to sign where the eigenvalue is simple
    assert!(modes.report.sturm_count >= 12 && modes.report.max_relative_residual < 1e-8);
}

#[test]
fn the_overlapped_sturm_check_counts_the_same_as_the_sequential_one() {
    // The Sturm LDLᵀ started beside the Lanczos (shift from Ritz values settled to 1e-6) and
    // the one after it: each reported count must equal the dense spectrum's count below the
    // reported shift (an exact integer), the shift must lie above the wanted modes, and the
    // modes of the two paths agree to 1e-12 (same iteration, only the check's timing differs).
    let (x, y, z) = (nodes(6, 1.0, 0.3), nodes(7, 1.3, -0.2), nodes(5, 0.7, 0.1));
    let b = box3([(&x, 0.0), (&y, 0.0), (&z, 0.0)]);
    let full = generalized_symmetric(&dense(&b.k), &dense(&b.m)).unwrap().values;
    let over = lowest_modes(&b.k, &b.m, ModeRequest::Count(12), &EigenOptions { overlap_sturm: true, ..Default::default() }).unwrap();
    let seq = lowest_modes(&b.k, &b.m, ModeRequest::Count(12), &EigenOptions { overlap_sturm: false, ..Default::default() }).unwrap();
    assert!(over.report.sturm_overlapped, "a 120-unknown factor is far below the overlap limit");
    assert!(!seq.report.sturm_overlapped);
    for r in [&over.report, &seq.report] {
        let dense_count = full.iter().filter(|&&w| w < r.sturm_shift).count();
        assert_eq!(r.sturm_count, dense_count, "σ = {:e}", r.sturm_shift);
        assert!(r.sturm_shift > full[11]);
    }
    for i in 0..12 {
        assert!((over.omega2[i] / seq.omega2[i] - 1.0).abs() < 1e-12);
    }
}

#[test]
fn near_repeated_pairs_of_a_square_bar_are_all_found_once() {
    // A bar 16×4×4 elements (135 unknowns) with a square section: every transverse
    // mode is an exact pair (y ↔ z). Then the section made 1e-7 rectangular: near pairs,
    // split by ~1e-7 relative, the bone's case (two bending planes). The lowest 20 must
    // equal the closed form to 1e-8 with each pair counted twice — no duplicate vector
    // (checked by M-orthonormality to 1e-10) and no skipped mode (Sturm count and the
    // closed form).
    let x = nodes(16, 4.0, 0.0);
    for eps in [0.0, 1e-7] {
        let y = nodes(4, 1.0, 0.0);
        let z = nodes(4, 1.0 + eps, 0.0);
        let b = box3([(&x, 0.0), (&y, 0.0), (&z, 0.0)]);
        // the spectrum really has (near-)pairs in the wanted range
        let pairs = (0..19).filter(|&i| (b.exact[i + 1] / b.exact[i] - 1.0).abs() < 1e-6).count();
        assert!(pairs >= 3, "only {pairs} pairs among the lowest 20");
        let modes = lowest_modes(&b.k, &b.m, ModeRequest::Count(20), &EigenOptions::default()).unwrap();
        for i in 0..20 {
            let e = modes.omega2[i] / b.exact[i] - 1.0;
            assert!(e.abs() < 1e-8, "eps {eps}: mode {i}: {} vs exact {} ({e:e})", modes.omega2[i], b.exact[i]);
        }
        assert!(max_orthonormality_error(&b, &modes.vectors) < 1e-10);
        // the same by a cutoff between modes 20 and 21 of the closed form
        let cut = 0.5 * (b.exact[19] + b.exact[20]);
        let below = lowest_modes(&b.k, &b.m, ModeRequest::BelowOmega2(cut), &EigenOptions::default()).unwrap();
        assert_eq!(below.len(), 20, "eps {eps}");
    }
}

#[test]
fn single_vector_lanczos_never_returns_a_wrong_spectrum_on_exact_pairs() {
    // Block size 1 on exact pairs is the failure mode of a plain Lanczos: one copy per pair.
    // Whatever it does, the Sturm and orthonormality checks must leave only two outcomes: the
    // right spectrum or an error.
    let (x, y) = (nodes(30, 10.0, 0.0), nodes(3, 1.0, 0.0));
    let b = box3([(&x, 0.0), (&y, 0.0), (&y, 0.0)]);
    let opts = EigenOptions { block_size: 1, max_restarts: 3, ..Default::default() };
    match lowest_modes(&b.k, &b.m, ModeRequest::Count(12), &opts) {
        Ok(modes) => {
            for i in 0..12 {
                assert!((modes.omega2[i] / b.exact[i] - 1.0).abs() < 1e-8, "mode {i}");
            }
        }
        Err(SparseEigenError::SturmMismatch { .. } | SparseEigenError::NotConverged { .. }) => {}
        Err(e) => panic!("unexpected error {e}"),
    }
}

#[test]
fn sturm_count_equals_the_dense_spectrum_count() {
    // Negative pivots of LDLᵀ(K − σM) = eigenvalues below σ (Sylvester), at shifts in gaps of
    // the dense spectrum; exact integers.
    let (x, y, z) = (nodes(7, 1.0, 0.2), nodes(5, 0.8, 0.0), nodes(4, 0.6, -0.1));
    let b = box3([(&x, 0.0), (&y, 0.0), (&z, 0.0)]);
    let full = generalized_symmetric(&dense(&b.k), &dense(&b.m)).unwrap().values;
    let pattern = PencilPattern::new(b.k.as_ref(), b.m.as_ref()).unwrap();
    for ordering in [Ordering::Amd, Ordering::Coordinates(b.coords.clone()), Ordering::Metis] {
        let analysis = Analysis::new(&pattern, &ordering, faer::Par::Seq).unwrap();
        for j in [0usize, 1, 5, 17, 40, 60] {
            let sigma = 0.5 * (full[j] + full[j + 1]);
            let count = analysis.negative_pivots(pattern.shifted(sigma).as_ref(), sigma).unwrap();
            assert_eq!(count, j + 1, "σ between eigenvalues {j} and {}", j + 1);
        }
        assert_eq!(analysis.negative_pivots(pattern.shifted(0.5 * full[0]).as_ref(), 0.0).unwrap(), 0);
    }
}

#[test]
fn every_ordering_gives_the_same_modes() {
    // Each ordering must be a valid permutation: the same modes to 1e-10 (rounding only).
    // Fill is reported, not asserted: on a bar this small the orderings are all near optimal.
    let (x, y) = (nodes(120, 20.0, 0.0), nodes(6, 1.0, 0.0));
    let z = nodes(6, 1.1, 0.0);
    let b = box3([(&x, 0.0), (&y, 0.0), (&z, 0.0)]);
    let solve = |ordering| lowest_modes(&b.k, &b.m, ModeRequest::Count(10), &EigenOptions { ordering, ..Default::default() }).unwrap();
    let amd = solve(Ordering::Amd);
    for (name, ordering) in [("nested dissection", Ordering::Coordinates(b.coords.clone())), ("METIS", Ordering::Metis)] {
        let other = solve(ordering);
        for i in 0..10 {
            assert!((amd.omega2[i] / other.omega2[i] - 1.0).abs() < 1e-10, "{name}: mode {i}");
        }
        eprintln!("factor entries: AMD {}, {name} {}", amd.report.nnz_factor, other.report.nnz_factor);
    }
}

#[test]
fn bad_inputs_are_refused_with_a_named_reason() {
    let (x, y) = (nodes(5, 1.0, 0.0), nodes(4, 1.0, 0.0));
    let b = box3([(&x, 0.0), (&y, 0.0), (&y, 0.0)]);
    let n = b.k.nrows();
    // indefinite "stiffness": K − 100 M
    let shifted = PencilPattern::new(b.k.as_ref(), b.m.as_ref()).unwrap().shifted(b.exact[3] * 1.01);
    let e = lowest_modes(&shifted, &b.m, ModeRequest::Count(2), &EigenOptions::default()).err().unwrap();
    assert!(e.to_string().contains("not positive definite"), "{e}");
    // NaN in M
    let mut t = vec![Triplet::new(0usize, 0usize, f64::NAN)];
    t.extend((1..n).map(|i| Triplet::new(i, i, 1.0)));
    let bad = SparseColMat::try_new_from_triplets(n, n, &t).unwrap();
    let e = lowest_modes(&b.k, &bad, ModeRequest::Count(2), &EigenOptions::default()).err().unwrap();
    assert!(e.to_string().contains("`M` has a non-finite entry at (0, 0)"), "{e}");
    let e = lowest_modes(&b.k, &b.m, ModeRequest::Count(n), &EigenOptions::default()).err().unwrap();
    assert!(matches!(e, SparseEigenError::TooManyModes(..)), "{e}");
    let e = lowest_modes(&b.k, &b.m, ModeRequest::BelowOmega2(f64::NAN), &EigenOptions::default()).err().unwrap();
    assert!(e.to_string().contains("BelowOmega2"), "{e}");
    let e = sparse_craig_bampton(&b.k, &b.m, &[3, n], ModeRequest::Count(2), &EigenOptions::default()).err().unwrap();
    assert!(e.to_string().contains(&format!("boundary DOF {n} is out of range")), "{e}");
    let e = sparse_craig_bampton(&b.k, &b.m, &[3, 3], ModeRequest::Count(2), &EigenOptions::default()).err().unwrap();
    assert!(e.to_string().contains("listed twice"), "{e}");
    // mass terms: an unknown out of range, a G of the wrong shape, a NaN in G
    let term = |dofs: Vec<usize>, g: DMatrix<f64>| EigenOptions {
        mass_terms: vec![tibiafmu::sparse::LowRankMass { dofs, g }],
        ..Default::default()
    };
    for opts in [
        term(vec![0, n], DMatrix::zeros(1, 2)),
        term(vec![0, 1], DMatrix::zeros(1, 3)),
        term(vec![0, 1], DMatrix::from_element(1, 2, f64::NAN)),
    ] {
        let e = lowest_modes(&b.k, &b.m, ModeRequest::Count(2), &opts).err().unwrap();
        assert!(e.to_string().contains("mass term"), "{e}");
        let e = sparse_craig_bampton(&b.k, &b.m, &[3], ModeRequest::Count(2), &opts).err().unwrap();
        assert!(e.to_string().contains("mass term"), "{e}");
    }
}

#[test]
fn sparse_craig_bampton_equals_the_dense_reduction_of_the_beam_model() {
    // The beam tibia (252 DOFs) tied to knee and ankle ports: the sparse reduction of the
    // same port-condensed matrices, orthonormalised, must give the dense reduction's ω*² to
    // 1e-8 relative (both are exact projections onto the same subspace; the difference is
    // solver round-off), and the same fixed-interface frequencies.
    use tibiafmu::beam::{BeamModel, ModelOptions};
    use tibiafmu::reduction::attach;
    use tibiafmu::reduction::{craig_bampton, ModeSelection, RIGID_MODES};
    use tibiafmu::subject::joint_ports;
    let s = tibiafmu::subject::default_subject();
    let model = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let v = s.materials.values();
    let ports = joint_ports(&s);
    let dense_cb = craig_bampton(&model, &v, &ports, ModeSelection::Count(10), false).unwrap();
    let cond = attach(&model, &ports).unwrap();
    let kw = cond.t.transpose() * model.stiffness(&v) * &cond.t;
    let mw = cond.t.transpose() * model.mass(&v) * &cond.t;
    let boundary: Vec<usize> = (0..cond.n_boundary).collect();
    let cb =
        sparse_craig_bampton(&sparse_from_dense(&kw), &sparse_from_dense(&mw), &boundary, ModeRequest::Count(10), &EigenOptions::default())
            .unwrap();
    assert_eq!(cb.n_reduced(), 22);
    for (a, b) in cb.fixed_interface.hz().iter().zip(&dense_cb.fixed_interface_hz) {
        assert!((a / b - 1.0).abs() < 1e-8, "fixed-interface {a} vs {b} Hz");
    }
    let ortho = cb.orthonormalise(RIGID_MODES).unwrap();
    assert_eq!(ortho.omega2.len(), dense_cb.omega2.len());
    for (i, (a, b)) in ortho.omega2.iter().zip(&dense_cb.omega2).enumerate() {
        if i < RIGID_MODES {
            assert!(*a == 0.0 && *b == 0.0);
        } else {
            assert!((a / b - 1.0).abs() < 1e-8, "mode {i}: sparse {a} dense {b}");
        }
    }
    // constraint modes are identity on the boundary rows and the shapes are M-orthonormal
    let phi = cb.orthonormal_shapes(&ortho);
    let msp = sparse_from_dense(&mw);
    let g = phi.transpose() * (&msp * &phi);
    for i in 0..g.nrows() {
        for j in 0..g.ncols() {
            let expect = if i == j { 1.0 } else { 0.0 };
            assert!((g[(i, j)] - expect).abs() < 1e-8, "ΦᵀMΦ[{i},{j}] = {}", g[(i, j)]);
        }
    }
    for (c, &bd) in boundary.iter().enumerate() {
        assert_eq!(cb.constraint_modes[(bd, c)], 1.0);
    }
}

#[test]
fn split_off_mass_terms_give_the_same_counts_and_modes() {
    // M' = M + GᵀG with G (rank 6) over a cluster of unknowns, as a marrow slab adds to a
    // solid's mass. The bordered Sturm check (K − σM₀ bordered by G, see `sturm`) must count
    // exactly the dense spectrum's eigenvalues below each shift (integers), and the modes
    // with the term split off must equal those without to 1e-10 (only the check differs).
    let (x, y, z) = (nodes(6, 1.0, 0.2), nodes(5, 0.8, 0.0), nodes(4, 0.6, -0.1));
    let b = box3([(&x, 0.0), (&y, 0.0), (&z, 0.0)]);
    let n = b.k.nrows();
    let dofs: Vec<usize> = (0..n).filter(|i| i % 3 == 1).take(16).collect();
    let g = DMatrix::from_fn(6, dofs.len(), |r, c| 0.02 * (((r * 5 + c * 3) % 11) as f64 - 4.0));
    let mut m = dense(&b.m);
    let gtg = g.transpose() * &g;
    for (a, &da) in dofs.iter().enumerate() {
        for (c, &dc) in dofs.iter().enumerate() {
            m[(da, dc)] += gtg[(a, c)];
        }
    }
    let m_sparse = sparse_from_dense(&m);
    let terms = vec![tibiafmu::sparse::LowRankMass { dofs, g }];
    let full = generalized_symmetric(&dense(&b.k), &m).unwrap().values;
    // the term matters (else a wrong border would pass unseen)
    let base = generalized_symmetric(&dense(&b.k), &dense(&b.m)).unwrap().values;
    let moved = (0..20).map(|i| (base[i] / full[i] - 1.0).abs()).fold(0.0, f64::max);
    assert!(moved > 0.05, "the mass term moves the spectrum by {moved}");
    let pencil = PencilPattern::new(b.k.as_ref(), m_sparse.as_ref()).unwrap();
    for ordering in [Ordering::Amd, Ordering::Coordinates(b.coords.clone()), Ordering::Metis] {
        let sturm = tibiafmu::sparse::Sturm::new(&pencil, &terms, &ordering, faer::Par::Seq).unwrap();
        assert!(matches!(sturm, tibiafmu::sparse::Sturm::Bordered(..)));
        for j in [0usize, 1, 5, 17, 40, 57] {
            let sigma = 0.5 * (full[j] + full[j + 1]);
            assert_eq!(sturm.count(&pencil, sigma, faer::Par::Seq).unwrap(), j + 1, "σ between eigenvalues {j} and {}", j + 1);
        }
    }
    let plain = lowest_modes(&b.k, &m_sparse, ModeRequest::Count(12), &EigenOptions::default()).unwrap();
    let split = lowest_modes(&b.k, &m_sparse, ModeRequest::Count(12), &EigenOptions { mass_terms: terms, ..Default::default() }).unwrap();
    for i in 0..12 {
        assert!((plain.omega2[i] / split.omega2[i] - 1.0).abs() < 1e-10, "mode {i}");
        assert!((split.omega2[i] / full[i] - 1.0).abs() < 1e-8, "mode {i} vs dense");
    }
    assert_eq!(split.report.sturm_count, full.iter().filter(|&&w| w < split.report.sturm_shift).count());
}

#[test]
fn the_17k_dof_tibia_matches_scipy_eigsh() {
    // The independent reference: the fixed-interface block of the default subject's lofted
    // solid twin at seed 002's size (17 553 unknowns; marrow slabs split off for the Sturm
    // check, as the solid reduction does), lowest 10 modes, against scipy's shift-invert
    // ARPACK `eigsh(K, 10, M, sigma=0)` on the same matrices. Both converge to ~1e-12; 1e-8
    // is the bound of the dense comparisons above.
    let o = tibiafmu::solid::LoftOptions { sectors: 20, cortex_layers: 2, interior_layers: 2, axial_divisions: 2 };
    let (k, m, _, terms) = scipy_reference::tibia_fixed_interface(&o);
    assert_eq!(k.nrows(), 17553);
    let ours = lowest_modes(&k, &m, ModeRequest::Count(10), &EigenOptions { mass_terms: terms, ..Default::default() }).unwrap();
    let dir = tempfile::tempdir().unwrap();
    scipy_reference::export(dir.path(), &k, &m);
    let (_, theirs) = scipy_reference::scipy(dir.path(), 10, "default");
    assert_eq!(theirs.len(), 10);
    for i in 0..10 {
        let e = (ours.omega2[i] / theirs[i] - 1.0).abs();
        assert!(e < 1e-8, "mode {i}: faer {} scipy {} ({e:e})", ours.omega2[i], theirs[i]);
    }
}
