//! Solid (tetrahedral) tibia: element against closed forms, the lofting mesher, the spiders,
//! the subspace eigensolver against the dense one, and the solid/beam twin.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use tibiafmu::beam::BeamModel;
use tibiafmu::solid::TransverselyIsotropic;
use tibiafmu::solid::{averaging_map, face_weights, Coupling, Spider, Tied};
use tibiafmu::solid::{family_of, lowest_modes};
use tibiafmu::solid::{loft, prism_to_tets, write_gmsh22, LoftOptions};
use tibiafmu::solid::{read_gmsh, TetMesh};
use tibiafmu::solid::{rigid_body_modes, spmv, to_dense, SolidMaterial, SolidModel};
use tibiafmu::subject::Port;

/// A box [0,a]×[0,l]×[0,b] of nx×ny×nz hexahedra, each split into 2 prisms → 6 tets by the
/// mesher's own rule; node sets "bottom" (y = 0) and "top" (y = l).
fn bar(a: f64, l: f64, b: f64, nx: usize, ny: usize, nz: usize) -> TetMesh {
    let id = |i: usize, j: usize, k: usize| (j * (nz + 1) + k) * (nx + 1) + i;
    let mut nodes = vec![[0.0; 3]; (nx + 1) * (ny + 1) * (nz + 1)];
    for j in 0..=ny {
        for k in 0..=nz {
            for i in 0..=nx {
                nodes[id(i, j, k)] = [a * i as f64 / nx as f64, l * j as f64 / ny as f64, b * k as f64 / nz as f64];
            }
        }
    }
    let mut tets = Vec::new();
    for j in 0..ny {
        for k in 0..nz {
            for i in 0..nx {
                let q = [id(i, j, k), id(i + 1, j, k), id(i + 1, j, k + 1), id(i, j, k + 1)];
                let up = |v: usize| v + (nx + 1) * (nz + 1);
                for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                    tets.extend(prism_to_tets([tri[0], tri[1], tri[2], up(tri[0]), up(tri[1]), up(tri[2])]));
                }
            }
        }
    }
    let set = |j: usize| (0..=nz).flat_map(|k| (0..=nx).map(move |i| (i, k))).map(|(i, k)| id(i, j, k)).collect::<Vec<_>>();
    let mut m = TetMesh {
        nodes,
        tet_set: vec![0; tets.len()],
        tets,
        element_sets: vec!["cortical".into()],
        node_sets: vec![("bottom".into(), set(0)), ("top".into(), set(ny))],
    };
    m.validate_and_orient().unwrap();
    m
}

fn model(mesh: TetMesh, mat: TransverselyIsotropic, axis: [f64; 3]) -> SolidModel {
    let n = mesh.tets.len();
    SolidModel::assemble(mesh, vec![axis; n], vec![SolidMaterial { elastic: mat, density: 2000.0 }], vec![], 0.0).unwrap()
}

/// Solves K u = f with the listed DOFs held at zero (dense, small meshes).
fn solve_dense(k: &DMatrix<f64>, fixed: &[usize], f: &[f64]) -> Vec<f64> {
    let n = k.nrows();
    let free: Vec<usize> = (0..n).filter(|i| !fixed.contains(i)).collect();
    let kff = DMatrix::from_fn(free.len(), free.len(), |i, j| k[(free[i], free[j])]);
    let ff = DVector::from_iterator(free.len(), free.iter().map(|&i| f[i]));
    let x = kff.cholesky().expect("restrained").solve(&ff);
    let mut u = vec![0.0; n];
    for (a, &i) in free.iter().enumerate() {
        u[i] = x[a];
    }
    u
}

#[test]
fn patch_test_reproduces_any_linear_field() {
    // A 2×2×2 box (one interior node): prescribe u = A x + b on the boundary, solve for the
    // interior. Linear tets contain linear fields, so the interior node and every element
    // strain must be exact (1e-10 relative: round-off of a 81-DOF solve).
    let mesh = bar(1.0, 1.0, 1.0, 2, 2, 2);
    let m = model(mesh, TransverselyIsotropic::seed002(), [0.3, 0.5, 0.8]);
    let a = Matrix3::new(1e-3, 2e-4, -3e-4, -1e-4, 5e-4, 2e-4, 3e-4, -2e-4, -8e-4);
    let b = Vector3::new(1e-3, -2e-3, 5e-4);
    let exact: Vec<f64> = m.mesh.nodes.iter().flat_map(|p| (a * Vector3::from(*p) + b).iter().copied().collect::<Vec<_>>()).collect();
    let interior: Vec<usize> = (0..m.mesh.nodes.len()).filter(|&i| m.mesh.nodes[i].iter().all(|&c| c > 0.1 && c < 0.9)).collect();
    assert_eq!(interior.len(), 1);
    let k = to_dense(&m.k);
    let fixed: Vec<usize> = (0..m.ndof()).filter(|d| !interior.contains(&(d / 3))).collect();
    // f_free = −K_fb u_b
    let ub: Vec<f64> = (0..m.ndof()).map(|d| if fixed.contains(&d) { exact[d] } else { 0.0 }).collect();
    let f: Vec<f64> = (k.clone() * DVector::from_vec(ub.clone())).iter().map(|v| -v).collect();
    let du = solve_dense(&k, &fixed, &f);
    let u: Vec<f64> = ub.iter().zip(&du).map(|(a, b)| a + b).collect();
    for d in 0..m.ndof() {
        assert!((u[d] - exact[d]).abs() < 1e-10 * 2e-3, "dof {d}: {} vs {}", u[d], exact[d]);
    }
    let eps = (a + a.transpose()) * 0.5;
    let voigt = [eps[(0, 0)], eps[(1, 1)], eps[(2, 2)], 2.0 * eps[(1, 2)], 2.0 * eps[(2, 0)], 2.0 * eps[(0, 1)]];
    for e in 0..m.mesh.tets.len() {
        let s = m.element_strain(e, &u);
        for c in 0..6 {
            assert!((s[c] - voigt[c]).abs() < 1e-12, "tet {e} component {c}");
        }
    }
    // rigid-body modes carry no energy: |K R| ≤ 1e-12 |K| |R|
    let r = rigid_body_modes(&m.mesh.nodes);
    assert!((&k * &r).norm() < 1e-12 * k.norm() * r.norm());
}

