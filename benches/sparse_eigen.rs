//! Sparse fixed-interface modes against scipy, and a 1M-DOF slender-bone reduction.
//!
//! `cargo bench --bench sparse_eigen -- eigen`   17k and 200k DOF: faer Cholesky + block
//!     Lanczos vs scipy `eigsh(K, k, M, sigma=0)` on the same matrices (k = 10, 30), one run
//!     each; scipy runs in `target/scipy-venv` (created with scipy from PyPI on first use).
//! `cargo bench --bench sparse_eigen -- fill`    factor size with AMD, the geometric nested
//!     dissection and METIS (the default ordering).
//! `cargo bench --bench sparse_eigen -- million [amd]` Craig–Bampton of a 1M-DOF tube: time,
//!     memory (geometric nested dissection unless `amd`; METIS is not used above 500k).
//!
//! Two kinds of problem, each at ~17k and ~200k unknowns (`-- eigen tibia 200k` etc. selects):
//! - **tibia**: the default subject's lofted solid twin (`solid_mesh::loft`, transversely
//!   isotropic cortical and cancellous tets, marrow as rigid slab masses), knee and ankle
//!   ports tied by rigid spiders and held: the interior block K_II, M_II of the Craig–Bampton
//!   fixed-interface problem, exactly as the solid reduction (`reduction::reduce`) forms it.
//! - **tube**: a hollow cylinder of bone-like proportions (length 360 mm, radii 12 / 7 mm — a
//!   tibial shaft), structured hexahedra in (r, θ, z) split into 5 linear tetrahedra each,
//!   isotropic E = 17 GPa, ν = 0.3, ρ = 1900 kg/m³, consistent mass. Fixed interface: both end
//!   faces clamped.

use std::time::Instant;

mod scipy_reference;
use scipy_reference::{export, scipy, target_dir, tibia_fixed_interface, Fixed};

use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use tibiafmu::leg::{hex_to_tets, tetrahedron};
use tibiafmu::reduction::sparse_craig_bampton;
use tibiafmu::solid::LoftOptions;
use tibiafmu::sparse::Ordering;
use tibiafmu::sparse::{lowest_modes, peak_rss_bytes, EigenOptions, ModeRequest};
use tibiafmu::sparse::{submatrix, Analysis, PencilPattern};

const LENGTH: f64 = 0.36;
const R_OUT: f64 = 0.012;
const R_IN: f64 = 0.007;

struct Tube {
    coords: Vec<[f64; 3]>,
    tets: Vec<[usize; 4]>,
}

/// `nr` radial, `nt` circumferential (even), `nz` axial hexahedra.
fn tube(nr: usize, nt: usize, nz: usize) -> Tube {
    assert!(nt.is_multiple_of(2), "even circumferential count keeps the 5-tet split conforming");
    let node = |i: usize, j: usize, k: usize| i + (nr + 1) * ((j % nt) + nt * k);
    let mut coords = vec![[0.0; 3]; (nr + 1) * nt * (nz + 1)];
    for k in 0..=nz {
        for j in 0..nt {
            for i in 0..=nr {
                let r = R_IN + (R_OUT - R_IN) * i as f64 / nr as f64;
                let t = 2.0 * std::f64::consts::PI * j as f64 / nt as f64;
                coords[node(i, j, k)] = [r * t.cos(), r * t.sin(), LENGTH * k as f64 / nz as f64];
            }
        }
    }
    let mut tets = Vec::with_capacity(5 * nr * nt * nz);
    for k in 0..nz {
        for j in 0..nt {
            for i in 0..nr {
                let h = [
                    node(i, j, k),
                    node(i + 1, j, k),
                    node(i + 1, j + 1, k),
                    node(i, j + 1, k),
                    node(i, j, k + 1),
                    node(i + 1, j, k + 1),
                    node(i + 1, j + 1, k + 1),
                    node(i, j + 1, k + 1),
                ];
                for t in hex_to_tets((i + j + k) % 2 == 1) {
                    tets.push(t.map(|a| h[a]));
                }
            }
        }
    }
    Tube { coords, tets }
}

