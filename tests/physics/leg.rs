//! Seed 001's viscoelastic leg (runs 4-8): the reduced model against the unreduced banded
//! complex solve, mesh convergence, the seed's qualitative findings, the strapped sensor.

use nalgebra::{Complex, DMatrix};
use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::leg::{coefficients, LegModel, Parts};
use tibiafmu::leg::{LegMesh, MeshDensity};
use tibiafmu::leg::{LegTest, SensorSite};
use tibiafmu::viscoelastic::{seed_run, LegRun};
use tibiafmu::viscoelastic::{sweep, Frf, Peak, SensorMount};

fn subject() -> tibiafmu::subject::Subject {
    tibiafmu::subject::default_subject()
}

fn run(n: usize) -> LegRun {
    seed_run(n).unwrap()
}

fn full(n: usize, f: &[f64]) -> Frf {
    let r = run(n);
    LegTest::for_run(&subject(), MeshDensity::SEED, &r).unwrap().full(&r, SensorSite::Bone, None, f).unwrap()
}

/// Peaks above `frac` of the largest response.
fn significant(frf: &Frf, frac: f64) -> Vec<Peak> {
    let amax = frf.accelerance.iter().cloned().fold(0.0, f64::max);
    frf.peaks.iter().copied().filter(|p| p.amplitude >= frac * amax).collect()
}

/// Half-power (−3 dB) width of the largest peak [Hz], linear interpolation between points.
fn half_power_width(frf: &Frf) -> f64 {
    let a = &frf.accelerance;
    let f = &frf.f_hz;
    let i = (0..a.len()).max_by(|&x, &y| a[x].total_cmp(&a[y])).unwrap();
    let h = a[i] / 2f64.sqrt();
    let mut lo = i;
    while lo > 0 && a[lo] > h {
        lo -= 1;
    }
    let mut hi = i;
    while hi + 1 < a.len() && a[hi] > h {
        hi += 1;
    }
    let cross = |j: usize, k: usize| f[j] + (h - a[j]) * (f[k] - f[j]) / (a[k] - a[j]);
    cross(hi, hi - 1) - cross(lo, lo + 1)
}

#[test]
fn seed_mesh_counts() {
    // Seed 001: 11 sections, 15 hexahedra per segment (14 soft tissue + 1 ligament), 4 DOF
    // per bone node. Our grid has 7 tie-ins + 14 free flesh nodes per section (the seed's 23
    // flesh nodes are not reconstructible, see leg_mesh), so 11 x (2 x 4 + 14 x 3) = 550 DOF,
    // 542 with the 8 end translations pinned.
    let s = subject();
    let bm = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let mesh = LegMesh::build(&s, &bm, s.leg.as_ref().unwrap(), MeshDensity::SEED).unwrap();
    assert_eq!(mesh.y.len(), 11);
    assert_eq!(mesh.hexes.len(), 10 * 15);
    assert_eq!(MeshDensity::SEED.hexes_per_segment(), 15);
    assert_eq!(mesh.hexes.iter().filter(|h| h.tissue == tibiafmu::leg::Tissue::Ligament).count(), 10);
    let [(v_soft, m_soft), (_, m_lig)] = mesh.tissue_mass();
    // a 360 mm shank of 64-104 mm sections: 1.5-3 litres of flesh
    assert!((1.5e-3..3e-3).contains(&v_soft), "{v_soft}");
    assert!(m_lig > 0.0 && m_lig < 0.05 * m_soft);
    let m = LegModel::build(mesh, Parts::Leg, false).unwrap();
    assert_eq!(m.ndof(), 550);
    // the mass array carries the flesh, both bones and the marrow: unit translation
    let total = m.total_mass();
    let tibia = bm.total_mass(&s.materials.values());
    assert!(total > tibia + m_soft * 0.99 && total < tibia + m_soft + m_lig + 0.2, "{total} vs tibia {tibia} + flesh {m_soft}");
    // B-parameter changes only change scalars: the same arrays serve every run
    for g in 0..8 {
        let c = coefficients(&run(8), Complex::new(0.0, 1000.0))[g];
        assert!(c.is_finite());
    }
}

