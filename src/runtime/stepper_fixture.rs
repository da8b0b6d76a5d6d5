//! The tibia-like modal system shared by the stepper's unit tests and its bench
//! (`benches/stepper.rs` includes this file by path): 6 rigid-body modes and 22 elastic ones
//! at 400–5000 Hz (geometric), ζ = 0.02, 12 inputs, pseudo-random input matrix. It names no
//! crate item, so it compiles the same inside the library and in the bench.

/// Inputs of the tibia-like system (two ports × 6 load components).
pub const INPUTS: usize = 12;

/// Deterministic pseudo-random numbers in [-1, 1).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// `(ω, ζ, input)` of the tibia-like system, `input` row-major (modes × [`INPUTS`]), for
/// `ModalSystem::new(ω, ζ, input, INPUTS)`.
pub fn tibia_like_modes() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut omega = vec![0.0; 6];
    let mut zeta = vec![0.0; 6];
    for k in 0..22 {
        let f = 400.0 * (5000.0f64 / 400.0).powf(k as f64 / 21.0);
        omega.push(2.0 * std::f64::consts::PI * f);
        zeta.push(0.02);
    }
    let mut rng = Lcg(42);
    let input = (0..omega.len() * INPUTS).map(|_| rng.next()).collect();
    (omega, zeta, input)
}