/// Assembles K and M (3 DOFs per node, both triangles) straight into CSC: the node graph
/// first, then each element's 3×3 blocks by binary search (no triplet list: at 1M DOFs it
/// would take ~10 GB).
fn assemble(t: &Tube) -> (SparseColMat<usize, f64>, SparseColMat<usize, f64>) {
    let (e, nu, rho) = (17e9, 0.3, 1900.0);
    let g = e / (2.0 * (1.0 + nu));
    let bulk = e / (3.0 * (1.0 - 2.0 * nu));
    let nn = t.coords.len();
    let mut nbrs: Vec<Vec<u32>> = vec![Vec::new(); nn];
    for tet in &t.tets {
        for &a in tet {
            for &b in tet {
                nbrs[a].push(b as u32);
            }
        }
    }
    for l in &mut nbrs {
        l.sort_unstable();
        l.dedup();
    }
    let n = 3 * nn;
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0usize);
    let mut row_idx = Vec::new();
    for l in &nbrs {
        for _d in 0..3 {
            for &b in l {
                row_idx.extend([3 * b as usize, 3 * b as usize + 1, 3 * b as usize + 2]);
            }
            col_ptr.push(row_idx.len());
        }
    }
    let nnz = row_idx.len();
    let (mut kv, mut mv) = (vec![0.0; nnz], vec![0.0; nnz]);
    for tet in &t.tets {
        let arr = tetrahedron(tet.map(|a| t.coords[a])).expect("tube tets are positively oriented");
        for (p, &a) in tet.iter().enumerate() {
            for (q, &b) in tet.iter().enumerate() {
                let idx = nbrs[a].binary_search(&(b as u32)).unwrap();
                for d in 0..3 {
                    let base = col_ptr[3 * a + d] + 3 * idx;
                    for c in 0..3 {
                        let (r, s) = (3 * q + c, 3 * p + d);
                        kv[base + c] += 2.0 * g * arr.k_dev[(r, s)] + 3.0 * bulk * arr.k_hyd[(r, s)];
                        mv[base + c] += rho * arr.mass[(r, s)];
                    }
                }
            }
        }
    }
    drop(nbrs);
    let sym = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    (SparseColMat::new(sym.clone(), kv), SparseColMat::new(sym, mv))
}

/// Clamped-clamped fixed interface: DOFs not on the end faces, and their coordinates.
fn free_dofs(t: &Tube) -> (Vec<usize>, Vec<[f64; 3]>) {
    let mut keep = Vec::new();
    let mut xyz = Vec::new();
    for (a, c) in t.coords.iter().enumerate() {
        if c[2] > 1e-9 && c[2] < LENGTH - 1e-9 {
            for d in 0..3 {
                keep.push(3 * a + d);
                xyz.push(*c);
            }
        }
    }
    (keep, xyz)
}

fn has_arg(s: &str) -> bool {
    std::env::args().any(|a| a == s)
}

fn gb(b: Option<u64>) -> String {
    b.map(|b| format!("{:.2} GB", b as f64 / 1e9)).unwrap_or_else(|| "?".into())
}

/// (nr, nt, nz) for about `dofs` unknowns.
fn sizes() -> Vec<(&'static str, usize, usize, usize)> {
    vec![("17k", 2, 24, 79), ("200k", 4, 48, 277), ("1M", 8, 96, 385)]
}

/// Lofting densities of the tibia for about 17k (seed 002's 16 719) and 200k unknowns; the
/// README's mesh levels 0–2 are 4k, 25k and 76k.
fn tibia_sizes() -> Vec<(&'static str, LoftOptions)> {
    vec![
        ("17k", LoftOptions { sectors: 20, cortex_layers: 2, interior_layers: 2, axial_divisions: 2 }),
        ("200k", LoftOptions { sectors: 44, cortex_layers: 4, interior_layers: 5, axial_divisions: 5 }),
    ]
}

