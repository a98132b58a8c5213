//! the bit solve of one time step (SPEC 3): with the linear part of the step known, the bit
//! velocities `y = (u̇_bit, ω_bit)` solve the `2 x 2` nonlinear system
//! `r(y) = y - y_lin - Δt/2 W f(y) = 0` (`W = P H Pᵀ`, see [`crate::newmark`]), by a damped
//! Newton iteration on `N = ∂r/∂y = I - Δt/2 W ∂f/∂y`, and near stick by the bracketed
//! fallback of [`super::fallback`]. non-convergence is an error, never a silent result.
//!
//! the first iteration of a step is cheap to prepare ahead: from the step's guess `y_g`
//! alone, with `N = N(y_g)` and `c = y_g - Δt/2 W f(y_g)`, the residual at the guess is
//! `c - y_lin` and the Newton iterate `y_g - N⁻¹ (c - y_lin) = p + N⁻¹ y_lin`
//! (`p = y_g - N⁻¹ c`). [`FirstIteration::at_guess`] computes `f(y_g)`, `N⁻¹`, `c` and `p`
//! while the previous step runs; once `y_lin` is known, [`FirstIteration::iterate`] costs two
//! multiply-adds and one evaluation of the law, and [`BitSolver::conclude`] accepts the
//! iterate or runs the full solve. the first iteration is written once over [`Real`]: for one
//! realization (`f64`) or for a batch lane by lane.

use super::law::{BitForces, BitRock};
use crate::kernels::lanes::{Mask, Pack, Real};
use crate::params::IntegrationParams;

/// newton iterations tried before the bracketed fallback.
const NEWTON_BEFORE_FALLBACK: usize = 25;

/// velocity scales of the convergence test: 1 mm/s and 1 rad/s.
pub(super) const SCALE: [f64; 2] = [1e-3, 1.0];

/// the Newton matrix `N = I - Δt/2 W ∂f/∂y` of `r(y)`, from `hw = Δt/2 W` and the law's
/// jacobian `∂f/∂y`.
#[inline(always)]
fn newton_matrix<R: Real>(hw: &[[R; 2]; 2], j: &[[R; 2]; 2]) -> [[R; 2]; 2] {
    let one = R::splat(1.0);
    let h = hw;
    [
        [
            one - (h[0][0] * j[0][0] + h[0][1] * j[1][0]),
            -(h[0][0] * j[0][1] + h[0][1] * j[1][1]),
        ],
        [
            -(h[1][0] * j[0][0] + h[1][1] * j[1][0]),
            one - (h[1][0] * j[0][1] + h[1][1] * j[1][1]),
        ],
    ]
}

/// the residual `r(y) = y - y_lin - Δt/2 W f` of the bit solve.
#[inline(always)]
fn residual<R: Real>(hw: &[[R; 2]; 2], y: [R; 2], y_lin: [R; 2], f: [R; 2]) -> [R; 2] {
    let h = hw;
    [
        y[0] - y_lin[0] - h[0][0] * f[0] - h[0][1] * f[1],
        y[1] - y_lin[1] - h[1][0] * f[0] - h[1][1] * f[1],
    ]
}

/// a solved step: the bit velocities `y`, the law there (its jacobian NaN when the solve did
/// not need it) and the number of Newton iterations.
#[derive(Debug, Clone, Copy)]
pub struct Solved {
    pub y: [f64; 2],
    pub forces: BitForces,
    pub iterations: usize,
}

impl Solved {
    #[inline(always)]
    pub(super) fn new(y: [f64; 2], forces: BitForces, iterations: usize) -> Self {
        Self {
            y,
            forces,
            iterations,
        }
    }
}

/// what the first Newton iteration of a step needs of its guess `y_g` alone: `f(y_g)` with
/// its jacobian, `c = y_g - Δt/2 W f(y_g)`, `N⁻¹` and `p = y_g - N⁻¹ c`.
#[derive(Debug, Clone, Copy)]
pub struct AtGuess<R = f64> {
    pub guess: [R; 2],
    pub forces: BitForces<R>,
    c: [R; 2],
    inverse: [[R; 2]; 2],
    p: [R; 2],
}

