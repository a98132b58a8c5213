//! min-of-N wall time of one realization of the `paper` preset's data (deterministic):
//! `cargo run --release --example timing -- [AX] [TORS] [basis] [N]`
use drill_core::modal::DynamicModel;
use drill_core::params::Basis;
use drill_core::run::run;
use drill_core::uncertainty::Germs;
use drill_core::{Params, Record};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mut p = Params::preset("paper").unwrap();
    if let Some(ax) = a.get(1) {
        p.model.axial_modes = ax.parse().unwrap();
    }
    if let Some(tors) = a.get(2) {
        p.model.torsional_modes = tors.parse().unwrap();
    }
    if a.get(3).map(|s| s.as_str()) == Some("clamped-top") {
        p.model.basis = Basis::ClampedTop;
    }
    let reps: usize = a.get(4).map_or(10, |s| s.parse().unwrap());
    let m = DynamicModel::new(&p, 100.0, 100e3).unwrap();
    let mut best = f64::MAX;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        let s = run(&p, &m, &Germs::default(), Record::Nothing, None).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
        std::hint::black_box(s);
    }
    println!("n = {}  best of {reps}: {:.2} ms", m.n, best * 1e3);
}