/// The problems of the eigen bench, selected by the words `tube`/`tibia` and `17k`/`200k`.
fn problems(kinds: &[&str], which: &[&str]) -> Vec<(String, Box<dyn Fn() -> Fixed>)> {
    let mut out: Vec<(String, Box<dyn Fn() -> Fixed>)> = Vec::new();
    if kinds.contains(&"tibia") {
        for (name, o) in tibia_sizes().into_iter().filter(|s| which.contains(&s.0)) {
            out.push((format!("tibia {name}"), Box::new(move || tibia_fixed_interface(&o))));
        }
    }
    if kinds.contains(&"tube") {
        for (name, nr, nt, nz) in sizes().into_iter().filter(|s| which.contains(&s.0)) {
            out.push((format!("tube {name}"), Box::new(move || fixed_interface(nr, nt, nz))));
        }
    }
    out
}

fn fixed_interface(nr: usize, nt: usize, nz: usize) -> Fixed {
    let t = tube(nr, nt, nz);
    let (k, m) = assemble(&t);
    let (keep, xyz) = free_dofs(&t);
    (submatrix(&k, &keep), submatrix(&m, &keep), xyz, Vec::new())
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" ")).unwrap_or_default()
}

fn eigen_bench(kinds: &[&str], which: &[&str], variants: &[&str]) {
    println!("Fixed-interface modes, faer (this crate) vs scipy eigsh(K, k, M, sigma=0); one run each.");
    println!("Machine: 2 cores shared with other jobs; faer uses both (rayon), scipy's SuperLU + ARPACK one.");
    let mut rows = Vec::new();
    for (name, build) in problems(kinds, which) {
        let t0 = Instant::now();
        let (k, m, xyz, terms) = build();
        let dir = target_dir().join("sparse-bench").join(name.replace(' ', "-"));
        export(&dir, &k, &m);
        println!(
            "\n{name}: n = {}, nnz(K) = {}, nnz(M) = {}, assembled and written in {:.1} s; load average {}",
            k.nrows(),
            k.compute_nnz(),
            m.compute_nnz(),
            t0.elapsed().as_secs_f64(),
            load_average()
        );
        for nev in [10usize, 30] {
            let orderings = if has_arg("amd") {
                vec![("AMD", Ordering::Amd)]
            } else if has_arg("nd") {
                vec![("METIS", Ordering::Metis), ("ND", Ordering::Coordinates(xyz.clone()))]
            } else {
                vec![("METIS", Ordering::Metis)]
            };
            for (oname, ordering) in orderings {
                let block_size = if has_arg("b12") { 12 } else { EigenOptions::default().block_size };
                let opts = EigenOptions { ordering, block_size, mass_terms: terms.clone(), ..Default::default() };
                let describe = |label: &str, secs: f64, r: &tibiafmu::sparse::SolveReport| {
                    println!(
                        "  k={nev:>2} faer {oname:>3} {label}: {secs:>7.2} s (analysis {:.2}, Cholesky {:.2}, Lanczos {:.2} [{} solves {:.2} s, orthogonalisation {:.2} s, {} restarts], verify {:.2}, Sturm LDLT {:.2} s{}); L entries {:.1}M (LDLT {:.1}M); orth {:.1e}, resid {:.1e}, Sturm {} below {:.4e}; load {}",
                        r.analysis_s, r.factor_s, r.lanczos_s, r.solves, r.solve_s, r.orthogonalise_s, r.restarts, r.verify_s, r.sturm_factor_s,
                        if r.sturm_overlapped { " beside the Lanczos" } else { "" }, r.nnz_cholesky as f64 / 1e6, r.nnz_factor as f64 / 1e6,
                        r.max_orthonormality_error, r.max_relative_residual, r.sturm_count, r.sturm_shift, load_average()
                    );
                };
                // whole call as a user makes it (on this machine's 2 cores: the Sturm
                // factorisation after the Lanczos; the other schedule is timed for comparison)
                let t1 = Instant::now();
                let modes = lowest_modes(&k, &m, ModeRequest::Count(nev), &opts).unwrap();
                let whole = t1.elapsed().as_secs_f64();
                describe("whole", whole, &modes.report);
                let other = EigenOptions { overlap_sturm: !opts.overlap_sturm, ..opts.clone() };
                let t2 = Instant::now();
                let alt = lowest_modes(&k, &m, ModeRequest::Count(nev), &other).unwrap();
                describe(if other.overlap_sturm { "overlapped" } else { "sequential" }, t2.elapsed().as_secs_f64(), &alt.report);
                // solve-only: the sequential call minus its verification
                let seq = if opts.overlap_sturm { &alt } else { &modes };
                let r = &seq.report;
                let solve_only = r.analysis_s + r.factor_s + r.lanczos_s;
                assert!(alt.omega2.iter().zip(&modes.omega2).all(|(a, b)| (a / b - 1.0).abs() < 1e-12), "the two runs differ");
                if oname == "ND" {
                    continue;
                }
                for variant in variants {
                    let (ts, ws) = scipy(&dir, nev, variant);
                    let dev = modes.omega2.iter().zip(&ws).map(|(a, b)| (a / b - 1.0).abs()).fold(0.0, f64::max);
                    // the independent reference: scipy's shift-invert ARPACK on the same matrices
                    assert!(dev < 1e-8, "faer and scipy eigenvalues differ by {dev:e}");
                    println!(
                        "  k={nev:>2} scipy {variant}: {ts:>7.2} s   ratio scipy/faer whole = {:.1}x, solve-only = {:.1}x; max |Δω²|/ω² vs faer = {dev:.1e}; f1 = {:.1} Hz",
                        ts / whole,
                        ts / solve_only,
                        modes.hz()[0]
                    );
                    rows.push(format!(
                        "| {name} (n = {}) | {nev} | {whole:.2} s | {solve_only:.2} s | {ts:.2} s ({variant}) | **{:.1}×** | {:.1}× | {dev:.0e} | {} |",
                        k.nrows(),
                        ts / whole,
                        ts / solve_only,
                        load_average()
                    ));
                }
            }
        }
    }
    println!("\n| problem | k | faer whole call | faer solve-only | scipy eigsh | ratio whole | ratio solve-only | max rel. Δω² | load average (1, 5, 15 min) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        println!("{r}");
    }
}