/// the first Newton iterate once `y_lin` is known: the residual `r` at the guess, the
/// iterate `y_t = p + N⁻¹ y_lin`, the forces `f(y_t)` and the residual `r_t` there.
#[derive(Debug, Clone, Copy)]
pub struct Iterate<R = f64> {
    r: [R; 2],
    yt: [R; 2],
    ft: [R; 2],
    rt: [R; 2],
}

/// the bit problems of the steps of one realization (`R = f64`) or of a batch, lane `l`
/// holding realization `l`: the law, the germs `G_b`, `Δt/2 W` and the tolerance.
#[derive(Debug, Clone, Copy)]
pub struct FirstIteration<R = f64> {
    law: BitRock,
    germ: Option<[[R; 2]; 2]>,
    hw: [[R; 2]; 2],
    tolerance: f64,
}

/// the end of a step in the lanes where the first iteration decides it
/// ([`FirstIteration::conclude`]): `y` and the forces there, the lanes that accept the
/// guess, those that accept the iterate; the other lanes need [`BitSolver::solve`].
#[derive(Debug, Clone, Copy)]
pub struct Concluded<R = f64> {
    pub y: [R; 2],
    pub forces: [R; 2],
    pub guess: Mask,
    pub iterate: Mask,
}

impl<R: Real> FirstIteration<R> {
    /// the lanes of `solvers`, which share the law's constants and are either all random
    /// (`G_b` given) or all mean (`None` if the first is).
    #[inline(always)]
    pub fn of<const N: usize>(solvers: [&BitSolver; N]) -> Self
    where
        R: Pack<N>,
    {
        let law = solvers[0].law;
        let pack = |f: &dyn Fn(&BitSolver) -> f64| R::pack(std::array::from_fn(|l| f(solvers[l])));
        let germ = law.germ.map(|_| {
            let g = |i: usize, j: usize| pack(&|s| s.law.germ.expect("uniform law")[i][j]);
            [[g(0, 0), g(0, 1)], [g(1, 0), g(1, 1)]]
        });
        let h = |i: usize, j: usize| pack(&|s| s.hw[i][j]);
        Self {
            law,
            germ,
            hw: [[h(0, 0), h(0, 1)], [h(1, 0), h(1, 1)]],
            tolerance: solvers[0].tolerance,
        }
    }

    /// [`BitSolver::conclude`] in every lane at once, without the full solve: the guess where
    /// it already solves the step, the iterate where it decreases the residual below the
    /// tolerance (the same tests, in the same arithmetic).
    #[inline(always)]
    pub fn conclude(&self, y_lin: [R; 2], at: &AtGuess<R>, it: &Iterate<R>) -> Concluded<R> {
        let finite2 = |x: [R; 2]| x[0].finite() & x[1].finite();
        let usable = at.forces.force.finite()
            & at.forces.torque.finite()
            & finite2(at.inverse[0])
            & finite2(at.inverse[1])
            & finite2(at.p);
        let s = [
            R::splat(SCALE[0]) + y_lin[0].abs(),
            R::splat(SCALE[1]) + y_lin[1].abs(),
        ];
        let tol = R::splat(self.tolerance);
        let small = |r: [R; 2]| r[0].abs().le(tol * s[0]) & r[1].abs().le(tol * s[1]);
        let norm = |a: [R; 2]| Real::max(a[0].abs() * s[1], a[1].abs() * s[0]);
        let small_r = small(it.r);
        let guess = usable & small_r;
        let iterate =
            usable & !small_r & finite2(it.ft) & norm(it.rt).lt(norm(it.r)) & small(it.rt);
        let pick = |a: R, b: R| R::select(guess, a, b);
        Concluded {
            y: [pick(at.guess[0], it.yt[0]), pick(at.guess[1], it.yt[1])],
            forces: [
                pick(at.forces.force, it.ft[0]),
                pick(at.forces.torque, it.ft[1]),
            ],
            guess,
            iterate,
        }
    }

