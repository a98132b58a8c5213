//! prints the metrics of one run of the `paper` preset's data:
//! `cargo run --release --example point -- [full|reduced] [free-free|clamped-top] [axial] [torsional] [rpm] [wob_kN] [dt]`
use drill_core::params::{Basis, ModelKind};
use drill_core::{simulate, Params, Record};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mut p = Params::preset("paper").unwrap();
    p.model.kind = if a.get(1).map(|s| s.as_str()) == Some("full") {
        ModelKind::Full
    } else {
        ModelKind::Reduced
    };
    p.model.basis = if a.get(2).map(|s| s.as_str()) == Some("clamped-top") {
        Basis::ClampedTop
    } else {
        Basis::FreeFree
    };
    if let Some(ax) = a.get(3) {
        p.model.axial_modes = ax.parse().unwrap();
    }
    if let Some(tors) = a.get(4) {
        p.model.torsional_modes = tors.parse().unwrap();
    }
    let rpm = a.get(5).map_or(100.0, |s| s.parse().unwrap());
    let wob = a
        .get(6)
        .map_or(100.0, |s: &String| s.parse::<f64>().unwrap())
        * 1e3;
    if let Some(dt) = a.get(7) {
        p.integration.time_step = dt.parse().unwrap();
    }
    let f = drill_core::modal::frequencies(&p, wob).unwrap();
    let hz = |v: &[f64], k: usize| {
        v.iter()
            .take(k)
            .map(|w| format!("{:.3}", w / (2.0 * std::f64::consts::PI)))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("ff axial   {}", hz(&f.free_free_axial, 5));
    println!("ff tors    {}", hz(&f.free_free_torsional, 8));
    println!("ct tors    {}", hz(&f.clamped_top_torsional, 7));
    let fe = drill_core::fem::FeModel::new(&p, wob).unwrap();
    println!("u_S bit {:.5}", fe.static_displacement[fe.elements]);
    let s = simulate(&p, rpm, wob, Record::Nothing).unwrap();
    for (k, v) in s.metrics.pairs() {
        println!("{k:28} {v:.6e}");
    }
}
