//! Instantiates and frees an FMU many times through the C ABI, with a few steps each and FMU
//! states left for fmi2FreeInstance to free: run it under valgrind to check that nothing
//! leaks (tests/fmu/leaks.rs does).
//!
//! `cargo run --release --example instantiate_cycles -- tibia.fmu 1000` (an `.fmu` or the
//! directory it was unpacked into: the leak test passes a directory, so that the zip reader,
//! which is not under test, stays out of the process valgrind watches).

use tibiafmu::fmi::LoadedFmu;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = std::path::PathBuf::from(args.next().expect("usage: instantiate_cycles FMU|DIR [CYCLES]"));
    let cycles: usize = args.next().map_or(1000, |n| n.parse().expect("cycles"));
    let fmu = if path.is_dir() { LoadedFmu::open_dir(&path) } else { LoadedFmu::open(&path) }.expect("FMU loads");
    let fy = fmu.vr("knee.force.y").unwrap();
    for k in 0..cycles {
        let i = fmu.instantiate(&format!("cycle{k}"), k % 2 == 0).expect("instantiate");
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i.set_real(&[fy], &[-1000.0]).unwrap();
        i.do_step(0.0, 1e-3).unwrap();
        let s = i.get_state().unwrap();
        i.free_state(s).unwrap();
        // states the master never frees (one got, one deserialised): fmi2FreeInstance frees them
        let kept = i.get_state().unwrap();
        let bytes = i.serialize_state(&kept).unwrap();
        i.deserialize_state(&bytes).unwrap();
        if k % 100 == 0 {
            // an error path too: a NaN input, then a state taken in the error state
            let _ = i.set_real(&[fy], &[f64::NAN]);
            let _ = i.get_state();
        }
    }
    println!("{cycles} instantiate/free cycles done");
}
