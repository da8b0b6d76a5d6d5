//! Seed 001 runs 1-3 (tibia alone, pinned): the three-parameter-solid bone through the modal
//! and the unreduced complex solutions, and the seed's qualitative findings.

use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::viscoelastic::{seed_bone_law, sweep, DrivePoint, Frf, PinnedTibia};

fn setup(run: usize) -> (PinnedTibia, DrivePoint, usize) {
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let g = s.gauge("anteromedial_midshaft").unwrap();
    let c = m.sections[g.station].materials[0].unwrap().centroid;
    let (dx, dz) = (g.point[0] - c[0], g.point[1] - c[1]);
    let n = (dx * dx + dz * dz).sqrt();
    let p = DrivePoint { node: m.station_node(g.station), arm: g.point, direction: [dx / n, 0.0, dz / n] };
    (PinnedTibia::new(&m, &s.materials.values(), seed_bone_law(run).unwrap()).unwrap(), p, m.ndof())
}

fn modal(run: usize, f: &[f64]) -> Frf {
    let (t, p, n) = setup(run);
    t.modal(&p, n, f, 5000.0).unwrap()
}

#[test]
fn modal_matches_the_unreduced_complex_solve() {
    // Reduced vs unreduced within 1 % up to 1 kHz (the modal sum with the static
    // residual is exact to round-off here, since bone is the only viscoelastic material).
    let f = sweep(1000.0, 60);
    for run in 1..=3 {
        let (t, p, n) = setup(run);
        let (a, b) = (t.modal(&p, n, &f, 5000.0).unwrap(), t.full(&p, n, &f).unwrap());
        for (i, (x, y)) in a.complex.iter().zip(&b.complex).enumerate() {
            assert!((x - y).norm() <= 1e-2 * y.norm(), "run {run}, {} Hz: {x} vs {y}", f[i]);
        }
    }
}

#[test]
fn stiffer_bone_raises_frequencies_by_the_square_root_of_the_stiffness_ratio() {
    // Seed finding, run 1 -> 2 (E 17.2 -> 20.7 GPa): peak frequencies scale by √(E2/E1)
    // within 1 % (0.1 Hz sweep, undamped runs).
    let f = sweep(1000.0, 10_000);
    let (p1, p2) = (modal(1, &f).peaks, modal(2, &f).peaks);
    let e = |r| seed_bone_law(r).unwrap().standard_linear_solid().relaxed;
    let ratio = (e(2) / e(1)).sqrt();
    assert!(p1.len() >= 3 && p2.len() >= 3, "{p1:?} {p2:?}");
    for k in 0..3 {
        let r = p2[k].f_hz / p1[k].f_hz;
        assert!((r / ratio - 1.0).abs() < 0.01, "peak {k}: ratio {r} vs √(E2/E1) = {ratio}");
    }
}

#[test]
fn three_peaks_below_one_kilohertz_and_bone_damping_reshapes_them() {
    // Run 2: peaks A, B (first bending in the two planes, within 40 % of each other) and C
    // (second bending, 3-5x A) below 1 kHz, as the seed's experiment. Run 3 (B3 = 2e4/s):
    // damped bone lowers every peak and changes the ratio of the first two by more than 30 %
    // (measured: 0.91 -> 1.49; undamped peaks are sharp, hence the 0.5 Hz sweep).
    let f = sweep(1000.0, 2000);
    let (r2, r3) = (modal(2, &f), modal(3, &f));
    let p = &r2.peaks;
    assert!(p.len() >= 3, "{p:?}");
    assert!(p[1].f_hz / p[0].f_hz < 1.4, "A {} B {}", p[0].f_hz, p[1].f_hz);
    assert!((3.0..5.0).contains(&(p[2].f_hz / p[0].f_hz)), "C/A = {}", p[2].f_hz / p[0].f_hz);
    let q = &r3.peaks;
    assert!(q.len() >= 2);
    assert!(q[0].amplitude < p[0].amplitude && q[1].amplitude < p[1].amplitude);
    let (before, after) = (p[0].amplitude / p[1].amplitude, q[0].amplitude / q[1].amplitude);
    assert!(after / before > 1.3 || before / after > 1.3, "ratio of the first two peaks {before} -> {after}");
}