/// Axial bar, uniform traction on the top face through an averaging spider, the bottom face
/// on rollers (y fixed, one point pinned, one line guided) so Poisson contraction is free.
/// Returns (port axial displacement, lateral strains εxx, εzz) under force F along y.
fn bar_under_axial_load(mat: TransverselyIsotropic, axis: [f64; 3], coupling: Coupling, f: f64) -> (f64, f64, f64) {
    let (a, l, b) = (0.01, 0.1, 0.012);
    let mesh = bar(a, l, b, 2, 8, 2);
    let m = model(mesh, mat, axis);
    let top = m.mesh.node_sets[1].1.clone();
    let bottom = m.mesh.node_sets[0].1.clone();
    let port = Port { name: "top".into(), position: [a / 2.0, l, b / 2.0] };
    let weights = face_weights(&m.mesh, &top);
    let tied = Tied::new(&m.mesh.nodes, &[Spider { port, nodes: top, weights, coupling }]).unwrap();
    let kw = to_dense(&tied.congruence(&m.k));
    // w index of a full DOF that stays independent
    let w_of = |d: usize| {
        let r = &tied.rows[d];
        assert!(r.len() == 1 && r[0].1 == 1.0, "dof {d} must be independent");
        r[0].0
    };
    let mut fixed: Vec<usize> = bottom.iter().map(|&n| w_of(3 * n + 1)).collect();
    let corner = bottom.iter().copied().find(|&n| m.mesh.nodes[n][0] == 0.0 && m.mesh.nodes[n][2] == 0.0).unwrap();
    let along_x = bottom.iter().copied().find(|&n| m.mesh.nodes[n][0] > 0.0 && m.mesh.nodes[n][2] == 0.0).unwrap();
    fixed.extend([w_of(3 * corner), w_of(3 * corner + 2), w_of(3 * along_x + 2)]);
    // the port's rotations are free; a pure axial force through the face centroid
    let mut load = vec![0.0; tied.n_w];
    load[1] = f;
    let w = solve_dense(&kw, &fixed, &load);
    let u = tied.expand(&w);
    let far = bottom.iter().copied().find(|&n| m.mesh.nodes[n][0] == a && m.mesh.nodes[n][2] == b).unwrap();
    (w[1], (u[3 * far] - u[3 * corner]) / a, (u[3 * far + 2] - u[3 * corner + 2]) / b)
}

#[test]
fn uniaxial_stress_along_and_across_the_axis_match_closed_forms() {
    // Uniform stress σ = F/A: a constant-strain state, so linear tets are exact (1e-9).
    // Along the axis: δ = F L / (E_L A), lateral strains −ν_LT σ/E_L in both directions.
    // Across (material axis along x, load along y): δ = F L / (E_T A), lateral strain
    // −ν_TT σ/E_T along z and −ν_TL σ/E_T = −ν_LT σ/E_L along x (the axis).
    let mat = TransverselyIsotropic::seed002();
    let (a, l, b, f) = (0.01, 0.1, 0.012, 1000.0);
    let sigma = f / (a * b);
    let (d, exx, ezz) = bar_under_axial_load(mat, [0.0, 1.0, 0.0], Coupling::Averaging, f);
    let rel = |x: f64, y: f64| ((x - y) / y).abs();
    assert!(rel(d, f * l / (mat.e_long * a * b)) < 1e-9, "axial: {d}");
    assert!(rel(exx, -mat.nu_long * sigma / mat.e_long) < 1e-9 && rel(ezz, -mat.nu_long * sigma / mat.e_long) < 1e-9);
    let (d, exx, ezz) = bar_under_axial_load(mat, [1.0, 0.0, 0.0], Coupling::Averaging, f);
    assert!(rel(d, f * l / (mat.e_trans * a * b)) < 1e-9, "transverse: {d}");
    assert!(rel(ezz, -mat.nu_trans() * sigma / mat.e_trans) < 1e-9, "ν_TT: {ezz}");
    assert!(rel(exx, -mat.nu_long * sigma / mat.e_long) < 1e-9, "ν_TL: {exx}");
    // RBE3 transmits the load without stiffening (it is the exact uniform-traction answer
    // above); RBE2 holds the loaded face rigid against Poisson contraction: stiffer.
    let (d_rigid, _, _) = bar_under_axial_load(mat, [0.0, 1.0, 0.0], Coupling::Rigid, f);
    let d_avg = f * l / (mat.e_long * a * b);
    assert!(d_rigid < d_avg * (1.0 - 1e-4), "rigid spider must stiffen: {d_rigid} vs {d_avg}");
}

