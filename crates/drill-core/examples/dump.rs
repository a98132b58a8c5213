//! prints every metric of a set of runs (full precision) to compare two builds bit for bit:
//! `cargo run --release --example dump > out.txt`
use std::sync::atomic::{AtomicBool, AtomicUsize};

use drill_core::params::{Basis, ModelKind};
use drill_core::{run_monte_carlo, simulate, McOptions, Params, Record};

fn main() {
    let quick = std::env::args().nth(1).is_some_and(|a| a == "quick");
    let mut cases: Vec<(String, Params)> = Vec::new();
    for preset in ["paper", "default"] {
        let p = Params::preset(preset).unwrap();
        cases.push((preset.into(), p.clone()));
        for basis in [Basis::FreeFree, Basis::ClampedTop] {
            let mut f = p.clone();
            f.model.kind = ModelKind::Full;
            f.model.basis = basis;
            f.uncertainty.mass = 0.0;
            f.uncertainty.damping = 0.0;
            f.uncertainty.stiffness = 0.0;
            cases.push((format!("{preset}-full-{basis:?}"), f));
        }
    }
    let mut big = Params::preset("default").unwrap();
    big.model.axial_modes = 30;
    big.model.torsional_modes = 60;
    cases.push(("big".into(), big));
    let points: &[(f64, f64)] = if quick {
        &[(100.0, 100e3)]
    } else {
        &[(100.0, 100e3), (120.0, 110e3)]
    };
    for (name, p) in &cases {
        for &(rpm, wob) in points {
            let full = p.model.kind == ModelKind::Full;
            if name != "big" {
                let s = simulate(p, rpm, wob, Record::All).unwrap();
                let h = &s.history;
                let hs: f64 = h
                    .bit_speed
                    .iter()
                    .chain(&h.von_mises_stress)
                    .chain(&h.weight_on_bit)
                    .sum();
                println!("sim {name} {rpm} {wob} hist {} {hs}", h.time.len());
                for (k, v) in s.metrics.pairs() {
                    if k != "wall_time_s" {
                        println!("sim {name} {rpm} {wob} {k} {v}");
                    }
                }
            }
            let count = if full {
                6
            } else if name == "big" {
                3
            } else {
                11
            };
            if quick && full {
                continue;
            }
            let mut opts = McOptions::new(0, count, 2010, Some(2));
            opts.keep_bit_speed = 2;
            let out = run_monte_carlo(
                p,
                rpm,
                wob,
                &opts,
                &AtomicUsize::new(0),
                &AtomicBool::new(false),
            )
            .unwrap();
            let bs: f64 = out.bit_speed.iter().flatten().sum();
            println!("mc {name} {rpm} {wob} bit_speed {} {bs}", out.time.len());
            for (i, r) in out.results.iter().enumerate() {
                match r {
                    Ok(m) => {
                        for (k, v) in m.pairs() {
                            if k != "wall_time_s" {
                                println!("mc {name} {rpm} {wob} {i} {k} {v}");
                            }
                        }
                    }
                    Err(e) => println!("mc {name} {rpm} {wob} {i} error {e}"),
                }
            }
        }
    }
}
