//! A texel's rounds of samples as statistics: the adaptive stopping test and the variance of
//! its estimate (the maths is the `integrator` module's, "Adaptive sampling" and "After the
//! bake"). Every function reads only the texel's own round or batch means: the same decision
//! and the same bytes on any thread count.

use crate::settings::ROUND;

/// Samples per batch of the variance estimate of a texel that takes a single round (at most
/// [`ROUND`] samples, `[bake] samples = 16` or fewer): an aligned block of 4 samples of the
/// gather's (0, 2)-sequence is a (0, 2, 2)-net, stratified on its own as a round is.
pub(crate) const BATCH: u32 = 4;
const _: () = assert!(ROUND.is_multiple_of(BATCH));

/// Batches of [`BATCH`] samples in a round.
pub(crate) const BATCHES: usize = (ROUND / BATCH) as usize;

/// The variance of a texel's `E_N` luminance estimate after `n` samples: over two or more
/// rounds, the batch-means variance of the round means `round_means` over their number; within
/// a single round, the same of its whole batches of [`BATCH`] samples (`batch_sums`, the
/// first round's sums per batch), so that a bake of 16 samples or fewer still tells the filter
/// across texels how noisy each texel is (its samples beyond the last whole batch count in
/// the mean, not in the estimate). 0 with fewer than two rounds or batches.
pub(crate) fn texel_variance(round_means: &[f64], batch_sums: &[f64; BATCHES], n: u32) -> f32 {
    if round_means.len() >= 2 {
        return mean_variance(round_means);
    }
    let means = batch_sums.map(|s| s / BATCH as f64);
    mean_variance(&means[..((n / BATCH) as usize).min(BATCHES)])
}

/// The variance of the mean of the rounds whose means are `means`: their batch-means variance
/// over their number (0 with fewer than two rounds, or where it is not finite).
fn mean_variance(means: &[f64]) -> f32 {
    match batch_means(means) {
        Some((_, var)) if var.is_finite() => (var / means.len() as f64) as f32,
        _ => 0.0,
    }
}

/// The stopping test of the module doc (asked once `min_samples` are taken): over the round
/// means `means` of a texel's `E_N` luminance, the batch-means standard error with its
/// variance raised to the 99% upper confidence bound, relative to the mean, at most `target`;
/// or, with `stop_black`, every round black (see "Black texels"). A texel whose mean is not
/// positive otherwise never passes.
pub(crate) fn converged(means: &[f64], target: f32, stop_black: bool) -> bool {
    let r = means.len();
    let Some((m, var)) = batch_means(means) else {
        return false;
    };
    if stop_black && means.iter().all(|&x| x == 0.0) {
        return true;
    }
    if !(m.is_finite() && var.is_finite() && m > 0.0) {
        // No light seen yet: a black texel, or one whose light comes by a path not found yet;
        // only `max_samples` tells them apart.
        return false;
    }
    (var / (r as f64 * chi2_quantile_ratio(r - 1))).sqrt() <= target as f64 * m
}

/// The mean of round means `means` and their batch-means variance
/// `sum_r (m_r - m)^2 / (R - 1)`; `None` with fewer than two rounds.
fn batch_means(means: &[f64]) -> Option<(f64, f64)> {
    let r = means.len();
    if r < 2 {
        return None;
    }
    let m = means.iter().sum::<f64>() / r as f64;
    let var = means.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (r - 1) as f64;
    Some((m, var))
}

/// `q_k / k` with `q_k` the 1% quantile of a chi-square of `k` degrees of freedom, by
/// Wilson and Hilferty's cube: `q_k / k ~ (1 - a - 2.3263 sqrt(a))^3`, `a = 2 / (9 k)`
/// (2.3263: the standard normal's 99% quantile), the base clamped to at least 0.1. Below the
/// true quantile at `k = 2` to 6 (0.0015 at `k = 2`, true 0.010; 0.025 at `k = 3`, true
/// 0.038: more agreement asked, not less), within 4% from `k = 7` and 1% from `k = 15`; at
/// `k = 1` the clamp gives 0.001 (true 0.00016: a 32x rather than 80x bound after 2 rounds).
fn chi2_quantile_ratio(k: usize) -> f64 {
    let a = 2.0 / (9.0 * k as f64);
    (1.0 - a - 2.3263 * a.sqrt()).max(0.1).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A texel's variance: over its rounds when it has two or more; within a single round,
    /// over the round's whole batches of 4 (batch means 1, 3, 1, 3: sample variance 4/3,
    /// over 4 batches 1/3); none from one batch.
    #[test]
    fn texel_variance_of_rounds_or_of_one_round_s_batches() {
        let batches = [4.0, 12.0, 4.0, 12.0];
        assert!((texel_variance(&[2.0], &batches, 16) - 1.0 / 3.0).abs() < 1e-7);
        // 10 samples: two whole batches (means 1 and 3: variance 2, over 2 batches 1).
        assert!((texel_variance(&[2.0], &[4.0, 12.0, 2.0, 0.0], 10) - 1.0).abs() < 1e-7);
        assert_eq!(texel_variance(&[2.0], &[4.0, 2.0, 0.0, 0.0], 6), 0.0);
        // Two rounds: the rounds' estimate (means 1 and 3: variance 2, over 2 rounds 1), the
        // first round's batches unread.
        assert!((texel_variance(&[1.0, 3.0], &[4.0; 4], 32) - 1.0).abs() < 1e-7);
    }

    /// The stopping rule: identical rounds converge at once; rounds spread by 10% around 1
    /// need enough of them for the 99% bound of the standard error to reach the target; a
    /// texel that has seen no light (all rounds 0, or a cancelling mean) never converges,
    /// unless black texels stop and every round is 0.
    #[test]
    fn stopping_rule() {
        for stop_black in [false, true] {
            let converged = |means: &[f64], target| converged(means, target, stop_black);
            assert!(converged(&[2.0, 2.0], 0.01));
            assert!(!converged(&[2.0], 0.5));
            // se = 0.1 / sqrt(2) = 0.071, bound 0.071 / sqrt(0.001) = 2.2.
            assert!(!converged(&[0.9, 1.1], 0.5));
            // 8 rounds: se = 0.1069 / sqrt(8) = 0.0378; q_7 / 7 = 0.170: bound 0.0917.
            let eight = [0.9, 1.1, 0.9, 1.1, 0.9, 1.1, 0.9, 1.1];
            assert!(!converged(&eight, 0.09));
            assert!(converged(&eight, 0.1));
            assert_eq!(converged(&[0.0, 0.0], 0.01), stop_black);
            assert!(!converged(&[0.0], 0.01), "one round: no error estimate yet");
            assert!(!converged(&[0.0, 1.0, -1.0], 0.01));
        }
        // Against tabulated chi-square 1% quantiles: close from k = 7 on, low (safe) at 2 and
        // 3; at k = 1 the clamp's 0.001 is above the true 0.00016.
        for (k, q) in [(7, 1.239), (15, 5.229), (63, 39.86)] {
            let r = chi2_quantile_ratio(k);
            assert!((r * k as f64 / q - 1.0).abs() < 0.045, "k {k}: {r}");
        }
        for (k, q) in [(2, 0.0201), (3, 0.115)] {
            assert!(chi2_quantile_ratio(k) * k as f64 <= q, "k {k}");
        }
    }
}
