//! Property tests (proptest): invariants that must hold for any input, not just the cases
//! we thought of.

use proptest::prelude::*;
use tibiafmu::polygon::{ellipse, Polygon};
use tibiafmu::rosette::Rosette;
use tibiafmu::subject::MaterialSection;

proptest! {
    /// Central second moments do not depend on where the section sits, and the principal
    /// moments are the eigenvalues of the tensor (trace and determinant preserved).
    #[test]
    fn moments_are_translation_invariant_and_principal(a in 0.004f64..0.03, b in 0.004f64..0.03, rot in -1.5f64..1.5, dx in -0.05f64..0.05, dz in -0.05f64..0.05) {
        let e = ellipse(a, b, [0.0, 0.0], 64);
        let (s, c) = rot.sin_cos();
        let p = Polygon(e.0.iter().map(|q| [q[0] * c - q[1] * s, q[0] * s + q[1] * c]).collect());
        let moved = p.transformed([1.0, 1.0], [dx, dz]);
        let (m0, m1) = (p.moments(), moved.moments());
        let (c0, c1) = (m0.central(), m1.central());
        let scale = c0.0 + c0.1;
        prop_assert!((c0.0 - c1.0).abs() < 1e-9 * scale && (c0.1 - c1.1).abs() < 1e-9 * scale && (c0.2 - c1.2).abs() < 1e-9 * scale);
        let sec = MaterialSection { area: m0.a, ixx: c0.0, izz: c0.1, ixz: c0.2, ..Default::default() };
        let pr = sec.principal();
        prop_assert!((pr.i22 + pr.i33 - (c0.0 + c0.1)).abs() < 1e-9 * scale);
        prop_assert!((pr.i22 * pr.i33 - (c0.0 * c0.1 - c0.2 * c0.2)).abs() < 1e-9 * scale * scale);
        prop_assert!(pr.angle.abs() <= std::f64::consts::FRAC_PI_4 + 1e-12);
    }

    /// Mohr's circle: ε1 + ε2 = ε_a + ε_h, ε1 ≥ ε2, γmax = ε1 − ε2 ≥ |γ|.
    #[test]
    fn rosette_invariants(axial in -3e-3f64..3e-3, hoop in -3e-3f64..3e-3, shear in -3e-3f64..3e-3) {
        let r = Rosette::from_components(axial, hoop, shear);
        prop_assert!((r.principal_max + r.principal_min - axial - hoop).abs() < 1e-15);
        prop_assert!(r.principal_max >= r.principal_min);
        prop_assert!((r.shear_max - (r.principal_max - r.principal_min)).abs() < 1e-15);
        prop_assert!(r.shear_max + 1e-15 >= shear.abs());
    }
}