#[test]
fn stiffness_is_invariant_under_rotation_of_mesh_and_axis() {
    // K' of the rotated body equals Q K Qᵀ (Q = R per node) to round-off (1e-10 relative).
    let mesh = bar(0.01, 0.03, 0.01, 1, 3, 1);
    let axis = [0.2, 0.9, -0.1];
    let r = nalgebra::Rotation3::from_euler_angles(0.4, -0.7, 1.1).into_inner();
    let m0 = model(mesh.clone(), TransverselyIsotropic::seed002(), axis);
    let mut rot = mesh;
    rot.nodes.iter_mut().for_each(|p| *p = (r * Vector3::from(*p)).into());
    let axis_r: [f64; 3] = (r * Vector3::from(axis)).into();
    let m1 = model(rot, TransverselyIsotropic::seed002(), axis_r);
    let n = m0.ndof();
    let mut q = DMatrix::zeros(n, n);
    for i in 0..n / 3 {
        q.view_mut((3 * i, 3 * i), (3, 3)).copy_from(&r);
    }
    let (k0, k1) = (to_dense(&m0.k), to_dense(&m1.k));
    assert!((&q * k0 * q.transpose() - &k1).norm() < 1e-10 * k1.norm());
}

#[test]
fn lofted_mesh_is_conforming_closed_and_round_trips_through_gmsh() {
    // Every interior triangle is shared by exactly two tets and the boundary triangles form
    // a closed 2-manifold (each edge on exactly two of them): the split is conforming.
    let s = tibiafmu::subject::default_subject();
    let l = loft(&s, &LoftOptions::level(0)).unwrap();
    let mut faces: std::collections::HashMap<[usize; 3], usize> = Default::default();
    for t in &l.mesh.tets {
        for skip in 0..4 {
            let mut f: Vec<usize> = (0..4).filter(|&i| i != skip).map(|i| t[i]).collect();
            f.sort_unstable();
            *faces.entry([f[0], f[1], f[2]]).or_default() += 1;
        }
    }
    assert!(faces.values().all(|&c| c == 1 || c == 2));
    let mut edges: std::collections::HashMap<[usize; 2], usize> = Default::default();
    for (f, _) in faces.iter().filter(|(_, &c)| c == 1) {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[0], f[2])] {
            *edges.entry([a, b]).or_default() += 1;
        }
    }
    assert!(edges.values().all(|&c| c == 2), "boundary is not closed");
    // sets: cortical and cancellous; knee and ankle end faces
    let mut sets = l.mesh.element_sets.clone();
    sets.sort();
    assert_eq!(sets, vec!["cancellous", "cortical"]);
    assert!(l.mesh.node_sets.iter().all(|(_, v)| v.len() >= 12));
    // every node of an end face lies on its end plane
    let knee = &l.mesh.node_sets.iter().find(|(n, _)| n == "knee").unwrap().1;
    assert!(knee.iter().all(|&i| (l.mesh.nodes[i][1] - 0.36).abs() < 1e-12));
    // gmsh MSH 2.2 round trip: same nodes (to print precision), tets, sets
    let back = read_gmsh(&write_gmsh22(&l.mesh)).unwrap();
    assert_eq!(back.tets, l.mesh.tets);
    assert_eq!(back.element_sets, l.mesh.element_sets);
    assert_eq!(back.tet_set, l.mesh.tet_set);
    for (a, b) in back.node_sets.iter().zip(&l.mesh.node_sets) {
        assert_eq!(a, b);
    }
    assert!(back.nodes.iter().zip(&l.mesh.nodes).all(|(a, b)| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-15)));
}

#[test]
fn lofted_volume_converges_to_the_contours_and_mass_properties_are_exact() {
    // Bone + marrow volume against the trapezoidal integral of the periosteal areas: the
    // inscribed N-gon keeps N sin(2π/N)/(2π) of a smooth section's area (12 sectors: −4.5 %,
    // 36: −0.5 %); the rest of the error must be small (0.5 % of the volume).
    let s = tibiafmu::subject::default_subject();
    let exact: f64 = s
        .stations
        .windows(2)
        .map(|w| {
            let a = |st: &tibiafmu::subject::Station| st.contours.as_ref().unwrap().periosteal.moments().a;
            0.5 * (a(&w[0]) + a(&w[1])) * (w[1].y - w[0].y)
        })
        .sum();
    for level in [0, 2] {
        let o = LoftOptions::level(level);
        let l = loft(&s, &o).unwrap();
        let v = l.mesh.volume() + l.marrow.iter().map(|m| m.volume).sum::<f64>();
        let n = o.sectors as f64;
        let chord = n * (2.0 * std::f64::consts::PI / n).sin() / (2.0 * std::f64::consts::PI) - 1.0;
        let err = (v - exact) / exact;
        assert!((err - chord).abs() < 0.005, "level {level}: volume error {err}, chord deficit {chord}");
    }
    // Rigid-body mass matrix Rᵀ M R: mass and first moments equal Σ ρ V and Σ ρ ∫x of tets
    // plus marrow to round-off (consistent mass integrates them exactly; the marrow slab
    // follows rigid motions exactly).
    let sm = SolidModel::from_subject(&s, &LoftOptions::level(0)).unwrap();
    let r = sm.rigid_body_modes();
    let mr = DMatrix::from_columns(&(0..6).map(|c| DVector::from_vec(spmv(&sm.m, r.column(c).as_slice()))).collect::<Vec<_>>());
    let mrr = r.transpose() * mr;
    let mut mass = 0.0;
    let mut first = Vector3::zeros();
    for (t, &set) in sm.mesh.tets.iter().zip(&sm.mesh.tet_set) {
        let p = t.map(|i| sm.mesh.nodes[i]);
        let v = tibiafmu::solid::vol6(&p) / 6.0;
        let rho = sm.materials[set].density;
        mass += rho * v;
        first += p.iter().fold(Vector3::zeros(), |a, q| a + Vector3::from(*q)) * (rho * v / 4.0);
    }
    for m in &sm.marrow {
        mass += sm.marrow_density * m.volume;
        first += Vector3::from(m.first_moment) * sm.marrow_density;
    }
    let props = tibiafmu::reduction::MassProperties::from_rigid_mass(&mrr);
    assert!((props.mass - mass).abs() < 1e-12 * mass);
    for k in 0..3 {
        assert!((props.center_of_mass[k] - first[k] / mass).abs() < 1e-12, "centre of mass {k}");
    }
    // and the total mass is within 4 % of the beam's (polygon chord error of 12 sectors)
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let mb = beam.total_mass(&s.materials.values());
    assert!(((mass - mb) / mb).abs() < 0.05, "solid {mass} beam {mb}");
}

