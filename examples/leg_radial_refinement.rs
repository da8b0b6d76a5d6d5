//! One-off: radial refinement of the flesh (rings), run 4 first peak.
use tibiafmu::leg::MeshDensity;
use tibiafmu::leg::{LegTest, SensorSite};
use tibiafmu::viscoelastic::seed_run;
fn main() {
    let s = tibiafmu::subject::default_subject();
    let r = seed_run(4).unwrap();
    for (st, la) in [(21, 1), (21, 2), (21, 4), (21, 8), (41, 8), (41, 16)] {
        let d = MeshDensity { stations: st, around: 7, layers: la };
        let t = match LegTest::for_run(&s, d, &r) {
            Ok(t) => t,
            Err(e) => {
                println!("({st},7,{la}): {e}");
                continue;
            }
        };
        let a = |x: f64| t.full(&r, SensorSite::Bone, None, &[x]).unwrap().accelerance[0];
        let (mut lo, mut hi) = (150.0, 240.0);
        for _ in 0..14 {
            let (x1, x2) = (hi - 0.618 * (hi - lo), lo + 0.618 * (hi - lo));
            if a(x1) > a(x2) {
                hi = x2
            } else {
                lo = x1
            }
        }
        println!("({st},7,{la}) ndof {} peak1 {:.2} Hz", t.model.ndof(), 0.5 * (lo + hi));
    }
}