#[test]
fn time_domain_internal_variables_reproduce_the_frf() {
    // The relaxing-spring state space of run 3 (damped bone): its transfer function equals the
    // modal FRF up to the static residual of the truncated modes (absent from the time domain:
    // below 1 % of the peak response), and stepping it exactly (h = 20 µs,
    // first-order hold) with a sine at each sweep frequency around the first two peaks gives,
    // after the transient, the FRF's peak frequencies within 1 % and amplitudes within 3 %
    // (the bounds the leg FMU is held to in tests/fmu/leg.rs).
    use tibiafmu::runtime::Lti;
    let (t, p, n) = setup(3);
    let td = t.time_domain(&p, n, 5000.0).unwrap();
    let transfer = |lti: &Lti, w: f64| {
        let x = lti.frequency_response(w, 0).unwrap();
        let y: nalgebra::Complex<f64> = x.iter().zip(td.c.iter()).map(|(a, c)| a * *c).sum::<nalgebra::Complex<f64>>() + td.d;
        y
    };
    let f = sweep(1000.0, 100);
    // modal FRF without residual (cutoff 5 kHz): compare with a huge-cutoff-free version by
    // recomputing the sum directly from the transfer function
    let reference = t.modal(&p, n, &f, 5000.0).unwrap();
    let top = reference.accelerance.iter().cloned().fold(0.0, f64::max);
    for (i, fi) in f.iter().enumerate() {
        let y = transfer(&td.lti, 2.0 * std::f64::consts::PI * fi);
        assert!((y - reference.complex[i]).norm() <= 1e-2 * top, "{fi} Hz: {y} vs {}", reference.complex[i]);
    }
    // time domain around the peaks
    let h = 2e-5;
    let step = td.lti.discretise(h).unwrap();
    let fine = sweep(1000.0, 4000);
    let frf = t.full(&p, n, &fine.iter().copied().filter(|x| *x < 400.0).collect::<Vec<_>>()).unwrap();
    for pk in frf.peaks.iter().take(2) {
        let grid: Vec<f64> = (-8..=8).map(|k| pk.f_hz * (1.0 + 0.005 * k as f64)).collect();
        let amp: Vec<f64> = grid
            .iter()
            .map(|&fg| {
                let w = 2.0 * std::f64::consts::PI * fg;
                let mut x = nalgebra::DVector::zeros(td.c.len());
                let mut tmp = x.clone();
                let periods = (0.4 * fg).ceil(); // 0.4 s: > 10 decay times of the damped modes
                let steps = (periods / fg / h).round() as usize;
                let (mut re, mut im) = (0.0, 0.0);
                let window = (5.0 / fg / h).round() as usize; // last 5 periods
                for k in 0..steps {
                    let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
                    let (u0, u1) = (nalgebra::DVector::from_element(1, (w * t0).sin()), nalgebra::DVector::from_element(1, (w * t1).sin()));
                    step.step(&mut x, &u0, Some(&u1), &mut tmp);
                    if k + window >= steps {
                        let y = td.c.dot(&x) + td.d * u1[0];
                        re += y * (w * t1).sin();
                        im += y * (w * t1).cos();
                    }
                }
                2.0 * (re * re + im * im).sqrt() / window as f64
            })
            .collect();
        let best = (0..grid.len()).max_by(|&a, &b| amp[a].total_cmp(&amp[b])).unwrap();
        assert!((grid[best] / pk.f_hz - 1.0).abs() <= 0.01, "peak {} Hz found at {} Hz", pk.f_hz, grid[best]);
        assert!((amp[best] / pk.amplitude - 1.0).abs() <= 0.03, "peak {} Hz: amplitude {} vs FRF {}", pk.f_hz, amp[best], pk.amplitude);
    }
}