#[test]
fn rigid_spider_moves_the_face_rigidly_and_averaging_spider_transmits_the_resultant() {
    let s = tibiafmu::subject::default_subject();
    let sm = SolidModel::from_subject(&s, &LoftOptions::level(0)).unwrap();
    let spiders = tibiafmu::solid::joint_spiders(&s, &sm, Coupling::Rigid).unwrap();
    let tied = Tied::new(&sm.mesh.nodes, &spiders).unwrap();
    // a rigid motion (t, θ) of the whole body, written in w: ports get (t + θ×x_p, θ),
    // free DOFs the rigid field. T w must be the rigid field at every node (1e-15 absolute
    // on a 1e-3 field), and Kw w ≈ 0.
    let (t, th) = (Vector3::new(1e-3, -2e-3, 5e-4), Vector3::new(2e-3, -1e-3, 3e-3));
    let field = |p: [f64; 3]| t + th.cross(&Vector3::from(p));
    let mut w = vec![0.0; tied.n_w];
    for (k, sp) in spiders.iter().enumerate() {
        let up = field(sp.port.position);
        for c in 0..3 {
            w[6 * k + c] = up[c];
            w[6 * k + 3 + c] = th[c];
        }
    }
    for (d, row) in tied.rows.iter().enumerate() {
        if row.len() == 1 && row[0].1 == 1.0 && row[0].0 >= tied.n_boundary {
            w[row[0].0] = field(sm.mesh.nodes[d / 3])[d % 3];
        }
    }
    let u = tied.expand(&w);
    for (i, p) in sm.mesh.nodes.iter().enumerate() {
        let e = field(*p);
        for c in 0..3 {
            assert!((u[3 * i + c] - e[c]).abs() < 1e-15, "node {i}");
        }
    }
    let kw = tied.congruence(&sm.k);
    let kw_w = spmv(&kw, &w);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let kd = sm.k.val().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(norm(&kw_w) < 1e-9 * kd * norm(&w));
    // Averaging spider: surface loads Wᵀ P have resultant force F and moment M about the port
    // exactly (1e-12 relative), for any port load.
    let knee = &spiders[0];
    let pts: Vec<[f64; 3]> = knee.nodes.iter().map(|&i| sm.mesh.nodes[i]).collect();
    let wts = face_weights(&sm.mesh, &knee.nodes);
    let wm = averaging_map(&pts, &wts, knee.port.position).unwrap();
    let p = DVector::from_vec(vec![300.0, -2000.0, 100.0, 20.0, 5.0, -15.0]);
    let f = wm.transpose() * &p;
    let (mut fr, mut mr) = (Vector3::zeros(), Vector3::zeros());
    for (i, x) in pts.iter().enumerate() {
        let fi = Vector3::new(f[3 * i], f[3 * i + 1], f[3 * i + 2]);
        fr += fi;
        mr += (Vector3::from(*x) - Vector3::from(knee.port.position)).cross(&fi);
    }
    for c in 0..3 {
        assert!((fr[c] - p[c]).abs() < 1e-12 * 2000.0, "force {c}");
        assert!((mr[c] - p[3 + c]).abs() < 1e-12 * 2000.0, "moment {c}");
    }
}

#[test]
fn subspace_iteration_matches_the_dense_generalized_eigensolver() {
    // Free-free bar (7 rigid-body-like zero modes excluded): the 16 lowest eigenvalues of the
    // shift-invert subspace iteration agree with nalgebra's dense solve to 1e-8 relative to ω²
    // of the first elastic mode, and the vectors are M-orthonormal (1e-10).
    let mesh = bar(0.01, 0.08, 0.012, 2, 8, 2);
    let m = model(mesh, TransverselyIsotropic::seed002(), [0.0, 1.0, 0.0]);
    let dense = tibiafmu::linalg::generalized_symmetric(&to_dense(&m.k), &to_dense(&m.m)).unwrap();
    let sp = lowest_modes(&m.k, &m.m, 16, -1e5, 1e-13).unwrap();
    let scale = dense.values[6];
    for i in 0..16 {
        assert!(
            (sp.omega2[i] - dense.values[i]).abs() < 1e-8 * scale.max(dense.values[i]),
            "mode {i}: {} vs {}",
            sp.omega2[i],
            dense.values[i]
        );
    }
    let md = to_dense(&m.m);
    let g = sp.vectors.transpose() * md * &sp.vectors;
    assert!((g - DMatrix::<f64>::identity(16, 16)).norm() < 1e-10);
}

