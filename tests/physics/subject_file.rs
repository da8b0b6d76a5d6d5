//! Subject files: malformed input is refused with the field named; precomputed section
//! properties give the same model as the contours they came from; section properties of the
//! default subject are in the seed's ranges.

use tibiafmu::beam::free_free;
use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::subject::{PrecomputedSection, Subject};

/// The default subject as JSON, edited by `f`, then parsed.
fn edited(f: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(&tibiafmu::subject::default_subject().to_json()).unwrap();
    f(&mut v);
    match Subject::from_json(&v.to_string()) {
        Ok(_) => "accepted".into(),
        Err(e) => e.to_string(),
    }
}

#[test]
fn self_intersecting_contour_is_named() {
    let e = edited(|v| {
        let p = &mut v["stations"][12]["contours"]["periosteal"];
        let a = p[3].clone();
        p[3] = p[20].clone();
        p[20] = a;
    });
    assert!(e.starts_with("stations[12].contours.periosteal: polygon is self-intersecting"), "{e}");
}

#[test]
fn each_malformed_field_is_named() {
    let cases: Vec<(Box<dyn FnOnce(&mut serde_json::Value)>, &str)> = vec![
        (Box::new(|v| v["stations"][3].as_object_mut().unwrap().remove("y").map(|_| ()).unwrap()), "stations[3]: missing field `y`"),
        (Box::new(|v| v["materials"]["compact"]["youngs_modulus"]["mean"] = "20 GPa".into()), "materials.compact.youngs_modulus.mean"),
        (
            Box::new(|v| v["materials"]["compact"]["density"]["mean"] = (-1.0).into()),
            "materials.compact.density.mean: must be a positive number",
        ),
        (Box::new(|v| v["materials"]["cancellous"]["g_over_e"] = 0.9.into()), "materials.cancellous.g_over_e"),
        (Box::new(|v| v["stations"][5]["y"] = 0.001.into()), "stations[5].y: stations must be ordered"),
        (Box::new(|v| v["version"] = 7.into()), "version: this build reads version 1"),
        (Box::new(|v| v["side"] = "up".into()), "side: unknown variant `up`"),
        (
            Box::new(|v| v["gauges"][0]["point"] = serde_json::json!([0.0, 0.0])),
            "gauges[0].point: a gauge must sit on the periosteal surface",
        ),
        (Box::new(|v| v["gauges"][1]["station"] = 99.into()), "gauges[1].station: station 99 does not exist"),
        (Box::new(|v| v["gauges"][1]["name"] = "anteromedial_midshaft".into()), "gauges[1].name: duplicate instrument name"),
        (
            Box::new(|v| {
                let p = v["stations"][20]["contours"]["periosteal"].clone();
                v["stations"][20]["contours"]["endosteal"] = p;
            }),
            "stations[20].contours.endosteal: must lie strictly inside",
        ),
        (
            Box::new(|v| v["stations"][2]["contours"]["periosteal"] = serde_json::json!([[0.0, 0.0], [0.01, 0.0]])),
            "stations[2].contours.periosteal: polygon needs at least 3 vertices",
        ),
        (Box::new(|v| v["joints"]["knee"] = serde_json::json!([0.0, -1.0, 0.0])), "joints.knee: the knee must lie above the ankle"),
        (Box::new(|v| v["colour"] = "blue".into()), "unknown field `colour`"),
        (Box::new(|v| v["leg"]["soft_tissue_density"] = (-5.0).into()), "leg.soft_tissue_density: must be a positive number"),
        (
            Box::new(|v| v["leg"]["stations"][2]["skin"] = serde_json::json!([[0.0, 0.0], [0.01, 0.0]])),
            "leg.stations[2].skin: polygon needs at least 3 vertices",
        ),
        (
            Box::new(|v| v["leg"]["stations"][4]["fibula"]["centre"] = serde_json::json!([0.0, 0.5])),
            "leg.stations[4].skin: must enclose the fibula",
        ),
        (
            Box::new(|v| {
                let s = v["leg"]["stations"].as_array_mut().unwrap();
                s.pop();
            }),
            "leg.stations: must span the tibia",
        ),
    ];
    for (edit, expected) in cases {
        let e = edited(edit);
        assert!(e.contains(expected), "expected `{expected}` in `{e}`");
    }
}

