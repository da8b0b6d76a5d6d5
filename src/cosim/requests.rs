//! What a master asks of a slave in one call, over lists of value references, with the
//! promises every slave keeps whichever model is inside: several values are set all or
//! nothing (every one checked before any is set), every value reference is checked even where
//! nothing is computed with it (no known inputs: still the unknowns must exist), and no number
//! handed back is NaN or infinite ([`SlaveError::NotFiniteResult`]).

use crate::cosim::{check_input_derivative, check_set, check_set_boolean, real, Role, Slave, SlaveError};

fn not_finite(slave: &dyn Slave, vr: usize, x: f64) -> SlaveError {
    SlaveError::NotFiniteResult(slave.variables()[vr].name.clone(), x)
}

/// Sets Real inputs or parameters, all or nothing.
pub fn set_reals(slave: &mut dyn Slave, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
    let initialized = slave.is_initialized();
    for (&r, &v) in vrs.iter().zip(values) {
        check_set(slave.variables(), r as usize, v, initialized)?;
    }
    for (&r, &v) in vrs.iter().zip(values) {
        slave.set(r as usize, v)?;
    }
    Ok(())
}

/// Reads Real variables; refuses a value that is not finite.
pub fn get_reals(slave: &mut dyn Slave, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
    for (&r, v) in vrs.iter().zip(values.iter_mut()) {
        let x = slave.get(r as usize)?;
        if !x.is_finite() {
            return Err(not_finite(slave, r as usize, x));
        }
        *v = x;
    }
    Ok(())
}

/// Sets Boolean parameters, all or nothing.
pub fn set_booleans(slave: &mut dyn Slave, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError> {
    let initialized = slave.is_initialized();
    for &r in vrs {
        check_set_boolean(slave.variables(), r as usize, initialized)?;
    }
    for (&r, &v) in vrs.iter().zip(values) {
        slave.set_boolean(r as usize, v)?;
    }
    Ok(())
}

/// Reads Boolean variables.
pub fn get_booleans(slave: &mut dyn Slave, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
    for (&r, v) in vrs.iter().zip(values.iter_mut()) {
        *v = slave.get_boolean(r as usize)?;
    }
    Ok(())
}

/// Sets input slopes (order 1) for the next step, all or nothing.
pub fn set_input_derivatives(slave: &mut dyn Slave, vrs: &[u32], orders: &[i32], values: &[f64]) -> Result<(), SlaveError> {
    for ((&r, &o), &v) in vrs.iter().zip(orders).zip(values) {
        check_input_derivative(slave.variables(), r as usize, o, v)?;
    }
    for ((&r, &o), &v) in vrs.iter().zip(orders).zip(values) {
        slave.set_input_derivative(r as usize, o, v)?;
    }
    Ok(())
}

/// d/dt of outputs now; refuses a value that is not finite.
pub fn output_derivatives(slave: &mut dyn Slave, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
    for (&r, v) in vrs.iter().zip(values.iter_mut()) {
        let x = slave.output_derivative(r as usize)?;
        if !x.is_finite() {
            return Err(not_finite(slave, r as usize, x));
        }
        *v = x;
    }
    Ok(())
}

/// `dv_unknown = Σ_k ∂unknown/∂known_k · dv_known_k` at constant state: every unknown a Real,
/// every known a Real input with a finite seed, checked before anything is summed.
pub fn directional_derivatives(
    slave: &mut dyn Slave,
    unknowns: &[u32],
    knowns: &[u32],
    dv_known: &[f64],
    dv_unknown: &mut [f64],
) -> Result<(), SlaveError> {
    let vars = slave.variables();
    for &u in unknowns {
        real(vars, u as usize)?;
    }
    for (&k, &dv) in knowns.iter().zip(dv_known) {
        let var = real(vars, k as usize)?;
        if var.role != Role::Input {
            return Err(SlaveError::NotAnInput(var.name.clone()));
        }
        if !dv.is_finite() {
            return Err(SlaveError::NotFinite(var.name.clone(), dv));
        }
    }
    for (&u, d) in unknowns.iter().zip(dv_unknown.iter_mut()) {
        let mut sum = 0.0;
        for (&k, &dv) in knowns.iter().zip(dv_known) {
            sum += slave.directional_derivative(u as usize, k as usize)? * dv;
        }
        if !sum.is_finite() {
            return Err(not_finite(slave, u as usize, sum));
        }
        *d = sum;
    }
    Ok(())
}