#[test]
fn solid_twin_matches_the_beam_in_bending_and_midshaft_strains() {
    // Default subject, medium mesh (level 1, 25 kDOF). Free-free bending frequencies of the
    // first two orders in both planes within 5 % of the beam (the twin's bound; measured
    // 0.1-3.3 %); torsion converges from above (linear tets are stiff in twist: the section
    // rotation θ(y)·r is bilinear), so level 0 > level 1 > beam. Midshaft axial strains under
    // the same knee loads (ankle clamped) within 5 % of the beam (measured 0.4-3.5 %).
    use tibiafmu::beam::Family;
    let s = tibiafmu::subject::default_subject();
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let v = s.materials.values();
    let bm = tibiafmu::beam::free_free(&beam, &v).unwrap();
    let freqs = |level: usize| {
        let sm = SolidModel::from_subject(&s, &LoftOptions::level(level)).unwrap();
        let modes = lowest_modes(&sm.k, &sm.m, 12, -1e4, 1e-9).unwrap();
        let mut counts = std::collections::HashMap::new();
        let out: Vec<(String, f64)> = (6..12)
            .map(|i| {
                let shape: Vec<f64> = modes.vectors.column(i).iter().copied().collect();
                let fam = family_of(&sm, &shape);
                let c = counts.entry(fam).and_modify(|c| *c += 1).or_insert(1);
                (format!("{}-{c}", fam.name()), modes.omega2[i].sqrt() / (2.0 * std::f64::consts::PI))
            })
            .collect();
        (sm, out)
    };
    let (_, f0) = freqs(0);
    let (sm, f1) = freqs(1);
    let get = |f: &[(String, f64)], l: &str| f.iter().find(|(n, _)| n == l).unwrap_or_else(|| panic!("{l} missing in {f:?}")).1;
    for label in ["FML-1", "FAP-1", "FML-2", "FAP-2"] {
        let (fs, fb) = (get(&f1, label), bm.by_label(label).unwrap().f_hz);
        assert!(((fs - fb) / fb).abs() < 0.05, "{label}: solid {fs:.1} beam {fb:.1}");
    }
    let (t0, t1, tb) = (get(&f0, "T-1"), get(&f1, "T-1"), bm.by_label("T-1").unwrap().f_hz);
    assert!(t0 > t1 && t1 > tb, "torsion must converge from above: {t0} {t1} {tb}");
    let _ = Family::T;
    // strains
    let rows = tibiafmu::beam::gauge_rows(&s, &beam).unwrap();
    let srows = tibiafmu::solid::gauge_rows(&s, &sm).unwrap();
    let k = beam.stiffness(&v);
    let n = beam.ndof();
    let kff = DMatrix::from_fn(n - 6, n - 6, |i, j| k[(i + 6, j + 6)]).cholesky().unwrap();
    for load in [[0.0, -2000.0, 0.0, 0.0, 0.0, 0.0], [300.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 300.0, 0.0, 0.0, 0.0]] {
        let mut f = DVector::zeros(n - 6);
        for i in 0..6 {
            f[n - 12 + i] = load[i];
        }
        let mut ub = DVector::zeros(n);
        ub.rows_mut(6, n - 6).copy_from(&kff.solve(&f));
        let us = tibiafmu::solid::clamped_ankle_static(&s, &sm, Coupling::Rigid, load).unwrap();
        for (g, sg) in rows.iter().zip(&srows) {
            if g.kind != tibiafmu::subject::GaugeKind::Axial {
                continue;
            }
            let (eb, es) = ((&g.axial * &ub)[0], sg.axial_of(&us));
            assert!(((es - eb) / eb).abs() < 0.05, "{} under {load:?}: solid {:.1} beam {:.1} µε", g.name, es * 1e6, eb * 1e6);
        }
    }
}