#[test]
fn precomputed_properties_reproduce_the_contour_model() {
    // Replace every station's contours by the properties computed from them: the model and its
    // frequencies must be identical (to round-off of the JSON round trip, which is exact).
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let mut p = s.clone();
    for (st, sec) in p.stations.iter_mut().zip(&m.sections) {
        let periosteal = st.contours.take().map(|c| c.periosteal);
        st.properties = Some(PrecomputedSection {
            compact: sec.materials[0].unwrap(),
            cancellous: sec.materials[1],
            marrow: sec.materials[2],
            periosteal,
        });
    }
    let p = Subject::from_json(&p.to_json()).unwrap();
    let mp = BeamModel::build(&p, ModelOptions::default()).unwrap();
    let v = s.materials.values();
    let (a, b) = (free_free(&m, &v).unwrap(), free_free(&mp, &v).unwrap());
    for (x, y) in a.modes.iter().zip(&b.modes).take(10) {
        assert!((x.f_hz / y.f_hz - 1.0).abs() < 1e-12, "{} {} vs {}", x.label(), x.f_hz, y.f_hz);
    }
}

#[test]
fn precomputed_per_direction_shear_coefficients_round_trip_and_are_checked() {
    // Properties from the section-FE shear analysis carry one k per principal direction: the
    // file keeps them (the model built from the file has the same frequencies to 1e-12), and a
    // k outside (0, 1] is refused with its field named.
    use tibiafmu::section::{SectionOptions, ShearMethod};
    let s = tibiafmu::subject::default_subject();
    let options = ModelOptions { section: SectionOptions { shear: ShearMethod::SectionFe, ..Default::default() }, ..Default::default() };
    let m = BeamModel::build(&s, options).unwrap();
    let mut p = s.clone();
    for (st, sec) in p.stations.iter_mut().zip(&m.sections) {
        let periosteal = st.contours.take().map(|c| c.periosteal);
        st.properties = Some(PrecomputedSection {
            compact: sec.materials[0].unwrap(),
            cancellous: sec.materials[1],
            marrow: sec.materials[2],
            periosteal,
        });
    }
    let json = p.to_json();
    let mp = BeamModel::build(&Subject::from_json(&json).unwrap(), ModelOptions::default()).unwrap();
    let v = s.materials.values();
    let (a, b) = (free_free(&m, &v).unwrap(), free_free(&mp, &v).unwrap());
    for (x, y) in a.modes.iter().zip(&b.modes).take(10) {
        assert!((x.f_hz / y.f_hz - 1.0).abs() < 1e-12, "{} {} vs {}", x.label(), x.f_hz, y.f_hz);
    }
    let mut bad: serde_json::Value = serde_json::from_str(&json).unwrap();
    bad["stations"][7]["properties"]["compact"]["shear_coefficients"] = serde_json::json!([0.5, 1.5]);
    let e = Subject::from_json(&bad.to_string()).unwrap_err().to_string();
    assert!(e.contains("stations[7].properties.compact.shear_coefficients"), "{e}");
}

#[test]
fn default_sections_are_in_the_seeds_ranges() {
    // Seed 000 Fig. 4: K/J of compact bone 0.6-1.2 along the bone; Fig. 5: Cowper k of compact
    // bone between the thin-tube limit 0.53 and the solid limit 0.89, mean ~0.56; cancellous k
    // toward 0.89 at the extremities.
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let mut ks = Vec::new();
    for st in &m.sections {
        let c = st.materials[0].unwrap();
        let kj = c.torsion_constant / c.polar();
        assert!((0.6..=1.2).contains(&kj), "y = {}: K/J = {kj}", st.y);
        assert!((0.529..=0.89).contains(&c.shear_coefficient), "y = {}: k = {}", st.y, c.shear_coefficient);
        ks.push(c.shear_coefficient);
    }
    let mean = ks.iter().sum::<f64>() / ks.len() as f64;
    assert!((0.53..0.6).contains(&mean), "mean compact k {mean}");
    let ends = m.sections.last().unwrap().materials[1].unwrap();
    assert!(ends.shear_coefficient > 0.85, "solid cancellous core: k = {}", ends.shear_coefficient);
}

#[test]
fn mass_equals_the_section_integral() {
    // Total mass from the assembled consistent mass matrix (rigid translation uᵀMu) equals
    // Σ ρ_r (A_r(y_i) + A_r(y_i+1))/2 Δy over the intervals — exactly, since each element takes
    // the mean of its bounding sections.
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let v = s.materials.values();
    let mut expected = 0.0;
    for w in m.sections.windows(2) {
        for r in 0..3 {
            let a = |i: usize| w[i].materials[r].map_or(0.0, |x| x.area);
            expected += v.rho[r] * 0.5 * (a(0) + a(1)) * (w[1].y - w[0].y);
        }
    }
    let got = m.total_mass(&v);
    assert!((got / expected - 1.0).abs() < 1e-12, "{got} vs {expected}");
    // an adult tibia: 0.3-0.6 kg of bone and marrow
    assert!((0.3..0.6).contains(&got), "{got} kg");
}