#[test]
fn strapped_sensor_model() {
    // Seed 001: the measured response depends on how the accelerometer is strapped on. The
    // closed-form mount (sensor mass on a contact spring/dashpot, reaction on the bone) equals
    // the unreduced solve with the sensor as an extra DOF (1e-8); a stiff light mount reads
    // the bone (within 0.5 % of the peak response); a soft strap adds the mount's own
    // resonance near √(k/m).
    use tibiafmu::viscoelastic::SensorMount;
    let (t, p, n) = setup(3);
    let f = sweep(1000.0, 40);
    let soft = SensorMount { mass: 0.01, stiffness: 0.01 * (2.0 * std::f64::consts::PI * 700.0f64).powi(2), damping: 2.0 };
    soft.validate().unwrap();
    let bare = t.full(&p, n, &f).unwrap();
    let formula = bare.through_mount(&soft);
    let coupled = t.full_with_mount(&p, n, &f, &soft).unwrap();
    for (i, (a, b)) in formula.complex.iter().zip(&coupled.complex).enumerate() {
        assert!((a - b).norm() <= 1e-8 * b.norm(), "{} Hz: {a} vs {b}", f[i]);
    }
    // 1 mg: the reading changes by about m·|A| (0.1 g would already change the peak by 0.8 %)
    let stiff = SensorMount { mass: 1e-6, stiffness: 1e10, damping: 0.0 };
    let top = bare.accelerance.iter().cloned().fold(0.0, f64::max);
    for (a, b) in bare.through_mount(&stiff).complex.iter().zip(&bare.complex) {
        assert!((a - b).norm() <= 5e-3 * top, "{a} vs {b}");
    }
    let fine = sweep(1000.0, 1000);
    let strapped = t.modal(&p, n, &fine, 5000.0).unwrap().through_mount(&soft);
    assert!(strapped.peaks.iter().any(|pk| (pk.f_hz - 700.0).abs() < 150.0), "{:?}", strapped.peaks);
    assert!(SensorMount { mass: 0.0, stiffness: 1.0, damping: 0.0 }.validate().is_err());
}

#[test]
fn elastic_supports_span_free_and_pinned() {
    // Independent limits: very stiff translational springs (bending rotations free) give the
    // pinned peaks, vanishing springs give the free-free tibia's bending frequencies from the
    // modal analysis (FML-1, FAP-1), both within 1 %; in between, elastic ends lower the
    // natural frequencies below the pinned ones (seed run 6's finding for the leg).
    use tibiafmu::beam::free_free;
    use tibiafmu::viscoelastic::Supports;
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let v = s.materials.values();
    let (_, p, n) = setup(2);
    let law = seed_bone_law(2).unwrap();
    let f: Vec<f64> = (1..=300).map(|i| 150.0 + 1.5 * i as f64).collect(); // 151.5..600 Hz, 1.5 Hz < 1 % of the peaks
    let peaks = |sup: Supports| PinnedTibia::supported(&m, &v, law, sup).unwrap().full(&p, n, &f).unwrap().peaks;
    let pinned = PinnedTibia::new(&m, &v, law).unwrap().full(&p, n, &f).unwrap().peaks;
    let stiff = peaks(Supports::Elastic { translational: 1e13, rotational: 0.0 });
    for (a, b) in stiff.iter().zip(&pinned).take(2) {
        assert!((a.f_hz / b.f_hz - 1.0).abs() < 0.01, "stiff springs {} vs pinned {}", a.f_hz, b.f_hz);
    }
    let soft = peaks(Supports::Elastic { translational: 1.0, rotational: 0.0 });
    // free-free frequencies of the same bone at the run's modulus
    let e_r = law.standard_linear_solid().relaxed;
    let vv = tibiafmu::material::MaterialValues { e: [e_r, v.e[1] * e_r / v.e[0]], rho: v.rho };
    let ff = free_free(&m, &vv).unwrap();
    for (k, label) in ["FML-1", "FAP-1"].iter().enumerate() {
        let want = ff.by_label(label).unwrap().f_hz;
        assert!((soft[k].f_hz / want - 1.0).abs() < 0.01, "{label}: soft springs {} vs free-free {want}", soft[k].f_hz);
    }
    let mid = peaks(Supports::Elastic { translational: 2e6, rotational: 0.0 });
    assert!(mid[0].f_hz < pinned[0].f_hz && mid[1].f_hz < pinned[1].f_hz, "{mid:?} vs {pinned:?}");
    // the modal shortcut refuses springs (not exact), the full solve takes them
    let el = PinnedTibia::supported(&m, &v, law, Supports::Elastic { translational: 1e6, rotational: 10.0 }).unwrap();
    assert!(el.modal(&p, n, &f, 5000.0).is_err());
    assert!(PinnedTibia::supported(&m, &v, law, Supports::Elastic { translational: -1.0, rotational: 0.0 }).is_err());
}
