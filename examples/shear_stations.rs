//! Per-station shear coefficients of the default subject: Cowper's hollow-circle formula against
//! the section FE (Cowper's and the energy definition per region, and the composite section).
//! `cargo run --release --example shear_stations`
use tibiafmu::section::{analyse_stations, SectionMaterials, SectionOptions, ShearMethod};

fn main() {
    let s = tibiafmu::subject::default_subject();
    let mats = SectionMaterials::of(&s.materials);
    let run = |shear| analyse_stations(&s.stations, &mats, &SectionOptions { shear, ..Default::default() }).unwrap();
    let methods = [ShearMethod::Cowper, ShearMethod::SectionFe, ShearMethod::SectionFeEnergy, ShearMethod::CompositeFe];
    let all: Vec<_> = methods.iter().map(|&m| run(m)).collect();
    println!("k per principal direction [e2 (≈ML), e3 (≈AP)]; compact | cancellous");
    println!("  y[mm] A_c[mm²] | Cowper        | section-fe     | section-fe-energy | composite-fe");
    for (i, st) in all[0].iter().enumerate() {
        let k = |m: usize, q: usize| {
            all[m][i].materials[q].map_or("      -      ".to_string(), |x| {
                let k = x.shear_coefficients.unwrap_or([x.shear_coefficient; 2]);
                format!("{:.3}/{:.3}", k[0], k[1])
            })
        };
        let c = st.materials[0].unwrap();
        println!(
            "{:6.0}  {:5.0} | {} {} | {} {} | {} {} | {} {}",
            st.y * 1e3,
            c.area * 1e6,
            k(0, 0),
            k(0, 1),
            k(1, 0),
            k(1, 1),
            k(2, 0),
            k(2, 1),
            k(3, 0),
            k(3, 1)
        );
    }
}
