//! Error measures for compressed images.
//!
//! ```text
//! RMSLE(a, b) = sqrt( (1 / 3N) * sum over texels t, channels c of (ln(1 + a_tc) - ln(1 + b_tc))^2 )
//! ```
//!
//! The log makes the error relative for bright values and absolute for dark ones, which matches
//! how HDR lightmaps are perceived after exposure; it is the project's BC6H error measure
//! (DESIGN.md, "Measures"). The sum runs in f64 in texel order.

/// RMSLE over all three channels of two equally long images of non-negative values.
/// Returns 0 for empty input; pairs beyond the shorter image are ignored.
pub fn rmsle(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    let mut sum = 0.0f64;
    for (x, y) in a.iter().zip(b) {
        for c in 0..3 {
            let d = f64::from(x[c]).ln_1p() - f64::from(y[c]).ln_1p();
            sum += d * d;
        }
    }
    (sum / (3 * n) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Identical images have zero error; a uniform factor e between 1 + a and 1 + b gives
    /// exactly 1 (every log difference is 1).
    #[test]
    fn rmsle_known_values() {
        let a = vec![[0.0f32, 1.0, 3.0]; 5];
        assert_eq!(rmsle(&a, &a), 0.0);
        let e = std::f64::consts::E;
        let b: Vec<[f32; 3]> = a
            .iter()
            .map(|p| p.map(|v| ((1.0 + f64::from(v)) * e - 1.0) as f32))
            .collect();
        assert!((rmsle(&a, &b) - 1.0).abs() < 1e-6);
    }
}
