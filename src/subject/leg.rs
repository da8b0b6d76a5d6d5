//! The lower leg around a subject's tibia (seed 001): fibula sections and position, skin
//! outline, tissue densities. An optional `leg` section of the subject file; the default
//! subject carries [`default_leg`].
//!
//! Coordinates are the tibia's section frame (`[x, z]` in metres, x anterior, z to the right,
//! at height `y` above the ankle joint centre). Stations need not coincide with the tibia's or
//! with the mesh's: the mesh interpolates linearly in y between them (seed 001 reads eleven
//! sections off a pair of x-rays).

use serde::{Deserialize, Serialize};

use crate::polygon::{ellipse, Polygon};
use crate::subject::physical_range as range;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegGeometry {
    /// Cross-sections, strictly increasing y, covering the tibia's length.
    pub stations: Vec<LegStation>,
    /// Soft tissue (muscle, fat, skin) density [kg/m³].
    pub soft_tissue_density: f64,
    /// Interosseous ligament density [kg/m³].
    pub ligament_density: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegStation {
    pub y: f64,
    /// Skin outline, around both bones.
    pub skin: Polygon,
    pub fibula: FibulaSection,
}

/// One fibula section: compact bone between the two contours, marrow inside `endosteal`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FibulaSection {
    /// Centre of the fibula section in the tibia's frame [m].
    pub centre: [f64; 2],
    /// Outer contour, relative to `centre`.
    pub periosteal: Polygon,
    /// Inner contour, relative to `centre` (absent: solid bone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub endosteal: Option<Polygon>,
}

impl LegGeometry {
    /// Checks every field (paths relative to the subject file's `leg`), and that the leg spans
    /// `[y_min, y_max]` (the tibia).
    pub fn validate(&self, y_min: f64, y_max: f64) -> Result<(), (String, String)> {
        let err = |f: String, r: String| Err((f, r));
        for (name, v) in [("soft_tissue_density", self.soft_tissue_density), ("ligament_density", self.ligament_density)] {
            if !(v.is_finite() && v > 0.0) {
                return err(format!("leg.{name}"), format!("must be a positive number, found {v}"));
            }
        }
        for (name, v, r) in [
            ("soft_tissue_density", self.soft_tissue_density, &range::SOFT_TISSUE_DENSITY),
            ("ligament_density", self.ligament_density, &range::LIGAMENT_DENSITY),
        ] {
            r.check(v).map_err(|e| (format!("leg.{name}"), e))?;
        }
        if self.stations.len() < 2 {
            return err("leg.stations".into(), format!("need at least 2 stations, found {}", self.stations.len()));
        }
        for (i, s) in self.stations.iter().enumerate() {
            let f = format!("leg.stations[{i}]");
            if !s.y.is_finite() {
                return err(format!("{f}.y"), "must be finite".into());
            }
            if i > 0 && s.y <= self.stations[i - 1].y {
                return err(
                    format!("{f}.y"),
                    format!("stations must be ordered by increasing y ({} after {})", s.y, self.stations[i - 1].y),
                );
            }
            // the fibula lies inside the skin (checked below), so this bounds it too
            range::check_contour(&s.skin.0, &range::SKIN_RADIUS).map_err(|(i, e)| (format!("{f}.skin[{i}]"), e))?;
            s.skin.validate().map_err(|e| (format!("{f}.skin"), e.to_string()))?;
            let beyond = (y_min - s.y).max(s.y - y_max).max(0.0);
            range::LEG_OVERHANG.check(beyond).map_err(|e| (format!("{f}.y"), e))?;
            s.fibula.periosteal.validate().map_err(|e| (format!("{f}.fibula.periosteal"), e.to_string()))?;
            if s.fibula.centre.iter().any(|v| !v.is_finite()) {
                return err(format!("{f}.fibula.centre"), "coordinates must be finite".into());
            }
            if !s.fibula.periosteal.contains([0.0, 0.0]) {
                return err(format!("{f}.fibula.periosteal"), "must enclose the fibula centre (contours are relative to it)".into());
            }
            if let Some(e) = &s.fibula.endosteal {
                e.validate().map_err(|e| (format!("{f}.fibula.endosteal"), e.to_string()))?;
                if !s.fibula.periosteal.encloses(e) {
                    return err(format!("{f}.fibula.endosteal"), "must lie inside the periosteal contour".into());
                }
            }
            let c = s.fibula.centre;
            let outer = s.fibula.periosteal.transformed([1.0, 1.0], c);
            if !s.skin.encloses(&outer) {
                return err(format!("{f}.skin"), "must enclose the fibula".into());
            }
        }
        let (a, b) = (self.stations[0].y, self.stations[self.stations.len() - 1].y);
        if a > y_min + 1e-9 || b < y_max - 1e-9 {
            return err(
                "leg.stations".into(),
                format!("must span the tibia, y {:.4} to {:.4} m; they span {a:.4} to {b:.4}", y_min, y_max),
            );
        }
        Ok(())
    }
}