#[test]
fn reduced_matches_unreduced_to_one_percent() {
    // Reduced vs unreduced complex FRF within 1 % up to 1 kHz. The basis is trained
    // once per end condition (every 5 Hz on the seed's laws) and checked on a sweep whose
    // points are all off the training grid (f = 1.3 + 4k Hz): everywhere within 1 % of the
    // peak response, and within 1 % pointwise above 100 Hz (below, the accelerance is 0.1-1 %
    // of the peak and its error a larger share of itself). Peak frequencies and amplitudes
    // agree to 1 %.
    let s = subject();
    let f: Vec<f64> = (0..250).map(|k| 1.3 + 4.0 * k as f64).collect();
    for pinned in [true, false] {
        let runs: Vec<usize> = if pinned { vec![4, 5, 7] } else { vec![6, 8] };
        let test = LegTest::for_run(&s, MeshDensity::SEED, &run(runs[0])).unwrap();
        let red = test.reduced(&Default::default(), SensorSite::Bone).unwrap();
        assert!(red.size() < test.model.ndof() / 2, "{} of {}", red.size(), test.model.ndof());
        let mut held_out = run(runs[0]);
        // a law the basis never saw: flesh relaxing at 2e4/s, ligament 30x the loose one
        let mut fl = held_out.flesh.unwrap();
        fl.b3 = 2e4;
        let mut lg = held_out.ligament.unwrap();
        lg.b1 *= 30.0;
        lg.b2 *= 30.0;
        lg.b4 *= 30.0;
        held_out.flesh = Some(fl);
        held_out.ligament = Some(lg);
        let mut laws: Vec<(String, LegRun)> = runs.iter().map(|&n| (format!("run {n}"), run(n))).collect();
        laws.push(("held-out law".into(), held_out));
        for (name, law) in laws {
            let a = red.frf(&law, &test.drive, &test.drive, None, &f).unwrap();
            let b = test.full(&law, SensorSite::Bone, None, &f).unwrap();
            let amax = b.accelerance.iter().cloned().fold(0.0, f64::max);
            for i in 0..f.len() {
                let e = (a.complex[i] - b.complex[i]).norm();
                assert!(e <= 1e-2 * amax, "{name}, {} Hz: {} vs {} (peak {amax})", f[i], a.complex[i], b.complex[i]);
                if f[i] > 100.0 {
                    assert!(e <= 1e-2 * b.accelerance[i], "{name}, {} Hz: {} vs {}", f[i], a.complex[i], b.complex[i]);
                }
            }
            let (pa, pb) = (significant(&a, 0.02), significant(&b, 0.02));
            assert_eq!(pa.len(), pb.len(), "{name}: {pa:?} vs {pb:?}");
            for (x, y) in pa.iter().zip(&pb) {
                assert!((x.f_hz - y.f_hz).abs() < 1e-9 && (x.amplitude / y.amplitude - 1.0).abs() < 1e-2, "{name}: {x:?} vs {y:?}");
            }
        }
    }
}

/// First leg peak near 190 Hz (run 4) by golden-section search, and |A| at 300 Hz.
fn refinement_level(d: MeshDensity) -> (f64, f64) {
    let r = run(4);
    let t = LegTest::for_run(&subject(), d, &r).unwrap();
    let a = |x: f64| t.full(&r, SensorSite::Bone, None, &[x]).unwrap().accelerance[0];
    let (mut lo, mut hi) = (150.0, 225.0);
    let g = 0.618_034;
    for _ in 0..16 {
        let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if a(x1) > a(x2) {
            hi = x2
        } else {
            lo = x1
        }
    }
    (0.5 * (lo + hi), a(300.0))
}

#[test]
fn mesh_refinement_converges_along_and_around() {
    // Stations 11 -> 21 -> 41 and tie-ins 7 -> 14 -> 28 (two flesh rings): the first peak and
    // |A(300 Hz)| change less at each refinement (Cauchy ratio < 0.5), the finest change is
    // below 0.5 % for the peak and 1.5 % for |A| (measured: peak 193.70 / 193.59 / 193.61 Hz
    // along, 193.70 / 191.33 / 190.93 Hz around; |A| 10.46 / 9.87 / 9.77 around). Radial refinement (rings) converges slowly, see the README: the relaxed
    // flesh's shear wavelength at 200 Hz is about 2 mm.
    let along: Vec<(f64, f64)> =
        [11, 21, 41].iter().map(|&s| refinement_level(MeshDensity { stations: s, around: 7, layers: 2 })).collect();
    let around: Vec<(f64, f64)> =
        [7, 14, 28].iter().map(|&a| refinement_level(MeshDensity { stations: 11, around: a, layers: 2 })).collect();
    for (name, l) in [("along", &along), ("around", &around)] {
        for q in 0..2 {
            let v = |i: usize| if q == 0 { l[i].0 } else { l[i].1 };
            let (d1, d2) = ((v(1) - v(0)).abs(), (v(2) - v(1)).abs());
            assert!(d2 < 0.5 * d1 || d2 < 1e-3 * v(2), "{name} q{q}: {:?}", l);
            // peak within 0.5 %, |A(300 Hz)| within 1.5 % (measured 1.07 % around)
            assert!(d2 < [5e-3, 1.5e-2][q] * v(2).abs(), "{name} q{q}: {:?}", l);
        }
    }
}

