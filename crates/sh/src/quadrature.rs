//! Fixed quadrature rules: Gauss–Legendre on an interval and a product rule on the sphere.
//!
//! # Definition
//!
//! The Q-point Gauss–Legendre rule on [-1, 1] has nodes x_i (the roots of the Legendre
//! polynomial P_Q) and weights w_i such that
//!
//! ```text
//!   integral_{-1}^{1} p(x) dx = sum_i w_i p(x_i)       exactly for deg p <= 2Q - 1,
//!   w_i = 2 / ((1 - x_i^2) P_Q'(x_i)^2).
//! ```
//!
//! The sphere rule is the product of Gauss–Legendre in z = cos(theta) and the equispaced
//! (trapezoid) rule in phi with 2Q points:
//!
//! ```text
//!   integral_{S^2} f dω ≈ sum_{i,j} w_i (pi / Q) f(sqrt(1 - z_i^2) cos phi_j,
//!                                                 sqrt(1 - z_i^2) sin phi_j, z_i),
//!   phi_j = (j + 0.5) pi / Q,
//! ```
//!
//! exact for every polynomial in (x, y, z) of total degree <= 2Q - 1 (the phi part is exact for
//! trigonometric polynomials of degree < 2Q, the z part for polynomials of degree <= 2Q - 1).
//!
//! # Why this representation?
//!
//! Everything this crate integrates is a low-degree polynomial on the sphere or on a region bounded
//! by great circles, so a Gauss rule of modest order is exact or converges exponentially, and a
//! fixed rule makes every result a deterministic function of its inputs (same bytes on any
//! machine). The nodes are computed by Newton's method on the three-term recurrence from a fixed
//! starting guess, so they are bit-reproducible too.
//!
//! # References
//!
//! - G. H. Golub, J. H. Welsch, "Calculation of Gauss quadrature rules", Math. Comp. 23 (1969).
//! - W. H. Press et al., "Numerical Recipes", 3rd ed., section 4.6 (`gauleg`).

use crate::error::{Error, ErrorKind};
use glam::DVec3;

/// Largest supported Gauss–Legendre order (Newton's method stays accurate well beyond it).
pub const MAX_ORDER: usize = 256;

/// A Gauss–Legendre rule on [-1, 1]: `nodes[i]` with `weights[i]`, nodes ascending.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussLegendre {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl GaussLegendre {
    /// The `order`-point rule, `1 <= order <= MAX_ORDER`.
    pub fn new(order: usize) -> Result<Self, Error> {
        if order == 0 || order > MAX_ORDER {
            return Err(Error::new(
                ErrorKind::InvalidOrder,
                format!(
                    "Gauss-Legendre order {order} is outside 1..={MAX_ORDER}; pick an order in that range"
                ),
            ));
        }
        let n = order;
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        for i in 0..n.div_ceil(2) {
            // Tricomi's initial guess for the i-th root counted from x = 1.
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre_and_derivative(n, x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() <= 1e-16 {
                    break;
                }
            }
            let (_, d) = legendre_and_derivative(n, x);
            if d.is_finite() {
                dp = d;
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[n - 1 - i] = x;
            nodes[i] = -x;
            weights[n - 1 - i] = w;
            weights[i] = w;
        }
        if n % 2 == 1 {
            nodes[n / 2] = 0.0;
        }
        Ok(Self { nodes, weights })
    }

    /// Number of nodes.
    pub fn order(&self) -> usize {
        self.nodes.len()
    }

    /// The nodes in [-1, 1], ascending.
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// The weights; they sum to 2.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The rule mapped to [a, b]: (node, weight) pairs.
    pub fn on_interval(&self, a: f64, b: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(move |(&x, &w)| (mid + half * x, half * w))
    }

    /// Integrate `f` over [a, b] with this rule, summing in node order.
    pub fn integrate(&self, a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
        self.on_interval(a, b).map(|(x, w)| w * f(x)).sum()
    }
}

/// P_n(x) and P_n'(x) by the three-term recurrence.
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let mut p0 = 1.0;
    let mut p1 = x;
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let k = k as f64;
        let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    let d = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, d)
}

/// A product quadrature rule on the unit sphere (see the module docs): unit directions and
/// weights summing to 4 pi, exact for polynomials of total degree <= 2Q - 1.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereRule {
    points: Vec<(DVec3, f64)>,
}

impl SphereRule {
    /// The rule with `order` Gauss–Legendre nodes in z and `2 * order` angles in phi.
    pub fn new(order: usize) -> Result<Self, Error> {
        let gl = GaussLegendre::new(order)?;
        let n_phi = 2 * order;
        let w_phi = 2.0 * std::f64::consts::PI / n_phi as f64;
        let mut points = Vec::with_capacity(order * n_phi);
        for (&z, &wz) in gl.nodes().iter().zip(gl.weights()) {
            let r = (1.0 - z * z).max(0.0).sqrt();
            for j in 0..n_phi {
                let phi = (j as f64 + 0.5) * w_phi;
                points.push((DVec3::new(r * phi.cos(), r * phi.sin(), z), wz * w_phi));
            }
        }
        Ok(Self { points })
    }

    /// (unit direction, weight) pairs.
    pub fn points(&self) -> &[(DVec3, f64)] {
        &self.points
    }

    /// Integrate `f` over the sphere, summing in a fixed order.
    pub fn integrate(&self, mut f: impl FnMut(DVec3) -> f64) -> f64 {
        self.points.iter().map(|&(d, w)| w * f(d)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Q-point rule integrates x^k exactly for k <= 2Q - 1: the integral over [-1, 1] is
    /// 2 / (k + 1) for even k and 0 for odd k.
    #[test]
    fn gauss_legendre_is_exact_to_degree_2q_minus_1() {
        for q in [1, 2, 3, 5, 8, 13, 32, 64] {
            let gl = GaussLegendre::new(q).unwrap();
            for k in 0..2 * q {
                let exact = if k % 2 == 0 {
                    2.0 / (k as f64 + 1.0)
                } else {
                    0.0
                };
                let got = gl.integrate(-1.0, 1.0, |x| x.powi(k as i32));
                assert!((got - exact).abs() < 1e-13, "q={q} k={k}: {got} vs {exact}");
            }
        }
    }

    #[test]
    fn order_zero_and_huge_are_errors() {
        assert_eq!(
            GaussLegendre::new(0).unwrap_err().kind(),
            ErrorKind::InvalidOrder
        );
        assert_eq!(
            GaussLegendre::new(MAX_ORDER + 1).unwrap_err().kind(),
            ErrorKind::InvalidOrder
        );
    }

    /// The sphere rule gives the area 4 pi and the second moments integral z^2 = 4 pi / 3,
    /// integral x^2 y^2 = 4 pi / 15 (exact values of the monomial integrals over S^2).
    #[test]
    fn sphere_rule_moments() {
        let rule = SphereRule::new(4).unwrap();
        let pi = std::f64::consts::PI;
        assert!((rule.integrate(|_| 1.0) - 4.0 * pi).abs() < 1e-13);
        assert!((rule.integrate(|d| d.z * d.z) - 4.0 * pi / 3.0).abs() < 1e-13);
        assert!((rule.integrate(|d| d.x * d.x * d.y * d.y) - 4.0 * pi / 15.0).abs() < 1e-13);
        assert!(rule.integrate(|d| d.x * d.y * d.z).abs() < 1e-13);
    }
}
