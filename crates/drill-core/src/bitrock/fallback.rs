//! the fallback of the bit solve near stick (`ω → 0`), where `f ∝ u̇ / ω²` makes the 2-D
//! Newton of [`super::newton`] stall: a nested, bracketed solve that always finds a root.

use super::law::BitForces;
use super::newton::{BitSolver, Solved, SCALE};

impl BitSolver {
    /// the fallback near stick (`ω → 0`, where `f ∝ u̇ / ω²` makes the 2-D Newton stall):
    /// the axial equation `g(u̇) = u̇ - y_lin,1 - (Δt/2)(W f)_1 = 0` is strictly increasing in
    /// `u̇` for every `ω` (`∂f/∂u̇ < 0`), so it has one root `u̇*(ω)`, found by a bracketed
    /// Newton; the torsional residual `r(ω)` at `u̇*(ω)` is continuous (also through
    /// `ω = 0`) and changes sign between `ω → ±∞`, so a bracketed secant/bisection finds a
    /// root next to the guess.
    pub(super) fn nested(
        &self,
        y_lin: [f64; 2],
        y: [f64; 2],
    ) -> std::result::Result<Solved, String> {
        let tol = self.tolerance;
        let mut evals = 0usize;
        let mut ud_guess = y[0];
        let torsional = |w: f64,
                         evals: &mut usize,
                         ud_guess: &mut f64|
         -> std::result::Result<(f64, f64, BitForces), String> {
            let w = if w == 0.0 { 1e-12 } else { w };
            let (ud, f, n) = self.axial_root(y_lin[0], w, *ud_guess)?;
            *evals += n;
            *ud_guess = ud;
            let r = w - y_lin[1] - self.hw[1][0] * f.force - self.hw[1][1] * f.torque;
            Ok((r, ud, f))
        };
        // bracket the root in ω, expanding outward from the guess.
        let w0 = y[1];
        let (r0, ud0, f0) = torsional(w0, &mut evals, &mut ud_guess)?;
        if r0.abs() <= tol * (SCALE[1] + w0.abs()) {
            return Ok(Solved::new([ud0, w0], f0, evals));
        }
        let mut step = 1e-3 * (1.0 + w0.abs());
        let (mut a, mut ra) = (w0, r0);
        let mut b;
        let mut rb;
        let mut k = 0;
        loop {
            // r increases with ω far from the root: step against the sign of the residual.
            b = a - step * ra.signum();
            rb = torsional(b, &mut evals, &mut ud_guess)?.0;
            if ra * rb <= 0.0 {
                break;
            }
            a = b;
            ra = rb;
            step *= 2.0;
            k += 1;
            if k > 200 {
                return Err(format!(
                    "no sign change of the torsional residual near ω = {w0}"
                ));
            }
        }
        // illinois (regula falsi with halving of the retained end) on [a, b]: ra rb <= 0.
        for _ in 0..200 {
            let c = (a * rb - b * ra) / (rb - ra);
            let c = if c.is_finite() && (c - a) * (c - b) < 0.0 {
                c
            } else {
                0.5 * (a + b)
            };
            let (rc, ud, f) = torsional(c, &mut evals, &mut ud_guess)?;
            if rc.abs() <= tol * (SCALE[1] + c.abs()) || (b - a).abs() <= 1e-15 * (1.0 + c.abs()) {
                return Ok(Solved::new([ud, c], f, evals));
            }
            if rc * rb < 0.0 {
                a = b;
                ra = rb;
            } else {
                ra *= 0.5;
            }
            b = c;
            rb = rc;
        }
        Err("the bracketed solve on the bit speed did not converge".into())
    }

    /// the root `u̇*` of the axial equation at fixed `ω` (strictly increasing in `u̇`).
    fn axial_root(
        &self,
        y0: f64,
        w: f64,
        guess: f64,
    ) -> std::result::Result<(f64, BitForces, usize), String> {
        let h = &self.hw;
        let g = |ud: f64| {
            let f = self.law.eval(ud, w);
            (ud - y0 - h[0][0] * f.force - h[0][1] * f.torque, f)
        };
        let dg = |f: &BitForces| 1.0 - h[0][0] * f.jacobian[0][0] - h[0][1] * f.jacobian[1][0];
        let tol = self.tolerance * SCALE[0];
        let (mut x, mut evals) = (guess, 1usize);
        let (mut gx, mut fx) = g(x);
        if !gx.is_finite() {
            return Err(format!("bit law not finite at u̇ = {x}, ω = {w}"));
        }
        // bracket [lo, hi] with g(lo) < 0 < g(hi).
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for _ in 0..200 {
            if gx.abs() <= tol {
                return Ok((x, fx, evals));
            }
            if gx < 0.0 {
                lo = lo.max(x);
            } else {
                hi = hi.min(x);
            }
            let d = dg(&fx);
            let mut next = if d > 0.0 && d.is_finite() {
                x - gx / d
            } else {
                f64::NAN
            };
            if !(next > lo && next < hi) {
                next = match (lo.is_finite(), hi.is_finite()) {
                    (true, true) => 0.5 * (lo + hi),
                    (true, false) => lo + 2.0 * (lo - x).abs().max(SCALE[0]),
                    (false, true) => hi - 2.0 * (hi - x).abs().max(SCALE[0]),
                    (false, false) => x,
                };
            }
            if (next - x).abs() <= 1e-15 * (SCALE[0] + x.abs()) {
                return Ok((next, self.law.eval(next, w), evals + 1));
            }
            x = next;
            (gx, fx) = g(x);
            evals += 1;
            if !gx.is_finite() {
                return Err(format!("bit law not finite at u̇ = {x}, ω = {w}"));
            }
        }
        Err(format!("no root of the axial equation at ω = {w}"))
    }
}