/// Modes of the undamped leg (relaxed moduli) in a band with the tibia's share of the
/// kinetic energy.
fn tibia_modes(n: usize, band: (f64, f64)) -> Vec<(f64, f64)> {
    let r = run(n);
    let t = LegTest::for_run(&subject(), MeshDensity::SEED, &r).unwrap();
    let m = &t.model;
    let c = coefficients(&r, Complex::new(0.0, 1e-6));
    let a = m.arrays.all();
    let mut k = DMatrix::zeros(m.ndof(), m.ndof());
    for g in 1..8 {
        k += a[g].to_dense() * c[g].re;
    }
    let mm = a[0].to_dense();
    let e = tibiafmu::linalg::generalized_symmetric(&k, &mm).unwrap();
    let mut out = vec![];
    for i in 0..e.values.len() {
        let f = e.values[i].max(0.0).sqrt() / std::f64::consts::TAU;
        if f < band.0 || f > band.1 {
            continue;
        }
        let v = e.vectors.column(i);
        let mv = &mm * v;
        let tib: f64 = m.free.iter().enumerate().filter(|(_, &d)| d % m.per_station < 4).map(|(k, _)| v[k] * mv[k]).sum();
        out.push((f, tib));
    }
    out
}

#[test]
fn seed_findings() {
    // Each of seed 001's findings as a check on peaks (0-1 kHz, 2.5 Hz sweep, drive-point
    // accelerance at the anteromedial midshaft unless stated).
    let f = sweep(1000.0, 400);
    let s = subject();
    // run 3, the same 8-DOF tibia without fibula and flesh
    let r3 = run(3);
    let bm = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let mesh = LegMesh::build(&s, &bm, s.leg.as_ref().unwrap(), MeshDensity::SEED).unwrap();
    let t4 = LegTest::for_run(&s, MeshDensity::SEED, &run(4)).unwrap();
    let tib = LegModel::build(mesh, Parts::TibiaOnly, true).unwrap();
    let b = tib.tibia_point(t4.station, t4.direction);
    let p3 = significant(&tib.full_frf(&r3, &b, &b, None, &f).unwrap(), 0.05);
    let a4 = full(4, &f);
    let p4 = significant(&a4, 0.05);

    // run 4: undamped flesh mainly lowers the natural frequencies (added mass): the same
    // number of peaks, each at least 5 % lower (measured 230 -> 194, 294 -> 246 Hz)
    assert_eq!(p3.len(), 2, "{p3:?}");
    assert_eq!(p4.len(), p3.len(), "{p4:?}");
    for (a, b) in p3.iter().zip(&p4) {
        assert!(b.f_hz < 0.95 * a.f_hz, "run 3 {a:?} run 4 {b:?}");
    }

    // run 5: the tight ligament couples the fibula and adds a third mode with tibia motion to
    // the first-bending group (100-400 Hz, tibia share of kinetic energy > 10 %); a drive
    // along the medio-lateral line (toward the fibula) shows it as a third peak there
    let group = |n: usize| tibia_modes(n, (100.0, 400.0)).into_iter().filter(|m| m.1 > 0.1).collect::<Vec<_>>();
    let (g4, g5) = (group(4), group(5));
    assert_eq!(g4.len(), 2, "{g4:?}");
    assert_eq!(g5.len(), 3, "{g5:?}");
    let ml = |n: usize| {
        let r = run(n);
        let t = LegTest::for_run(&s, MeshDensity::SEED, &r).unwrap();
        let b = t.model.tibia_point(t.station, [0.0, 1.0]);
        let a = t.model.full_frf(&r, &b, &b, None, &f).unwrap();
        significant(&a, 0.05).into_iter().filter(|p| (140.0..400.0).contains(&p.f_hz)).count()
    };
    assert_eq!(ml(4), 1);
    assert_eq!(ml(5), 3);

    // run 6: elastic ends lower the second natural frequency (rigid-body motion of the shank
    // on its supports enters the band; measured 246 -> 126 Hz)
    let p6 = significant(&full(6, &f), 0.05);
    assert!(p6.len() >= 2 && p6[1].f_hz < 0.9 * p4[1].f_hz, "{p6:?} vs {p4:?}");

    // run 7: damped flesh lowers the first bending peak relative to the second (measured
    // A1/A2 1.52 -> 0.84) and broadens the peaks (half-power width of the largest > 5x)
    let a7 = full(7, &f);
    let p7 = significant(&a7, 0.05);
    assert!(p7.len() >= 2, "{p7:?}");
    let ratio = |p: &[Peak]| p[0].amplitude / p[1].amplitude;
    assert!(ratio(&p7) < 0.75 * ratio(&p4), "{} vs {}", ratio(&p7), ratio(&p4));
    let (w4, w7) = (half_power_width(&a4), half_power_width(&a7));
    assert!(w7 > 5.0 * w4, "{w7} vs {w4} Hz");

    // run 8: three peaks A, B, C below 1 kHz, each at least a quarter of the largest, C at
    // least twice B (second bending; measured 103, 241, 615 Hz)
    let p8 = significant(&full(8, &f), 0.25);
    assert_eq!(p8.len(), 3, "{p8:?}");
    assert!(p8[2].f_hz > 2.0 * p8[1].f_hz && p8[1].f_hz > p8[0].f_hz, "{p8:?}");
}

