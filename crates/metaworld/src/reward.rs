//! Reward shaping utilities of Meta-World's v2 rewards (originally dm_control's
//! `tolerance`), re-derived: `tolerance` is 1 inside `bounds` and decays with a
//! sigmoid of the distance to the nearest bound measured in units of `margin`,
//! reaching `value_at_margin` (0.1) at one margin.

/// The sigmoids Meta-World's rewards use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sigmoid {
    Gaussian,
    LongTail,
    Reciprocal,
    Linear,
    Quadratic,
    Hyperbolic,
    Cosine,
    TanhSquared,
}

const DEFAULT_VALUE_AT_MARGIN: f64 = 0.1;

fn sigmoid(x: f64, value_at_1: f64, kind: Sigmoid) -> f64 {
    match kind {
        Sigmoid::Gaussian => {
            let scale = (-2.0 * value_at_1.ln()).sqrt();
            (-0.5 * (x * scale).powi(2)).exp()
        }
        Sigmoid::LongTail => {
            let scale = (1.0 / value_at_1 - 1.0).sqrt();
            1.0 / ((x * scale).powi(2) + 1.0)
        }
        Sigmoid::Reciprocal => {
            let scale = 1.0 / value_at_1 - 1.0;
            1.0 / (x.abs() * scale + 1.0)
        }
        Sigmoid::Hyperbolic => {
            let scale = (1.0 / value_at_1).acosh();
            1.0 / (x * scale).cosh()
        }
        Sigmoid::Cosine => {
            let scaled = x * ((2.0 * value_at_1 - 1.0).acos() / std::f64::consts::PI);
            if scaled.abs() < 1.0 {
                (1.0 + (std::f64::consts::PI * scaled).cos()) / 2.0
            } else {
                0.0
            }
        }
        Sigmoid::Linear => {
            let scaled = x * (1.0 - value_at_1);
            if scaled.abs() < 1.0 {
                1.0 - scaled
            } else {
                0.0
            }
        }
        Sigmoid::Quadratic => {
            let scaled = x * (1.0 - value_at_1).sqrt();
            if scaled.abs() < 1.0 {
                1.0 - scaled * scaled
            } else {
                0.0
            }
        }
        Sigmoid::TanhSquared => {
            let scale = (1.0 - value_at_1).sqrt().atanh();
            1.0 - (x * scale).tanh().powi(2)
        }
    }
}

/// 1 when `lower <= x <= upper`, otherwise a sigmoid of the distance to the
/// nearest bound divided by `margin` (0 outside when `margin == 0`).
pub fn tolerance(x: f64, bounds: (f64, f64), margin: f64, kind: Sigmoid) -> f64 {
    tolerance_at(x, bounds, margin, kind, DEFAULT_VALUE_AT_MARGIN)
}

/// [`tolerance`] with an explicit value at one margin.
pub fn tolerance_at(x: f64, bounds: (f64, f64), margin: f64, kind: Sigmoid, value_at_margin: f64) -> f64 {
    let (lower, upper) = bounds;
    debug_assert!(lower <= upper, "lower bound must be <= upper bound");
    debug_assert!(margin >= 0.0, "margin must be non-negative");
    let in_bounds = lower <= x && x <= upper;
    if in_bounds {
        return 1.0;
    }
    if margin == 0.0 {
        return 0.0;
    }
    let d = if x < lower { lower - x } else { x - upper } / margin;
    sigmoid(d, value_at_margin, kind)
}

/// 0 inside `bounds`, rising towards 1 outside (reciprocal by default in Meta-World).
pub fn inverse_tolerance(x: f64, bounds: (f64, f64), margin: f64, kind: Sigmoid) -> f64 {
    1.0 - tolerance_at(x, bounds, margin, kind, 0.0)
}

/// The Hamacher t-norm `a b / (a + b - a b)` (0 when both are 0).
pub fn hamacher_product(a: f64, b: f64) -> f64 {
    debug_assert!((0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b), "a={a}, b={b} must be in [0, 1]");
    let denominator = a + b - a * b;
    if denominator > 0.0 {
        a * b / denominator
    } else {
        0.0
    }
}

/// Inside the box spanned by `zero` and `one`: the product of the per-axis
/// fractions of the way from `zero` to `one`; outside: 1.
pub fn rect_prism_tolerance(curr: [f64; 3], zero: [f64; 3], one: [f64; 3]) -> f64 {
    let in_range = |a: f64, b: f64, c: f64| if c >= b { b <= a && a <= c } else { c <= a && a <= b };
    if (0..3).all(|i| in_range(curr[i], zero[i], one[i])) {
        (0..3).map(|i| (curr[i] - zero[i]) / (one[i] - zero[i])).product()
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerance_is_one_inside_and_value_at_margin_one_margin_out() {
        for kind in
            [Sigmoid::Gaussian, Sigmoid::LongTail, Sigmoid::Reciprocal, Sigmoid::Hyperbolic, Sigmoid::TanhSquared]
        {
            assert_eq!(tolerance(0.5, (0.0, 1.0), 0.3, kind), 1.0);
            let v = tolerance(1.3, (0.0, 1.0), 0.3, kind);
            assert!((v - 0.1).abs() < 1e-12, "{kind:?}: {v}");
            let v = tolerance(-0.3, (0.0, 1.0), 0.3, kind);
            assert!((v - 0.1).abs() < 1e-12, "{kind:?}: {v}");
        }
        assert_eq!(tolerance(2.0, (0.0, 1.0), 0.0, Sigmoid::LongTail), 0.0);
    }

    #[test]
    fn long_tail_matches_closed_form() {
        // 1 / ((d * sqrt(9))^2 + 1) with d = 0.5 / 0.25 = 2  ->  1 / 37
        let v = tolerance(1.5, (0.0, 1.0), 0.25, Sigmoid::LongTail);
        assert!((v - 1.0 / 37.0).abs() < 1e-15);
    }

    #[test]
    fn hamacher_product_values() {
        assert_eq!(hamacher_product(0.0, 0.0), 0.0);
        assert_eq!(hamacher_product(1.0, 0.3), 0.3);
        assert!((hamacher_product(0.5, 0.5) - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn rect_prism() {
        assert_eq!(rect_prism_tolerance([2.0, 0.0, 0.0], [0.0; 3], [1.0; 3]), 1.0);
        assert!((rect_prism_tolerance([0.5, 0.5, 0.5], [0.0; 3], [1.0; 3]) - 0.125).abs() < 1e-15);
    }
}