/// Triangular solves with the Cholesky factor: block widths and faer's parallelism.
fn solve_bench(kinds: &[&str], which: &[&str]) {
    for (name, build) in problems(kinds, which) {
        let (k, m, _, _) = build();
        let p = PencilPattern::new(k.as_ref(), m.as_ref()).unwrap();
        let t = Instant::now();
        let a = Analysis::new(&p, &Ordering::default(), faer::Par::rayon(0)).unwrap();
        let ta = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let c = a.cholesky(p.stiffness().as_ref()).unwrap();
        let tc = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let _ = a.negative_pivots(p.shifted(1e8).as_ref(), 1e8).unwrap();
        let tl = t.elapsed().as_secs_f64();
        println!(
            "{name}: n = {}, L entries {:.1}M, analysis {ta:.2} s, Cholesky {tc:.2} s, LDLT {tl:.2} s; load {}",
            k.nrows(),
            a.factor_nnz() as f64 / 1e6,
            load_average()
        );
        {
            let n = k.nrows();
            let v = faer::Mat::<f64>::from_fn(n, 48, |i, j| ((i * 7 + j * 3) % 13) as f64 - 6.0);
            let mut w = faer::Mat::<f64>::from_fn(n, 6, |i, j| ((i * 5 + j * 3) % 11) as f64 - 5.0);
            let time = |f: &mut dyn FnMut()| {
                let t = Instant::now();
                for _ in 0..5 {
                    f();
                }
                1e3 * t.elapsed().as_secs_f64() / 5.0
            };
            let ti = time(&mut || {
                std::hint::black_box(tibiafmu::sparse::inner(v.as_ref(), w.as_ref()));
            });
            let c = faer::Mat::<f64>::from_fn(48, 6, |i, j| 1e-3 * (i + j) as f64);
            let tt = time(&mut || tibiafmu::sparse::tall_times(w.as_mut(), faer::Accum::Add, v.as_ref(), c.as_ref(), -1.0));
            let tm = time(&mut || {
                std::hint::black_box(p.mass_times(w.as_ref()));
            });
            let tseq =
                time(&mut || faer::linalg::matmul::matmul(w.as_mut(), faer::Accum::Add, v.as_ref(), c.as_ref(), -1.0, faer::Par::Seq));
            println!("  V 48 cols, W 6: inner {ti:.1} ms, tall_times {tt:.1} ms (seq {tseq:.1} ms), M W {tm:.1} ms");
        }
        for b in [1usize, 6, 12, 24] {
            for (pname, par) in [("seq", faer::Par::Seq), ("rayon", faer::Par::rayon(0))] {
                let mut x = faer::Mat::<f64>::from_fn(k.nrows(), b, |i, j| ((i * 7 + j * 3) % 13) as f64 - 6.0);
                let t = Instant::now();
                for _ in 0..3 {
                    c.solve_in_place_with(x.as_mut(), par);
                }
                let dt = t.elapsed().as_secs_f64() / 3.0;
                println!("  b = {b:>2} {pname:>5}: {:.1} ms per block solve, {:.2} ms per column", 1e3 * dt, 1e3 * dt / b as f64);
            }
        }
    }
}