#[test]
fn solid_twin_matches_the_section_fe_beam_in_the_first_six_modes() {
    // The twin's bound on the converged solid: free-free frequencies of the first six
    // elastic modes within 5 % of the beam. The solid converges from above, so it is
    // Richardson-extrapolated from levels 0 and 1 (h ratio 2, O(h²): f1 + (f1 − f0)/3), which
    // the CI can afford; the level 1-2 extrapolation of the README agrees with it to 1 %.
    // With the section-FE shear coefficients (Cowper's definition on the actual contours) every
    // mode is within 5 % (measured 1.7-4.3 %). With Cowper's hollow-circle formula the beam is
    // too stiff in ML bending: FML-3 misses by more than 5 % (measured 8.0 %), which is what the
    // section analysis changes.
    use tibiafmu::beam::ModelOptions;
    use tibiafmu::section::{SectionOptions, ShearMethod};
    let s = tibiafmu::subject::default_subject();
    let v = s.materials.values();
    let beam = |shear| {
        let options = ModelOptions { section: SectionOptions { shear, ..Default::default() }, ..Default::default() };
        tibiafmu::beam::free_free(&BeamModel::build(&s, options).unwrap(), &v).unwrap()
    };
    let (fe, cowper) = (beam(ShearMethod::SectionFe), beam(ShearMethod::Cowper));
    let solid = |level: usize| {
        let sm = SolidModel::from_subject(&s, &LoftOptions::level(level)).unwrap();
        let modes = lowest_modes(&sm.k, &sm.m, 12, -1e4, 1e-9).unwrap();
        let mut counts = std::collections::HashMap::new();
        (6..12)
            .map(|i| {
                let shape: Vec<f64> = modes.vectors.column(i).iter().copied().collect();
                let fam = family_of(&sm, &shape);
                let c = counts.entry(fam).and_modify(|c| *c += 1).or_insert(1);
                (format!("{}-{c}", fam.name()), modes.omega2[i].sqrt() / (2.0 * std::f64::consts::PI))
            })
            .collect::<Vec<(String, f64)>>()
    };
    let (f0, f1) = (solid(0), solid(1));
    let get = |f: &[(String, f64)], l: &str| f.iter().find(|(n, _)| n == l).unwrap_or_else(|| panic!("{l} missing in {f:?}")).1;
    for label in ["FML-1", "FAP-1", "T-1", "FML-2", "FAP-2", "FML-3"] {
        let (a, b) = (get(&f0, label), get(&f1, label));
        let extrapolated = b + (b - a) / 3.0;
        let (fb, fc) = (fe.by_label(label).unwrap().f_hz, cowper.by_label(label).unwrap().f_hz);
        let (e, ec) = ((extrapolated - fb) / fb, (extrapolated - fc) / fc);
        println!("{label}: solid L0 {a:.1} L1 {b:.1} extrapolated {extrapolated:.1}; beam section-fe {fb:.1} ({:+.1} %), Cowper {fc:.1} ({:+.1} %)", 100.0 * e, 100.0 * ec);
        assert!(e.abs() < 0.05, "{label}: extrapolated solid {extrapolated:.1} vs section-fe beam {fb:.1}");
        if label == "FML-3" {
            assert!(ec < -0.05, "FML-3: the Cowper beam was expected to miss by more than 5 %, got {:.1} %", 100.0 * ec);
        }
    }
}

#[test]
fn solid_reduced_model_matches_the_full_solid() {
    // The solid FMU's reduced model (coarse mesh, rigid spiders, cutoff 3 kHz → fixed-interface
    // modes to 12 kHz): free-free elastic frequencies below 3 kHz within 0.5 % of the full solid
    // with the same spiders (the beam reduction's criterion); ankle clamped + static knee load:
    // every gauge strain equal to the full solve to 1e-6 (constraint modes are the exact static
    // shapes); mass properties equal the full model's to 1e-10.
    use tibiafmu::reduction::SolidSettings;
    use tibiafmu::reduction::{reduce, ReducedModel, ReductionSettings};
    let s = tibiafmu::subject::default_subject();
    let mut settings = ReductionSettings::for_subject(&s);
    settings.inertia_relief_vectors = false;
    settings.solid = Some(SolidSettings { mesh: LoftOptions::level(0), coupling: Coupling::Rigid, mesh_file: None });
    let rm = reduce(&s, &settings).unwrap();
    let back = ReducedModel::from_json(&rm.to_json()).unwrap();
    assert_eq!(back.n_modes(), rm.n_modes());
    let sm = SolidModel::from_subject(&s, &LoftOptions::level(0)).unwrap();
    let spiders = tibiafmu::solid::joint_spiders(&s, &sm, Coupling::Rigid).unwrap();
    let tied = Tied::new(&sm.mesh.nodes, &spiders).unwrap();
    let (kw, mw) = (tied.congruence(&sm.k), tied.congruence(&sm.m));
    let full = lowest_modes(&kw, &mw, 16, -1e4, 1e-11).unwrap();
    let full_hz: Vec<f64> = full.omega2[6..].iter().map(|w| w.sqrt() / (2.0 * std::f64::consts::PI)).collect();
    let red_hz: Vec<f64> = rm.modes.iter().filter(|m| !m.rigid).map(|m| m.f_hz).collect();
    let mut checked = 0;
    for (f, r) in full_hz.iter().zip(&red_hz) {
        if *f < 3000.0 {
            assert!(((r - f) / f).abs() < 0.005, "reduced {r:.2} Hz vs full {f:.2} Hz");
            checked += 1;
        }
    }
    assert!(checked >= 6, "only {checked} modes below 3 kHz");
    // static: reduced (KKT with the ankle port held) vs full
    let knee = [300.0, -2000.0, 100.0, 20.0, 5.0, -15.0];
    let n = rm.n_modes();
    let mut kkt = DMatrix::zeros(n + 6, n + 6);
    for i in 0..n {
        kkt[(i, i)] = rm.modes[i].omega.powi(2);
        for a in 0..6 {
            kkt[(i, n + a)] = rm.interface[6 + a][i];
            kkt[(n + a, i)] = rm.interface[6 + a][i];
        }
    }
    let mut rhs = DVector::zeros(n + 6);
    for i in 0..n {
        rhs[i] = (0..6).map(|a| rm.input_matrix[i][a] * knee[a]).sum::<f64>();
    }
    let p = kkt.lu().solve(&rhs).unwrap();
    let u = tibiafmu::solid::clamped_ankle_static(&s, &sm, Coupling::Rigid, knee).unwrap();
    let rows = tibiafmu::solid::gauge_rows(&s, &sm).unwrap();
    for (g, gr) in rm.gauges.iter().zip(&rows) {
        let red: f64 = (0..n).map(|i| g.axial[i] * p[i]).sum();
        let direct = gr.axial_of(&u);
        assert!((red - direct).abs() <= 1e-6 * direct.abs().max(1e-6), "{}: reduced {red:e} vs full {direct:e}", g.name);
        let red_s: f64 = (0..n).map(|i| g.shear[i] * p[i]).sum();
        let direct_s = gr.shear_of(&u);
        assert!((red_s - direct_s).abs() <= 1e-6 * direct_s.abs().max(1e-6), "{} shear", g.name);
    }
    // mass properties of the reduced model = full: the orthonormal rigid modes span rigid motion
    let r = sm.rigid_body_modes();
    let mr = DMatrix::from_columns(&(0..6).map(|c| DVector::from_vec(spmv(&sm.m, r.column(c).as_slice()))).collect::<Vec<_>>());
    let full_props = tibiafmu::reduction::MassProperties::from_rigid_mass(&(r.transpose() * mr));
    assert!((rm.mass_properties.mass - full_props.mass).abs() < 1e-10 * full_props.mass);
    // the rigid-body modes of the reduced model reproduce the mass: Σ over rigid modes of
    // (Φ_rᵀ M R)² equals R's mass matrix; checked through the port rows: a rigid translation
    // of both ports along y is spanned by the six rigid modes exactly.
    let iface = DMatrix::from_fn(12, 6, |r, c| rm.interface[r][c]);
    let mut target = DVector::zeros(12);
    target[1] = 1.0;
    target[7] = 1.0;
    let coef = iface.clone().svd(true, true).solve(&target, 1e-12).unwrap();
    assert!((iface * coef - target).norm() < 1e-9);
}

