//! The embedded default subject: an adult right tibia built from published dimensions.
//!
//! Contours are generated from a handful of profiles along the bone (outer semi-axes, cortical
//! thickness, cross-section shape, how much of the interior is cancellous, twist), each a
//! piecewise linear table in `s = y / L`. Sources for the dimensions:
//! - length 360 mm, stations 6 mm apart at the extremities and 12 mm in the shaft, section
//!   diameters 20-50 mm, thick-walled triangular midshaft, thin-walled ellipses at the
//!   extremities, cancellous bone concentrated at both ends, more proximally, marrow mass
//!   about 5-7 % of the flexural frequencies: Thomsen (1990), seed 000;
//! - midshaft total area ~500 mm², cortical area ~300-350 mm², Imax/Imin ~1.5-1.8
//!   (platycnemic index ~0.7), cortex 4-6 mm: Ruff & Hayes (1983) Am J Phys Anthropol
//!   60:359-381, adult tibiae at 50 % length;
//! - external tibial torsion of about 30° between the proximal and distal axes: Clementz
//!   (1989) Acta Radiol 30:319 (used as the twist of the section shapes).
//!
//! The published values are ranges. Within them, the shape factors were chosen (the search
//! is `examples/tune_default_subject.rs`) so that the model's free-free spectrum after
//! calibration of the five materials fits Thomsen's measured pattern; the proximal end is
//! kept to the seed's 50 mm section diameter (its most proximal digitised section lies below
//! the ~75 mm plateau rim). The calibration never touches the geometry.

use super::leg::piecewise_linear;
use crate::material::Materials;
use crate::polygon::Polygon;
use crate::subject::{Accelerometer, Contours, Gauge, GaugeKind, Joints, Side, Station, Subject, SUBJECT_FORMAT, SUBJECT_VERSION};

/// Length of the default tibia [m].
pub const DEFAULT_LENGTH: f64 = 0.36;
/// Vertices per contour.
const VERTICES: usize = 48;

/// Piecewise-linear profile in s = y / L: knots `(s, value)`.
#[derive(Clone, Debug)]
pub struct Profile(pub Vec<(f64, f64)>);

impl Profile {
    fn at(&self, s: f64) -> f64 {
        piecewise_linear(&self.0, s)
    }
}

/// The profiles that shape the default tibia.
#[derive(Clone, Debug)]
pub struct Dimensions {
    /// Outer antero-posterior semi-axis [mm].
    pub ap: Profile,
    /// Outer medio-lateral semi-axis [mm].
    pub ml: Profile,
    /// Cortical thickness [mm].
    pub cortex: Profile,
    /// Triangularity of the outer contour (0 = ellipse; apex anterior, flat posterior).
    pub triangle: Profile,
    /// Marrow canal size as a fraction of the endosteal contour (0 = all cancellous
    /// interior, 1 = no cancellous bone).
    pub marrow: Profile,
    /// Rotation of the section shape about the long axis [deg] (the shaft's twist).
    pub twist: Profile,
}

impl Dimensions {
    pub fn published() -> Self {
        let p = |v: &[(f64, f64)]| Profile(v.to_vec());
        Dimensions {
            ap: p(&[(0.0, 21.4), (0.1, 17.6), (0.3, 13.5), (0.5, 15.0), (0.7, 16.5), (0.85, 22.6), (0.93, 26.0), (1.0, 27.1)]),
            ml: p(&[(0.0, 22.9), (0.1, 16.6), (0.3, 10.6), (0.5, 10.6), (0.7, 13.0), (0.85, 15.4), (0.93, 22.4), (1.0, 25.9)]),
            cortex: p(&[(0.0, 0.94), (0.12, 1.6), (0.3, 4.1), (0.45, 5.0), (0.6, 4.56), (0.75, 2.35), (0.88, 1.22), (1.0, 0.85)]),
            triangle: p(&[(0.0, 0.0), (0.15, 0.03), (0.3, 0.1), (0.6, 0.12), (0.8, 0.08), (0.95, 0.0), (1.0, 0.0)]),
            marrow: p(&[(0.0, 0.0), (0.08, 0.0), (0.2, 0.75), (0.28, 1.0), (0.66, 1.0), (0.78, 0.7), (0.9, 0.0), (1.0, 0.0)]),
            twist: p(&[(0.0, -20.0), (0.3, -8.0), (0.7, 4.0), (1.0, 10.0)]),
        }
    }
}

/// Station heights [m]: 6 mm spacing over the distal 60 mm and proximal 72 mm, 12 mm between.
pub fn station_heights() -> Vec<f64> {
    let mut y: Vec<f64> = (0..=10).map(|i| 6.0 * i as f64).collect();
    y.extend((1..=19).map(|i| 60.0 + 12.0 * i as f64));
    y.extend((1..=12).map(|i| 288.0 + 6.0 * i as f64));
    y.into_iter().map(|v| v * 1e-3).collect()
}