fn fill_bench(kinds: &[&str], which: &[&str]) {
    println!("Cholesky factor entries of K, AMD vs geometric nested dissection vs METIS (symbolic only)");
    for (name, build) in problems(kinds, which) {
        let (k, m, xyz, _) = build();
        let p = PencilPattern::new(k.as_ref(), m.as_ref()).unwrap();
        let p = p.stiffness_part().unwrap_or(p);
        for (oname, o) in [("AMD", Ordering::Amd), ("ND", Ordering::Coordinates(xyz.clone())), ("METIS", Ordering::Metis)] {
            let t = Instant::now();
            let a = Analysis::new(&p, &o, faer::Par::rayon(0)).unwrap();
            println!(
                "  {name:>4} n={:>8} {oname:>3}: L entries {:>8.1}M ({:.2} GB), analysis {:.1} s, peak RSS {}",
                k.nrows(),
                a.factor_nnz() as f64 / 1e6,
                a.factor_nnz() as f64 * 8e-9,
                t.elapsed().as_secs_f64(),
                gb(peak_rss_bytes())
            );
        }
    }
}

fn million_bench() {
    // `million 17k` / `million 200k`: the same reduction on a smaller tube (a quick check)
    let size = sizes().into_iter().find(|s| has_arg(s.0)).unwrap_or(sizes()[2]);
    let (_, nr, nt, nz) = size;
    let t0 = Instant::now();
    let t = tube(nr, nt, nz);
    let (k, m) = assemble(&t);
    let n = k.nrows();
    // boundary: four nodes 90° apart on the outer surface at each end (24 DOFs) — enough to
    // hold the body, as the knee and ankle ports do through their spiders
    let mut boundary = Vec::new();
    for z in [0usize, nz] {
        for j in [0, nt / 4, nt / 2, 3 * nt / 4] {
            let a = nr + (nr + 1) * (j + nt * z);
            boundary.extend([3 * a, 3 * a + 1, 3 * a + 2]);
        }
    }
    let xyz: Vec<[f64; 3]> = (0..n).map(|i| t.coords[i / 3]).collect();
    drop(t);
    let assembly = t0.elapsed().as_secs_f64();
    println!("tube: n = {n}, nnz(K) = {}, assembled in {assembly:.1} s, peak RSS {}", k.compute_nnz(), gb(peak_rss_bytes()));
    let ordering = if has_arg("amd") { Ordering::Amd } else { Ordering::Coordinates(xyz) };
    let opts = EigenOptions { ordering, progress: true, ..Default::default() };
    // `direct`: the fixed-interface solve alone, plus a check of the Cholesky solve
    if has_arg("direct") {
        let interior: Vec<usize> = (0..n).filter(|i| !boundary.contains(i)).collect();
        let r = lowest_modes(&submatrix(&k, &interior), &submatrix(&m, &interior), ModeRequest::Count(30), &EigenOptions::default());
        println!("direct: {:?}", r.map(|m| m.report));
        let (ki, mi) = (submatrix(&k, &interior), submatrix(&m, &interior));
        let p = PencilPattern::new(ki.as_ref(), mi.as_ref()).unwrap();
        let a = Analysis::new(&p, &Ordering::Amd, faer::Par::rayon(0)).unwrap();
        let c = a.cholesky(p.stiffness().as_ref()).unwrap();
        let x = faer::Mat::<f64>::from_fn(interior.len(), 2, |i, j| ((i * 7 + j * 3) % 13) as f64 - 6.0);
        let mut y = x.clone();
        c.solve_in_place(y.as_mut());
        let kx = p.stiffness_times(y.as_ref());
        let e = (0..interior.len()).map(|i| (kx[(i, 0)] - x[(i, 0)]).powi(2)).sum::<f64>().sqrt()
            / (0..interior.len()).map(|i| x[(i, 0)].powi(2)).sum::<f64>().sqrt();
        println!("Cholesky solve residual |K K⁻¹x − x|/|x| = {e:e}");
        return;
    }
    let cb = sparse_craig_bampton(&k, &m, &boundary, ModeRequest::Count(30), &opts).unwrap();
    let r = &cb.report;
    println!("{}", serde_json::to_string_pretty(r).unwrap());
    println!(
        "Craig–Bampton {} boundary + {} modes: {:.1} s total (analysis {:.1}, Cholesky {:.1}, constraint modes {:.1}, Lanczos+verify {:.1}, projection {:.1}); L entries {:.0}M; peak RSS {}",
        r.n_boundary, r.n_modes, r.total_s, r.analysis_s, r.factor_s, r.constraint_modes_s, r.eigen_s, r.projection_s,
        r.nnz_factor as f64 / 1e6, gb(r.peak_rss_bytes)
    );
    let hz = cb.fixed_interface.hz();
    println!("fixed-interface f1..f6 [Hz]: {:?}", &hz[..6].iter().map(|f| (f * 10.0).round() / 10.0).collect::<Vec<_>>());
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let has = |s: &str| args.iter().any(|a| a == s);
    let which: Vec<&str> = match (has("17k"), has("200k")) {
        (true, false) => vec!["17k"],
        (false, true) => vec!["200k"],
        _ => vec!["17k", "200k"],
    };
    let kinds: Vec<&str> = match (has("tibia"), has("tube")) {
        (true, false) => vec!["tibia"],
        (false, true) => vec!["tube"],
        _ => vec!["tibia", "tube"],
    };
    if has("fill") {
        fill_bench(&kinds, &which);
    }
    if has("solve") {
        solve_bench(&kinds, &which);
        return;
    }
    if has("million") {
        million_bench();
    }
    if has("eigen") || args.is_empty() {
        let variants: Vec<&str> = if has("noscipy") {
            vec![]
        } else if has("mmd") {
            vec!["default", "mmd"]
        } else {
            vec!["default"]
        };
        eigen_bench(&kinds, &which, &variants);
    }
}