/// The piecewise-linear function through the knots `(s, value)` (s ascending) at `s`, held
/// constant beyond the first and last knot.
pub(super) fn piecewise_linear(t: &[(f64, f64)], s: f64) -> f64 {
    if s <= t[0].0 {
        return t[0].1;
    }
    for w in t.windows(2) {
        if s <= w[1].0 {
            return w[0].1 + (w[1].1 - w[0].1) * (s - w[0].0) / (w[1].0 - w[0].0);
        }
    }
    t[t.len() - 1].1
}

/// A default adult right leg of tibia length `length` [m]: skin an ellipse from the ankle
/// (64 x 80 mm) to the calf (104 x 104 mm at 65 % of the length, the tibia ~4-6 mm under the
/// anterior skin as it is subcutaneous there) and the knee; the fibula a cortical tube
/// (13-18 mm across, 1.5-2.5 mm wall) posterolateral to the tibia, 5-10 mm of interosseous gap
/// (adult anthropometry: calf circumference ~37 cm, fibula midshaft ~14 mm; Gray's anatomy
/// for the relative positions). Soft tissue 1050 kg/m³ (muscle 1060, fat 920), ligament 1100.
pub fn default_leg(length: f64) -> LegGeometry {
    // (s, value) tables in millimetres; s = y / length
    let skin_ap = [(0.0, 32.0), (0.3, 42.0), (0.65, 52.0), (1.0, 50.0)];
    let skin_ml = [(0.0, 40.0), (0.3, 45.0), (0.65, 52.0), (1.0, 52.0)];
    let skin_cx = [(0.0, -4.0), (0.3, -16.0), (0.65, -30.0), (1.0, -17.0)];
    let skin_cz = [(0.0, 8.0), (0.3, 6.0), (0.65, 5.0), (1.0, 3.0)];
    let fib_cx = [(0.0, -12.0), (0.15, -10.0), (0.5, -12.0), (0.85, -18.0), (1.0, -24.0)];
    let fib_cz = [(0.0, 36.0), (0.15, 30.0), (0.5, 26.0), (0.85, 28.0), (1.0, 32.0)];
    let fib_r = [(0.0, 6.5), (0.15, 6.5), (0.5, 7.0), (0.85, 7.5), (1.0, 9.0)];
    let fib_wall = [(0.0, 1.5), (0.2, 2.2), (0.5, 2.5), (0.8, 2.2), (1.0, 1.5)];
    let stations = (0..=12)
        .map(|i| {
            let s = i as f64 / 12.0;
            let mm = |t: &[(f64, f64)]| piecewise_linear(t, s) * 1e-3;
            let r = mm(&fib_r);
            let inner = r - mm(&fib_wall);
            LegStation {
                y: s * length,
                skin: ellipse(mm(&skin_ap), mm(&skin_ml), [mm(&skin_cx), mm(&skin_cz)], 48),
                fibula: FibulaSection {
                    centre: [mm(&fib_cx), mm(&fib_cz)],
                    periosteal: ellipse(r, 0.9 * r, [0.0, 0.0], 24),
                    endosteal: Some(ellipse(inner, 0.9 * r - (r - inner), [0.0, 0.0], 24)),
                },
            }
        })
        .collect();
    LegGeometry { stations, soft_tissue_density: 1050.0, ligament_density: 1100.0 }
}

/// Linear interpolation in y between the bracketing stations (`t` in [0, 1] from `i`).
pub(crate) fn bracket(ys: &[f64], y: f64) -> (usize, f64) {
    let n = ys.len();
    if y <= ys[0] {
        return (0, 0.0);
    }
    for i in 0..n - 1 {
        if y <= ys[i + 1] {
            return (i, (y - ys[i]) / (ys[i + 1] - ys[i]));
        }
    }
    (n - 2, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_leg_is_valid() {
        let l = default_leg(0.36);
        l.validate(0.0, 0.36).unwrap();
        assert!(l.validate(0.0, 0.40).is_err());
    }
}