/// Rounded-triangle contour: r(t) = 1 + e cos 3t, t from anterior; semi-axes a (x), b (z) [m],
/// the whole shape rotated by `rot` about the long axis (from +x toward +z).
fn rounded_triangle(a: f64, b: f64, e: f64, rot: f64) -> Polygon {
    let (sr, cr) = rot.sin_cos();
    let round = |v: f64| (v * 1e6).round() / 1e6; // micrometre precision is plenty
    Polygon(
        (0..VERTICES)
            .map(|i| {
                let t = 2.0 * std::f64::consts::PI * i as f64 / VERTICES as f64;
                let r = 1.0 + e * (3.0 * t).cos();
                let (x, z) = (a * r * t.cos(), b * r * t.sin());
                [round(x * cr - z * sr), round(x * sr + z * cr)]
            })
            .collect(),
    )
}

fn contours_at(d: &Dimensions, s: f64) -> Contours {
    let (a, b, t, e) = (d.ap.at(s) * 1e-3, d.ml.at(s) * 1e-3, d.cortex.at(s) * 1e-3, d.triangle.at(s));
    let rot = d.twist.at(s).to_radians();
    let periosteal = rounded_triangle(a, b, e, rot);
    let endosteal = rounded_triangle(a - t, b - t, 0.3 * e, rot);
    let f = d.marrow.at(s);
    let marrow = if f >= 0.999 {
        Some(endosteal.clone())
    } else if f <= 0.05 {
        None
    } else {
        Some(rounded_triangle(f * (a - t), f * (b - t), 0.3 * e, rot))
    };
    Contours { periosteal, endosteal: Some(endosteal), marrow }
}

/// Point where the ray from the section origin at angle `t` (from anterior, toward +z)
/// leaves the polygon.
fn surface_point(p: &Polygon, t: f64) -> [f64; 2] {
    let d = [t.cos(), t.sin()];
    p.ray_exit([0.0, 0.0], d).map_or([0.0, 0.0], |s| [s * d[0], s * d[1]])
}

/// The default subject.
pub fn default_subject() -> Subject {
    default_subject_with(&Dimensions::published())
}

/// A tibia of the default's construction with other dimensions.
pub fn default_subject_with(d: &Dimensions) -> Subject {
    let ys = station_heights();
    let stations: Vec<Station> =
        ys.iter().map(|&y| Station { y, contours: Some(contours_at(d, y / DEFAULT_LENGTH)), properties: None }).collect();
    let side = Side::Right;
    let medial = side.medial_z();
    let station_at = |y: f64| ys.iter().position(|&v| (v - y).abs() < 1e-9).expect("station exists");
    let mid = station_at(0.18);
    let outer = |i: usize| stations[i].contours.as_ref().unwrap().periosteal.clone();
    // angle from anterior toward medial (medial is -z on a right tibia)
    let toward = |deg: f64, to_medial: bool| {
        let t = deg.to_radians();
        if (medial < 0.0) == to_medial {
            -t
        } else {
            t
        }
    };
    let gauge = |name: &str, kind, st: usize, deg: f64, to_medial: bool| Gauge {
        name: name.into(),
        kind,
        station: st,
        point: surface_point(&outer(st), toward(deg, to_medial)),
    };
    let gauges = vec![
        gauge("anteromedial_midshaft", GaugeKind::Rosette, mid, 50.0, true),
        gauge("midshaft_anterior_medial", GaugeKind::Axial, mid, 20.0, true),
        gauge("midshaft_anterior_lateral", GaugeKind::Axial, mid, 20.0, false),
        gauge("midshaft_posterior_medial", GaugeKind::Axial, mid, 140.0, true),
        gauge("midshaft_posterior_lateral", GaugeKind::Axial, mid, 140.0, false),
    ];
    let acc = |name: &str, st: usize, deg: f64, to_medial: bool| Accelerometer {
        name: name.into(),
        station: st,
        point: surface_point(&outer(st), toward(deg, to_medial)),
    };
    let accelerometers = vec![
        acc("medial_malleolus", station_at(0.024), 90.0, true),
        acc("midshaft_anterior", mid, 0.0, true),
        acc("tibial_tuberosity", station_at(0.324), 0.0, true),
    ];
    Subject {
        format: SUBJECT_FORMAT.into(),
        version: SUBJECT_VERSION,
        id: "default-adult-right-tibia".into(),
        side,
        description: "Adult right tibia, 360 mm, from published average dimensions; materials and priors of Thomsen (1990) table 2".into(),
        sources: vec![
            "Thomsen JJ (1990) Modelling human tibia structural vibrations. J Biomech 23:215-228 (length, station spacing, section types, materials)".into(),
            "Ruff CB, Hayes WC (1983) Cross-sectional geometry of Pecos Pueblo femora and tibiae. Am J Phys Anthropol 60:359-381 (midshaft areas and moments)".into(),
            "Clementz BG (1989) Tibial torsion measured in normal adults. Acta Radiol 30:319-322 (about 30 deg of twist)".into(),
        ],
        materials: Materials::thomsen1990(),
        stations,
        joints: Joints { knee: [0.0, DEFAULT_LENGTH, 0.0], ankle: [0.0, 0.0, 0.0] },
        gauges,
        accelerometers,
        leg: Some(crate::subject::default_leg(DEFAULT_LENGTH)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_subject_is_valid_and_round_trips() {
        let s = default_subject();
        s.validate().unwrap();
        assert!(s.stations.len() >= 38, "at least the seed's 38 stations");
        assert!((s.length() - 0.36).abs() < 1e-12);
        let back = Subject::from_json(&s.to_json()).unwrap();
        assert_eq!(back, s);
    }
}