    /// `f(y_g)`, `N⁻¹`, `c` and `p` at the guess `y_g`, lane by lane.
    #[inline(always)]
    pub fn at_guess(&self, guess: [R; 2]) -> AtGuess<R> {
        let one = R::splat(1.0);
        let f = self.law.eval_of(guess[0], guess[1], self.germ);
        let h = &self.hw;
        let [[a00, a01], [a10, a11]] = newton_matrix(h, &f.jacobian);
        let inv_det = one / (a00 * a11 - a01 * a10);
        let inverse = [
            [a11 * inv_det, -a01 * inv_det],
            [-a10 * inv_det, a00 * inv_det],
        ];
        let c = [
            guess[0] - (h[0][0] * f.force + h[0][1] * f.torque),
            guess[1] - (h[1][0] * f.force + h[1][1] * f.torque),
        ];
        let p = [
            guess[0] - (inverse[0][0] * c[0] + inverse[0][1] * c[1]),
            guess[1] - (inverse[1][0] * c[0] + inverse[1][1] * c[1]),
        ];
        AtGuess {
            guess,
            forces: f,
            c,
            inverse,
            p,
        }
    }

    /// the Newton iterate of `at` once `y_lin` is known, lane by lane: two multiply-adds and
    /// one evaluation of the law (forces only).
    #[inline(always)]
    pub fn iterate(&self, at: &AtGuess<R>, y_lin: [R; 2]) -> Iterate<R> {
        let r = [at.c[0] - y_lin[0], at.c[1] - y_lin[1]];
        let m = &at.inverse;
        let yt = [
            at.p[0] + (m[0][0] * y_lin[0] + m[0][1] * y_lin[1]),
            at.p[1] + (m[1][0] * y_lin[0] + m[1][1] * y_lin[1]),
        ];
        let f = self.law.eval_of(yt[0], yt[1], self.germ);
        let ft = [f.force, f.torque];
        let rt = residual(&self.hw, yt, y_lin, ft);
        Iterate { r, yt, ft, rt }
    }
}

/// the `2 x 2` bit problem of the steps of one realization.
#[derive(Debug, Clone)]
pub struct BitSolver {
    pub law: BitRock,
    /// `Δt/2 W`.
    pub hw: [[f64; 2]; 2],
    /// relative tolerance on the scaled residual.
    pub tolerance: f64,
    pub max_iterations: usize,
}

impl BitSolver {
    /// the solver of `law` with `hw = Δt/2 W` and the Newton settings of `integration`.
    pub fn new(law: BitRock, hw: [[f64; 2]; 2], integration: &IntegrationParams) -> Self {
        Self {
            law,
            hw,
            tolerance: integration.newton_tolerance,
            max_iterations: integration.newton_max_iterations,
        }
    }

    /// whether `|r_k| ≤ tol s_k` for both components (`s_k = scale_k + |y_lin,k|`).
    #[inline(always)]
    pub(super) fn small(&self, r: [f64; 2], s: [f64; 2]) -> bool {
        r[0].abs() <= self.tolerance * s[0] && r[1].abs() <= self.tolerance * s[1]
    }

    /// whether `a` is smaller than `b` in the scaled max-norm `max_k |r_k| / s_k`
    /// (cross-multiplied by `s_0 s_1`: no division).
    #[inline(always)]
    fn smaller(a: [f64; 2], b: [f64; 2], s: [f64; 2]) -> bool {
        (a[0].abs() * s[1]).max(a[1].abs() * s[0]) < (b[0].abs() * s[1]).max(b[1].abs() * s[0])
    }

    /// the full solve of lane `l` (this solver's realization) from the guess of `at`, where
    /// [`FirstIteration::conclude`] did not decide the step.
    #[inline(always)]
    pub fn solve_from<R: Real>(
        &self,
        y_lin: [f64; 2],
        at: &AtGuess<R>,
        l: usize,
    ) -> std::result::Result<Solved, String> {
        let v = |x: [R; 2]| [x[0].lane(l), x[1].lane(l)];
        let forces = BitForces {
            force: at.forces.force.lane(l),
            torque: at.forces.torque.lane(l),
            jacobian: [v(at.forces.jacobian[0]), v(at.forces.jacobian[1])],
        };
        self.solve(y_lin, v(at.guess), forces)
    }

