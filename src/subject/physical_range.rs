//! The ranges a subject file's values must lie in to describe a bone at all: wide enough for
//! any human tibia (child to the tallest adult, osteoporotic to dense), narrow enough that a
//! unit slip (millimetres for metres, g/cm³ for kg/m³) or a garbage value is refused by name
//! before it reaches the solvers (a vertex 1 m from the axis made `modes` take 10 s; one 15 km
//! away and densities of 1e-300 or 4.3e9 kg/m³ gave numbers that looked like results).
//!
//! Sources for the bounds:
//! - densities: no bone tissue is lighter than water-filled collagen (1000 kg/m³) or heavier
//!   than its mineral, hydroxyapatite (3160 kg/m³; Currey, *Bones*, 2002, ch. 1); cancellous
//!   bone's apparent density spans 50–1900 kg/m³ (Carter & Hayes, J Bone Joint Surg 1977);
//!   marrow is fat (≈ 920 kg/m³) to haematopoietic tissue (≈ 1030 kg/m³) (ICRP 89, 2002);
//!   soft tissue of the leg is adipose (≈ 950) to skin and tendon (≈ 1100–1200) (ICRP 89);
//! - Young's moduli: cortical bone 5–31 GPa, the stiffest a whale's tympanic bulla (Currey
//!   2002, table 3.2); cancellous apparent moduli 1 MPa–3 GPa (Morgan et al., J Biomech 2003),
//!   its tissue at most ≈ 20 GPa;
//! - geometry: human tibiae are 0.06 m (newborn) to ≈ 0.55 m long, the widest section (the
//!   tibial plateau) ≈ 85 mm across; the bundled VHF tibiae reach 43 mm from their axis.
//!   Sections within 0.1 m of the long axis, a length up to 1 m, stations at least 0.1 mm
//!   apart (the VHF tibiae: 1.4 mm), joint centres within 0.1 m of the bone's ends and axis;
//!   a calf outline within 0.25 m of the tibia (the largest calves are ≈ 0.6 m round).

/// A closed interval of physically possible values of one kind of field.
#[derive(Clone, Copy, Debug)]
pub struct PhysicalRange {
    /// What is measured (`"distance from the long axis"`), empty when the field says it.
    pub quantity: &'static str,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
    /// Why the range is what it is, for the error message.
    pub why: &'static str,
}

impl PhysicalRange {
    /// `Err(reason)` when `v` lies outside (NaN included).
    pub fn check(&self, v: f64) -> Result<(), String> {
        if v >= self.min && v <= self.max {
            return Ok(());
        }
        let q = if self.quantity.is_empty() { String::new() } else { format!("{} ", self.quantity) };
        let u = self.unit;
        Err(format!("{q}{} {u} is outside {} to {} {u} ({})", show(v), show(self.min), show(self.max), self.why))
    }
}

/// A number as people write it: 1e-300 rather than 300 zeros.
fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

pub const COMPACT_DENSITY: PhysicalRange =
    PhysicalRange { quantity: "", min: 1000.0, max: 3200.0, unit: "kg/m³", why: "bone tissue lies between water and hydroxyapatite" };
pub const CANCELLOUS_DENSITY: PhysicalRange =
    PhysicalRange { quantity: "", min: 50.0, max: 3200.0, unit: "kg/m³", why: "cancellous bone's apparent density" };
/// Marrow may also be 0 (dried or defatted bone).
pub const MARROW_DENSITY: PhysicalRange =
    PhysicalRange { quantity: "", min: 800.0, max: 1200.0, unit: "kg/m³", why: "fatty to red marrow; 0 for none" };
pub const COMPACT_YOUNGS_MODULUS: PhysicalRange =
    PhysicalRange { quantity: "", min: 1.0e9, max: 4.0e10, unit: "Pa", why: "cortical bone, 1-40 GPa" };
/// Cancellous bone may also be 0 (sections without it carry no stiffness).
pub const CANCELLOUS_YOUNGS_MODULUS: PhysicalRange =
    PhysicalRange { quantity: "", min: 1.0e6, max: 2.0e10, unit: "Pa", why: "cancellous bone, 1 MPa-20 GPa; 0 for none" };
pub const SOFT_TISSUE_DENSITY: PhysicalRange =
    PhysicalRange { quantity: "", min: 800.0, max: 1300.0, unit: "kg/m³", why: "soft tissue, fat to tendon" };
pub const LIGAMENT_DENSITY: PhysicalRange = PhysicalRange { quantity: "", min: 800.0, max: 1500.0, unit: "kg/m³", why: "ligament tissue" };

/// How far a section point (contour vertex, centroid, instrument) may lie from the long axis [m].
pub const SECTION_RADIUS: PhysicalRange = PhysicalRange {
    quantity: "distance from the long axis",
    min: 0.0,
    max: 0.1,
    unit: "m",
    why: "a tibia's sections lie within 0.1 m of it; coordinates are in metres",
};
/// How far the skin outline may lie from the tibia's long axis [m].
pub const SKIN_RADIUS: PhysicalRange = PhysicalRange {
    quantity: "distance from the tibia's axis",
    min: 0.0,
    max: 0.25,
    unit: "m",
    why: "a calf lies within 0.25 m of the tibia; coordinates are in metres",
};
/// Bone length, first to last station [m].
pub const LENGTH: PhysicalRange =
    PhysicalRange { quantity: "length", min: 0.01, max: 1.0, unit: "m", why: "a tibia's length; coordinates are in metres" };
/// Distance between neighbouring stations [m].
pub const STATION_SPACING: PhysicalRange =
    PhysicalRange { quantity: "spacing", min: 1.0e-4, max: 1.0, unit: "m", why: "stations 0.1 mm to 1 m apart" };
/// How far a joint centre may lie beyond its end of the bone, or off the axis [m].
pub const JOINT_OFFSET: PhysicalRange = PhysicalRange {
    quantity: "distance",
    min: 0.0,
    max: 0.1,
    unit: "m",
    why: "a joint centre lies within 0.1 m of its end of the bone and of the axis",
};

/// How far the leg's stations may reach beyond the tibia's ends [m].
pub const LEG_OVERHANG: PhysicalRange =
    PhysicalRange { quantity: "overhang", min: 0.0, max: 0.1, unit: "m", why: "the leg's stations reach at most 0.1 m beyond the tibia" };

/// Distance of a section point from the axis.
pub fn radius(p: [f64; 2]) -> f64 {
    p[0].hypot(p[1])
}

/// The first vertex of a contour beyond `range` from the origin of its frame, as `(index, reason)`.
pub fn check_contour(points: &[[f64; 2]], range: &PhysicalRange) -> Result<(), (usize, String)> {
    points.iter().enumerate().try_for_each(|(i, &p)| range.check(radius(p)).map_err(|e| (i, e)))
}