#[test]
fn imported_mesh_reduces_like_the_lofted_one_and_bad_meshes_are_refused() {
    // The lofted twin written as .msh and imported back (materials from its element sets,
    // ports from its node sets, long axis from the stations) must give the same reduced model
    // as the lofted one when marrow (which a file does not carry) is given no mass: elastic
    // frequencies and gauge rows to 1e-8 relative.
    use tibiafmu::reduction::{reduce, ModeSpec, ReductionSettings};
    use tibiafmu::reduction::{MeshFile, SolidSettings};
    let s = tibiafmu::subject::default_subject();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("twin.msh");
    let l = loft(&s, &LoftOptions::level(0)).unwrap();
    std::fs::write(&path, write_gmsh22(&l.mesh)).unwrap();
    let mut settings = ReductionSettings::for_subject(&s);
    settings.inertia_relief_vectors = false;
    settings.modes = ModeSpec::Count(12);
    settings.materials[4] = 0.0;
    settings.solid = Some(SolidSettings { mesh: LoftOptions::level(0), coupling: Coupling::Averaging, mesh_file: None });
    let lofted = reduce(&s, &settings).unwrap();
    let file = MeshFile::new(path.to_str().unwrap(), 1.0).unwrap();
    settings.solid = Some(SolidSettings { mesh: LoftOptions::level(0), coupling: Coupling::Averaging, mesh_file: Some(file) });
    let imported = reduce(&s, &settings).unwrap();
    assert_ne!(lofted.content_hash, imported.content_hash);
    for (a, b) in lofted.modes.iter().zip(&imported.modes).filter(|(a, _)| !a.rigid) {
        assert!((a.f_hz - b.f_hz).abs() < 1e-8 * a.f_hz, "{} vs {}", a.f_hz, b.f_hz);
    }
    // a mesh in millimetres read with scale 1e-3 is the same body
    let mm = tibiafmu::solid::TetMesh { nodes: l.mesh.nodes.iter().map(|p| p.map(|c| c * 1e3)).collect(), ..l.mesh.clone() };
    let path_mm = dir.path().join("twin_mm.msh");
    std::fs::write(&path_mm, write_gmsh22(&mm)).unwrap();
    settings.solid = Some(SolidSettings {
        mesh: LoftOptions::level(0),
        coupling: Coupling::Averaging,
        mesh_file: Some(MeshFile::new(path_mm.to_str().unwrap(), 1e-3).unwrap()),
    });
    let scaled = reduce(&s, &settings).unwrap();
    assert!((scaled.modes[6].f_hz - imported.modes[6].f_hz).abs() < 1e-6 * imported.modes[6].f_hz);
    // refusals name the problem
    let text = write_gmsh22(&l.mesh);
    for (bad, expect) in
        [(text.replace("\"cancellous\"", "\"spongy\""), "element set `spongy`"), (text.replace("\"knee\"", "\"top\""), "`knee`")]
    {
        let p = dir.path().join("bad.msh");
        std::fs::write(&p, bad).unwrap();
        settings.solid = Some(SolidSettings {
            mesh: LoftOptions::level(0),
            coupling: Coupling::Averaging,
            mesh_file: Some(MeshFile::new(p.to_str().unwrap(), 1.0).unwrap()),
        });
        let err = reduce(&s, &settings).expect_err("refused").to_string();
        assert!(err.contains(expect) && err.contains("solid.mesh_file"), "{err}");
    }
}