    /// solves `y = y_lin + Δt/2 W f(y)` from the guess `y`, with `f = law(y)` (which the caller
    /// may evaluate early, off the critical path). a backtracking line search keeps the
    /// iteration away from the singularity of the law at `ω = 0`, and the bracketed fallback
    /// takes over when Newton fails; failure to converge is an error.
    #[inline(always)]
    pub fn solve(
        &self,
        y_lin: [f64; 2],
        y: [f64; 2],
        f: BitForces,
    ) -> std::result::Result<Solved, String> {
        match self.newton(y_lin, y, f, self.max_iterations.min(NEWTON_BEFORE_FALLBACK)) {
            Ok(r) => Ok(r),
            Err(first) => self
                .nested(y_lin, y)
                .map_err(|second| format!("{first}; bracketed fallback: {second}")),
        }
    }

    /// damped 2-D Newton on the two bit velocities, from `y` with `f = law(y)`.
    #[inline(always)]
    fn newton(
        &self,
        y_lin: [f64; 2],
        mut y: [f64; 2],
        mut f: BitForces,
        max_iterations: usize,
    ) -> std::result::Result<Solved, String> {
        if !(f.force.is_finite() && f.torque.is_finite()) {
            y = y_lin;
            f = self.law.eval(y[0], y[1]);
        }
        let s = [SCALE[0] + y_lin[0].abs(), SCALE[1] + y_lin[1].abs()];
        let mut fv = [f.force, f.torque];
        let mut r = residual(&self.hw, y, y_lin, fv);
        if self.small(r, s) {
            return Ok(Solved::new(y, f, 0));
        }
        for it in 0..max_iterations {
            if it > 0 {
                // the jacobian at the new iterate (the last step evaluated the forces only).
                f = self.law.eval(y[0], y[1]);
            }
            let [[a00, a01], [a10, a11]] = newton_matrix(&self.hw, &f.jacobian);
            let det = a00 * a11 - a01 * a10;
            if !(det.is_finite() && det != 0.0) {
                return Err(format!(
                    "singular Newton matrix at u̇ = {}, ω = {}",
                    y[0], y[1]
                ));
            }
            let inv_det = 1.0 / det;
            let d = [
                (-r[0] * a11 + r[1] * a01) * inv_det,
                (r[0] * a10 - r[1] * a00) * inv_det,
            ];
            // the full step first; halve it while the residual does not decrease.
            let mut lam = 1.0;
            let mut yt = [y[0] + d[0], y[1] + d[1]];
            let (ft, rt) = loop {
                let ft = self.law.forces(yt[0], yt[1]);
                if ft[0].is_finite() && ft[1].is_finite() {
                    let rt = residual(&self.hw, yt, y_lin, ft);
                    if Self::smaller(rt, r, s) || lam < 1.0 / 1024.0 {
                        break (ft, rt);
                    }
                }
                lam *= 0.5;
                if lam < 1e-6 {
                    return Err(format!("line search failed at u̇ = {}, ω = {}", y[0], y[1]));
                }
                yt = [y[0] + lam * d[0], y[1] + lam * d[1]];
            };
            // converged when the scaled residual is below the tolerance (quadratic convergence
            // makes one step from the predictor enough in smooth phases) or the step is.
            let converged = self.small(rt, s)
                || ((lam * d[0]).abs() <= self.tolerance * (SCALE[0] + yt[0].abs())
                    && (lam * d[1]).abs() <= self.tolerance * (SCALE[1] + yt[1].abs()));
            y = yt;
            fv = ft;
            r = rt;
            if converged {
                return Ok(Solved::new(y, BitForces::without_jacobian(fv), it + 1));
            }
        }
        let rn = (r[0] / s[0]).abs().max((r[1] / s[1]).abs());
        Err(format!(
            "no convergence in {max_iterations} iterations (u̇ = {}, ω = {}, scaled residual {rn:e})",
            y[0], y[1]
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    /// the solver of the paper's law with a coupling `Δt/2 W` of the size of the 13-mode
    /// model's (Δt = 1e-3 s), random or mean.
    fn solver(germ: Option<[[f64; 2]; 2]>) -> BitSolver {
        let p = Params::paper();
        let hw = [[2.0e-7, -3.0e-8], [-3.0e-8, 4.0e-4]];
        BitSolver::new(BitRock::new(&p.bit_rock, germ), hw, &p.integration)
    }

    /// `|r(y)|` scaled as the convergence test scales it.
    fn scaled_residual(s: &BitSolver, y_lin: [f64; 2], y: [f64; 2]) -> f64 {
        let f = s.law.forces(y[0], y[1]);
        let r = residual(&s.hw, y, y_lin, f);
        (r[0] / (SCALE[0] + y_lin[0].abs()))
            .abs()
            .max((r[1] / (SCALE[1] + y_lin[1].abs())).abs())
    }

    #[test]
    fn the_solution_is_a_root_of_the_residual() {
        // normal drilling, slow rotation, near stick and a bit turning backwards.
        let germ = Some([[1.01, 0.004], [0.004, 0.99]]);
        for g in [None, germ] {
            let s = solver(g);
            for y_lin in [[3.2e-3, 10.0], [1e-3, 1.0], [2e-3, 0.05], [5e-4, -0.2]] {
                let f = s.law.eval(y_lin[0], y_lin[1]);
                let out = s.solve(y_lin, y_lin, f).unwrap();
                let r = scaled_residual(&s, y_lin, out.y);
                assert!(r <= 1e-9, "y_lin {y_lin:?}: scaled residual {r:e}");
            }
        }
    }

    #[test]
    fn the_prepared_first_iteration_ends_where_the_full_solve_does() {
        let s = solver(Some([[1.02, 0.01], [0.01, 0.97]]));
        let first = FirstIteration::<f64>::of([&s]);
        for (y_lin, guess) in [
            ([3.2e-3, 10.0], [3.19e-3, 10.01]),
            ([3.2e-3, 10.0], [3.2e-3, 10.0]),
            ([1e-3, 0.05], [2e-3, 0.5]),
        ] {
            let at = first.at_guess(guess);
            let it = first.iterate(&at, y_lin);
            let c = first.conclude(y_lin, &at, &it);
            let a = if c.guess | c.iterate != 0 {
                c.y
            } else {
                s.solve_from(y_lin, &at, 0).unwrap().y
            };
            let b = s
                .solve(y_lin, guess, s.law.eval(guess[0], guess[1]))
                .unwrap();
            assert!(scaled_residual(&s, y_lin, a) <= 1e-9);
            for ((x, y), scale) in a.iter().zip(b.y).zip(SCALE) {
                assert!((x - y).abs() <= 1e-9 * (scale + y.abs()));
            }
        }
    }

    #[test]
    fn the_newton_matrix_is_the_jacobian_of_the_residual() {
        // N = ∂r/∂y by finite differences of r(y) = y - y_lin - Δt/2 W f(y).
        let s = solver(Some([[1.02, 0.01], [0.01, 0.97]]));
        let (y_lin, y) = ([3e-3, 9.0], [3.1e-3, 9.2]);
        let n = newton_matrix(&s.hw, &s.law.eval(y[0], y[1]).jacobian);
        let h = [1e-9, 1e-6];
        for k in 0..2 {
            let (mut p, mut m) = (y, y);
            p[k] += h[k];
            m[k] -= h[k];
            let rp = residual(&s.hw, p, y_lin, s.law.forces(p[0], p[1]));
            let rm = residual(&s.hw, m, y_lin, s.law.forces(m[0], m[1]));
            for i in 0..2 {
                let fd = (rp[i] - rm[i]) / (2.0 * h[k]);
                assert!(
                    (fd - n[i][k]).abs() <= 1e-5 * fd.abs().max(1e-3),
                    "N[{i}][{k}]"
                );
            }
        }
    }
}