#[test]
fn mounted_sensor_over_flesh() {
    // The strapped sensor as a rank-one update: (1) at the bone drive point it equals the
    // closed form of SensorMount::apply to 1e-9; (2) with a very stiff contact it reads the
    // bare point; (3) over the skin the unreduced and reduced solutions agree to 1 % of the
    // peak, and the skin reading of run 7 differs from the bone's (the flesh between).
    let s = subject();
    let r = run(7);
    let t = LegTest::for_run(&s, MeshDensity::SEED, &r).unwrap();
    let f = sweep(1000.0, 40);
    let mount = SensorMount { mass: 0.01, stiffness: 2e5, damping: 5.0 };
    let bare = t.full(&r, SensorSite::Bone, None, &f).unwrap();
    let m = t.full(&r, SensorSite::Bone, Some(&mount), &f).unwrap();
    let closed = mount.apply(&f, &bare.complex);
    for i in 0..f.len() {
        assert!((m.complex[i] - closed[i]).norm() <= 1e-9 * closed[i].norm().max(1e-12), "{} Hz: {} vs {}", f[i], m.complex[i], closed[i]);
    }
    let stiff = SensorMount { mass: 1e-6, stiffness: 1e12, damping: 0.0 };
    let st = t.full(&r, SensorSite::Bone, Some(&stiff), &f).unwrap();
    for i in 0..f.len() {
        assert!((st.complex[i] - bare.complex[i]).norm() <= 1e-4 * bare.complex[i].norm());
    }
    let skin = t.full(&r, SensorSite::Skin, Some(&mount), &f).unwrap();
    let red = t.reduced(&Default::default(), SensorSite::Skin).unwrap();
    let rs = red.frf(&r, &t.drive, &t.sensor(SensorSite::Skin).unwrap(), Some(&mount), &f).unwrap();
    let amax = skin.accelerance.iter().cloned().fold(0.0, f64::max);
    for i in 0..f.len() {
        assert!((rs.complex[i] - skin.complex[i]).norm() <= 1e-2 * amax, "{} Hz", f[i]);
    }
    let diff = (0..f.len()).map(|i| (skin.complex[i] - m.complex[i]).norm()).fold(0.0, f64::max);
    assert!(diff > 0.05 * amax, "skin and bone readings should differ: {diff} vs {amax}");
}