#[test]
fn subspace_iteration_agrees_with_the_sparse_lanczos_on_the_clamped_solid() {
    // Two independent sparse eigensolvers on the coarse solid with the ankle port clamped
    // (K positive definite): this branch's shift-invert subspace iteration and the sparse
    // branch's verified block Lanczos agree on the 10 lowest ω² to 1e-8 relative.
    use faer::sparse::Triplet;
    let s = tibiafmu::subject::default_subject();
    let sm = SolidModel::from_subject(&s, &LoftOptions::level(0)).unwrap();
    let spiders = tibiafmu::solid::joint_spiders(&s, &sm, Coupling::Rigid).unwrap();
    let tied = Tied::new(&sm.mesh.nodes, &spiders).unwrap();
    let drop = |a: &tibiafmu::solid::Sparse| {
        let keep = |i: usize| !(6..12).contains(&i);
        let map = |i: usize| if i < 6 { i } else { i - 6 };
        let sym = a.symbolic();
        let (cp, ri, v) = (sym.col_ptr(), sym.row_idx(), a.val());
        let mut t = Vec::new();
        for j in (0..a.ncols()).filter(|&j| keep(j)) {
            for k in cp[j]..cp[j + 1] {
                if keep(ri[k]) {
                    t.push(Triplet::new(map(ri[k]), map(j), v[k]));
                }
            }
        }
        tibiafmu::solid::Sparse::try_new_from_triplets(a.nrows() - 6, a.ncols() - 6, &t).unwrap()
    };
    let (k, m) = (drop(&tied.congruence(&sm.k)), drop(&tied.congruence(&sm.m)));
    let ours = lowest_modes(&k, &m, 10, 0.0, 1e-13).unwrap();
    let theirs =
        tibiafmu::sparse::lowest_modes(&k, &m, tibiafmu::sparse::ModeRequest::Count(10), &tibiafmu::sparse::EigenOptions::default())
            .unwrap();
    for i in 0..10 {
        let (a, b) = (ours.omega2[i], theirs.omega2[i]);
        assert!((a - b).abs() < 1e-8 * b, "mode {i}: {a} vs {b}");
    }
}

#[test]
fn cli_writes_the_lofted_mesh_and_refuses_a_mesh_without_the_solid_model() {
    // `solid-mesh --json` reports the mesh it wrote (same counts as the library's loft, and
    // the file reads back); `package --mesh` without `--model solid` is refused by name.
    let dir = tempfile::tempdir().unwrap();
    let msh = dir.path().join("twin.msh");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(["solid-mesh", "--subject", "default", "--mesh-level", "0", "--json", "-o"])
        .arg(&msh)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let l = loft(&tibiafmu::subject::default_subject(), &LoftOptions::level(0)).unwrap();
    assert_eq!(v["tets"], l.mesh.tets.len());
    assert_eq!(v["nodes"], l.mesh.nodes.len());
    assert_eq!(read_gmsh(&std::fs::read_to_string(&msh).unwrap()).unwrap().tets.len(), l.mesh.tets.len());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(["package", "--subject", "default", "--mesh"])
        .arg(&msh)
        .arg("-o")
        .arg(dir.path().join("x.fmu"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--mesh needs --model solid"));
    assert!(!dir.path().join("x.fmu").exists());
}

#[test]
fn cli_reduces_and_simulates_the_solid_twin() {
    // `reduce --model solid` checks its own reduction against the full solid FE: every
    // free-free mode below the cutoff within 0.5 % (the beam reduction's bound; Craig–Bampton
    // with fixed-interface modes to 4x the cutoff errs far less). `simulate` runs from that
    // file and from the subject alike (the same reduction, so the same peaks to 1e-9);
    // `--model leg` is refused by name.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("solid.json");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_tibiafmu")).args(args).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let f = file.to_str().unwrap();
    let v = run(&["reduce", "--subject", "default", "--model", "solid", "--mesh-level", "0", "--json", "-o", f]);
    let rows = v["modes"].as_array().unwrap();
    assert!(rows.len() >= 6, "{v}");
    for r in rows {
        assert!(r["error_pct"].as_f64().unwrap().abs() < 0.5, "{r}");
    }
    // the lowest elastic mode of a tibia is a bending mode, labelled as the beam's
    assert!(rows[0]["type"].as_str().unwrap().starts_with('F'), "{}", rows[0]);
    assert!(v["solid_reduction"]["n"].as_u64().unwrap() > 1000, "{v}");
    let loads = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/gait2392_walk_tibia_r_joint_loads.csv");
    let common = ["--loads", loads, "--frame", "opensim-tibia", "--json"];
    let from_file = run(&[&["simulate", "--reduced", f][..], &common].concat());
    let from_subject = run(&[&["simulate", "--subject", "default", "--model", "solid", "--mesh-level", "0"][..], &common].concat());
    let (a, b) = (&from_file["gauges"], &from_subject["gauges"]);
    assert!(!a.as_object().unwrap().is_empty());
    for (gauge, p) in a.as_object().unwrap() {
        for q in ["principal_max", "principal_min", "shear_max"] {
            let (x, y) = (p[q].as_f64().unwrap(), b[gauge][q].as_f64().unwrap());
            assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{gauge} {q}: {x} vs {y}");
        }
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(["reduce", "--subject", "default", "--model", "leg"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--model leg"));
}
