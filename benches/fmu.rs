//! The FMU's cost through its C ABI against the same work in process, in one run:
//! ns per communication step (set 12 inputs, fmi2DoStep, get every output) via the libloading
//! driver vs `cosim::Slave` directly; and, when the test venv exists
//! (`target/python-venv`, made by `cargo test`), the wall time of a 1 s gait simulation at
//! h = 1 ms through fmpy against the in-process `simulate` of the same run.
//!
//! `cargo bench --bench fmu`

use std::hint::black_box;
use std::process::Command;
use std::time::Instant;

use tibiafmu::cosim::{Role, Slave, TibiaSlave};
use tibiafmu::fmi::LoadedFmu;
use tibiafmu::reduction::{reduce, ReductionSettings};

fn median_ns(reps: usize, steps: usize, mut f: impl FnMut(usize)) -> f64 {
    for k in 0..steps {
        f(k);
    }
    let mut v: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            for k in 0..steps {
                f(k);
            }
            t.elapsed().as_nanos() as f64 / steps as f64
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[reps / 2]
}

fn main() {
    let root = env!("CARGO_MANIFEST_DIR");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    assert!(Command::new(&cargo).args(["build", "--release", "-p", "tibiafmu-fmu"]).current_dir(root).status().unwrap().success());
    let target = std::path::Path::new(root).join("target/release");
    let s = tibiafmu::subject::default_subject();
    let rm = reduce(&s, &ReductionSettings::for_subject(&s)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let fmu_path = dir.path().join("tibia.fmu");
    tibiafmu::fmi::package(&rm.to_json(), &target.join("libtibiafmu_fmu.so"), &fmu_path).unwrap();

    let inputs: Vec<Vec<f64>> = (0..1000).map(|k| (0..12).map(|j| 500.0 * ((k * (j + 3)) as f64 * 0.01).sin()).collect()).collect();
    let mut slave = TibiaSlave::new(rm).unwrap();
    let outs: Vec<usize> = slave.variables().iter().enumerate().filter(|(_, v)| v.role == Role::Output).map(|(i, _)| i).collect();
    let in_process = median_ns(30, 1000, |k| {
        for (j, u) in inputs[k % 1000].iter().enumerate() {
            slave.set(j, *u).unwrap();
        }
        slave.do_step(1e-3).unwrap();
        for &o in &outs {
            black_box(slave.get(o).unwrap());
        }
    });

    // the same step with the 42 muscle ports (138 inputs, their attachment vectors in the basis)
    let mut settings = ReductionSettings::for_subject(&s);
    settings.muscles = tibiafmu::subject::muscle_ports(&s).unwrap();
    let muscle_rm = reduce(&s, &settings).unwrap();
    let (n_joint, n_muscle) = (slave.model().n_modes(), muscle_rm.n_modes());
    let mut muscle_slave = TibiaSlave::new(muscle_rm).unwrap();
    let n_in = muscle_slave.variables().iter().filter(|v| v.role == Role::Input).count();
    let muscle_outs: Vec<usize> =
        muscle_slave.variables().iter().enumerate().filter(|(_, v)| v.role == Role::Output).map(|(i, _)| i).collect();
    let muscle_inputs: Vec<Vec<f64>> =
        (0..1000).map(|k| (0..n_in).map(|j| 500.0 * ((k * (j + 3)) as f64 * 0.01).sin()).collect()).collect();
    let with_muscles = median_ns(30, 1000, |k| {
        for (j, u) in muscle_inputs[k % 1000].iter().enumerate() {
            muscle_slave.set(j, *u).unwrap();
        }
        muscle_slave.do_step(1e-3).unwrap();
        for &o in &muscle_outs {
            black_box(muscle_slave.get(o).unwrap());
        }
    });
    println!(
        "in process, per step: joint loads only ({n_joint} modal coordinates, 12 inputs) {in_process:.0} ns; with the muscle ports ({n_muscle}, {n_in} inputs) {with_muscles:.0} ns: {:.2}x",
        with_muscles / in_process
    );

    let fmu = LoadedFmu::open(&fmu_path).unwrap();
    let inst = fmu.instantiate("bench", false).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let in_vr: Vec<u32> = (0..12).collect();
    let out_vr: Vec<u32> = outs.iter().map(|&o| o as u32).collect();
    let mut y = vec![0.0; out_vr.len()];
    let mut t = 0.0;
    let abi = median_ns(30, 1000, |k| {
        inst.set_real(&in_vr, &inputs[k % 1000]).unwrap();
        inst.do_step(t, 1e-3).unwrap();
        t += 1e-3;
        inst.get_real(&out_vr, &mut y).unwrap();
        black_box(&y);
    });
    println!("per communication step (set 12 inputs, step h = 1 ms, get {} outputs), default reduced model:", out_vr.len());
    println!("  in process (cosim::Slave)        {in_process:>8.0} ns   1.00x");
    println!("  through the FMI C ABI (driver)   {abi:>8.0} ns   {:.2}x", abi / in_process);

    let python = std::path::Path::new(root).join("target/release/python-venv/bin/python");
    if !python.is_file() {
        println!("fmpy wall time: skipped (run `cargo test --release --workspace` once to create {})", python.display());
        return;
    }
    let loads = std::path::Path::new(root).join("examples/data/gait2392_walk_tibia_r_joint_loads.csv");
    let script = format!(
        "import time, numpy as np\nfrom fmpy import simulate_fmu\nraw=np.loadtxt(r'{}',delimiter=',',comments='#')\nnames=[f'{{p}}.{{q}}.{{a}}' for p in ('knee','ankle') for q in ('force','moment') for a in 'xyz']\nsig=np.zeros(raw.shape[0],dtype=[('time',float)]+[(n,float) for n in names])\nsig['time']=raw[:,0]\nfor i,n in enumerate(names): sig[n]=raw[:,1+i]\nbest=1e9\nfor _ in range(5):\n    t=time.perf_counter(); simulate_fmu(r'{}',start_time=0.5,stop_time=1.5,output_interval=1e-3,input=sig,output=['anteromedial_midshaft.principal_max']); best=min(best,time.perf_counter()-t)\nprint(best)\n",
        loads.display(),
        fmu_path.display()
    );
    let out = Command::new(&python).arg("-c").arg(&script).output().unwrap();
    let fmpy_s: f64 = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap_or(f64::NAN);
    let table = tibiafmu::runtime::LoadTable::from_file(
        &loads,
        tibiafmu::runtime::LoadFrame::OpensimTibia,
        &slave.variables()[..12].iter().map(|v| v.name.clone()).collect::<Vec<_>>(),
    )
    .unwrap();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        slave.reset().unwrap();
        let t0 = Instant::now();
        let mut u = vec![0.0; 12];
        for k in 0..1000 {
            table.at(0.5 + k as f64 * 1e-3, &mut u);
            for (j, v) in u.iter().enumerate() {
                slave.set(j, *v).unwrap();
            }
            slave.do_step(1e-3).unwrap();
            black_box(slave.get(outs[3]).unwrap());
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    println!("1 s of gait at h = 1 ms (1000 steps):");
    println!("  in process                       {:>8.2} ms   1x", best * 1e3);
    println!("  fmpy.simulate_fmu (best of 5)    {:>8.2} ms   {:.0}x", fmpy_s * 1e3, fmpy_s / best);
}