#[test]
fn time_domain_internal_variables_reproduce_the_frf() {
    // Run 7 (damped bone, flesh and ligament: three relaxing parts) on a reduced basis trained
    // on run 7 alone (every 10 Hz). (1) The state space with internal variables has exactly
    // the reduced FRF as transfer function (1e-6 relative). (2) Stepped exactly (h = 20 µs,
    // first-order hold) with a sine at five frequencies across the main peak, the steady-state
    // amplitude (least-squares fit over the last 50 ms of 150 ms) matches |A| within 3 % and
    // the parabola through the five amplitudes peaks within 1 % of the frequency-domain one.
    use tibiafmu::leg::LegStateSpace;
    use tibiafmu::leg::{ReducedLeg, ReductionSettings};
    let r = run(7);
    let t = LegTest::for_run(&subject(), MeshDensity::SEED, &r).unwrap();
    let settings = ReductionSettings { frequencies: (0..=60).map(|i| 20.0 * i as f64).collect(), tolerance: 1e-6 };
    let red = ReducedLeg::build(&t.model, &[r], std::slice::from_ref(&t.drive), &settings).unwrap();
    let ss = LegStateSpace::new(&red, &r, std::slice::from_ref(&t.drive), std::slice::from_ref(&t.drive)).unwrap();
    eprintln!("run 7 time domain: {} reduced coordinates, {} states", red.size(), ss.lti.a.nrows());
    let probe = [50.0, 180.0, 243.0, 400.0, 900.0];
    let fd = red.frf(&r, &t.drive, &t.drive, None, &probe).unwrap();
    for (i, &f) in probe.iter().enumerate() {
        let w = std::f64::consts::TAU * f;
        let x = ss.lti.frequency_response(w, 0).unwrap();
        let y: Complex<f64> = (0..x.len()).map(|k| x[k] * ss.c[(0, k)]).sum::<Complex<f64>>() + ss.d[(0, 0)];
        assert!((y - fd.complex[i]).norm() < 1e-6 * fd.complex[i].norm(), "{f} Hz: {y} vs {}", fd.complex[i]);
    }
    // main peak of the reduced FRF
    let fine = sweep(1000.0, 1000);
    let a = red.frf(&r, &t.drive, &t.drive, None, &fine).unwrap();
    let top = significant(&a, 0.999)[0].f_hz;
    let freqs: Vec<f64> = (-2..=2).map(|k| top * (1.0 + 0.05 * k as f64)).collect();
    let h = 2e-5;
    let step = ss.lti.discretise(h).unwrap();
    let n = ss.lti.a.nrows();
    let amp_td: Vec<f64> = freqs
        .iter()
        .map(|&f| {
            let w = std::f64::consts::TAU * f;
            let (mut x, mut tmp) = (nalgebra::DVector::zeros(n), nalgebra::DVector::zeros(n));
            let steps = (0.15 / h) as usize;
            let (mut ss_, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for k in 0..steps {
                let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
                let (u0, u1) = (nalgebra::DVector::from_element(1, (w * t0).sin()), nalgebra::DVector::from_element(1, (w * t1).sin()));
                step.step(&mut x, &u0, Some(&u1), &mut tmp);
                if t1 > 0.1 {
                    let y = (ss.c.row(0) * &x)[0] + ss.d[(0, 0)] * u1[0];
                    let (s, c) = (w * t1).sin_cos();
                    ss_ += s * s;
                    sc += s * c;
                    cc += c * c;
                    ys += y * s;
                    yc += y * c;
                }
            }
            let det = ss_ * cc - sc * sc;
            let (p, q) = ((ys * cc - yc * sc) / det, (yc * ss_ - ys * sc) / det);
            (p * p + q * q).sqrt()
        })
        .collect();
    let amp_fd = red.frf(&r, &t.drive, &t.drive, None, &freqs).unwrap().accelerance;
    for i in 0..freqs.len() {
        assert!((amp_td[i] / amp_fd[i] - 1.0).abs() < 0.03, "{} Hz: time domain {} vs FRF {}", freqs[i], amp_td[i], amp_fd[i]);
    }
    let vertex = |a: &[f64]| {
        // parabola through the three largest around the middle, in frequency
        let i = (1..a.len() - 1).max_by(|&x, &y| a[x].total_cmp(&a[y])).unwrap();
        let (y0, y1, y2) = (a[i - 1], a[i], a[i + 1]);
        let d = 0.05 * top;
        freqs[i] + 0.5 * d * (y0 - y2) / (y0 - 2.0 * y1 + y2)
    };
    let (ft, ff) = (vertex(&amp_td), vertex(&amp_fd));
    assert!((ft / ff - 1.0).abs() < 0.01, "peak {ft} vs {ff} Hz");
}

#[test]
fn gauge_strain_under_a_static_midspan_load() {
    // Tibia alone on pinned ends (41 stations), a static force F along d at the midshaft: the
    // bending moment there is F L/4 whatever the stiffness varies (statically determinate), so
    // the axial strain at the gauge is a·I⁻¹d F L/(4E) with the section's second-moment tensor
    // I and the gauge's arm a. Hermite elements with linearly varying I are within 1 % of it.
    let s = subject();
    let bm = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let mesh = LegMesh::build(&s, &bm, s.leg.as_ref().unwrap(), MeshDensity { stations: 41, around: 7, layers: 2 }).unwrap();
    let tib = LegModel::build(mesh, Parts::TibiaOnly, true).unwrap();
    let g = s.gauge("anteromedial_midshaft").unwrap();
    let j = 20;
    assert!((tib.mesh.y[j] - s.stations[g.station].y).abs() < 1e-12);
    let sec = tib.mesh.tibia[j];
    let d = [0.6, -0.8];
    let e = 20e9;
    let k = tib.arrays.bone.to_dense() * e;
    let u = k.cholesky().unwrap().solve(&tib.tibia_point(j, d));
    let eps = tib.tibia_axial_strain(j, g.point).dot(&u);
    let (ixx, izz, ixz) = (sec.i[0], sec.i[1], sec.i[2]);
    let det = ixx * izz - ixz * ixz;
    let id = [(izz * d[0] - ixz * d[1]) / det, (ixx * d[1] - ixz * d[0]) / det];
    let arm = [g.point[0] - sec.centroid[0], g.point[1] - sec.centroid[1]];
    let l = tib.mesh.y[40] - tib.mesh.y[0];
    let expected = (arm[0] * id[0] + arm[1] * id[1]) * l / 4.0 / e;
    assert!((eps / expected - 1.0).abs() < 0.01, "{eps:e} vs {expected:e}");
}

#[test]
fn the_modal_sweep_equals_the_dense_reduced_sweep_and_its_peaks() {
    // Run 7 (pinned, three relaxing parts) and run 8 (elastic supports) on bases trained on
    // each run alone: the sum over the state space's modes against the dense r × r complex
    // solve per frequency, on the bench's 1000-point sweep, bare and through a strapped
    // sensor: every value within 1e-8 of the peak, the same local maxima at the same
    // frequencies with amplitudes within 1e-8.
    use tibiafmu::leg::{LegModalResponse, ReducedLeg, ReductionSettings};
    let settings = ReductionSettings { frequencies: (0..=60).map(|i| 20.0 * i as f64).collect(), tolerance: 1e-6 };
    let f = sweep(1000.0, 1000);
    let mount = SensorMount { mass: 0.01, stiffness: 2e5, damping: 5.0 };
    for n in [7, 8] {
        let r = run(n);
        let t = LegTest::for_run(&subject(), MeshDensity::SEED, &r).unwrap();
        let red = ReducedLeg::build(&t.model, &[r], std::slice::from_ref(&t.drive), &settings).unwrap();
        let modal = LegModalResponse::new(&red, &r, &t.drive, &t.drive).unwrap();
        eprintln!("run {n}: {} coordinates, {} states, κ₁ {:.3e}", red.size(), modal.form.states(), modal.form.condition);
        for m in [None, Some(&mount)] {
            let dense = red.frf(&r, &t.drive, &t.drive, m, &f).unwrap();
            let fast = modal.frf(m, &f).unwrap();
            let amax = dense.accelerance.iter().cloned().fold(0.0, f64::max);
            let err = dense.complex.iter().zip(&fast.complex).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            assert!(err <= 1e-8 * amax, "run {n} mount {m:?}: {:e} of the peak", err / amax);
            assert_eq!(dense.peaks.len(), fast.peaks.len(), "run {n}");
            assert!(!dense.peaks.is_empty());
            for (a, b) in dense.peaks.iter().zip(&fast.peaks) {
                assert_eq!(a.f_hz, b.f_hz, "run {n}");
                assert!((a.amplitude - b.amplitude).abs() <= 1e-8 * a.amplitude, "run {n} at {} Hz", a.f_hz);
            }
        }
        // the library entry point gives the same
        let via = red.modal_frf(&r, &t.drive, &t.drive, None, &f[..5]).unwrap();
        assert_eq!(via.complex, modal.frf(None, &f[..5]).unwrap().complex);
    }
}
