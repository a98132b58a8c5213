//! the metrics (`response`) of whole runs against known results.

mod common;

use common::{full, within};
use drill_core::params::{Basis, CycleCount};
use drill_core::{simulate, Record};

#[test]
fn fatigue_cycle_counts_are_consistent() {
    let mut p = full(Basis::ClampedTop);
    let base = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    p.fatigue.cycles = CycleCount::Revolutions;
    let rev = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    // revolutions: Ω (t1 - t0) / 2π = 100/60 * 40 (and the damage scales with n).
    within(
        "revolutions",
        rev.fatigue_cycles,
        100.0 / 60.0 * 40.0,
        1e-12,
    );
    p.fatigue.cycles = CycleCount::Rainflow;
    let rf = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    assert!(rf.fatigue_cycles >= base.fatigue_cycles);
    assert!(rf.fatigue_damage > 0.0 && rf.fatigue_damage.is_finite());
}
