//! The paper's metrics (eq. 2) and Continual World's forward transfer.
//!
//! `R[i][j]`: success rate on task j right after learning task i.
//! `R_single[j]`: success rate of task j learned from scratch (same budget).
//! - Negative transfer `NT_tau = R_single[tau] - R[tau][tau]`, reported as the mean over tau.
//! - Forgetting `F_{tau,i} = max_{l in i..tau-1} R[l][i] - R[tau][i]` for i < tau,
//!   reported as the mean of `F_{T,i}` over the tasks before the last.
//! - Average success: mean of the last row.
//! - Forward transfer (Continual World): `FT_i = (AUC_i - AUC_i^ref) / (1 - AUC_i^ref)`,
//!   AUC the normalised area under task i's success curve during its own training.

use serde::{Deserialize, Serialize};

/// A success matrix with its task names.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SuccessMatrix {
    /// Task names, in sequence order.
    pub tasks: Vec<String>,
    /// Rows filled so far: `r[i][j]` after learning task i.
    pub r: Vec<Vec<f64>>,
}

/// Negative transfer per task (`None` where no reference or row exists).
pub fn negative_transfer(r: &[Vec<f64>], single: &[Option<f64>]) -> Vec<Option<f64>> {
    (0..single.len()).map(|t| Some(single[t]? - *r.get(t)?.get(t)?)).collect()
}

/// Forgetting `F_{tau,i}` for every i < tau, with tau the last row of `r`.
pub fn forgetting(r: &[Vec<f64>]) -> Vec<f64> {
    let Some(tau) = r.len().checked_sub(1) else { return Vec::new() };
    (0..tau)
        .map(|i| {
            let best = (i..tau).map(|l| r[l][i]).fold(f64::NEG_INFINITY, f64::max);
            best - r[tau][i]
        })
        .collect()
}

/// Mean of the last row (every task of the sequence, learned or not).
pub fn average_success(r: &[Vec<f64>]) -> Option<f64> {
    r.last().map(|row| mean(row.iter().copied()))
}

/// Normalised area under a success curve sampled at equally spaced points
/// (trapezoid rule; a single point is its own value).
pub fn auc(curve: &[f64]) -> Option<f64> {
    match curve.len() {
        0 => None,
        1 => Some(curve[0]),
        n => Some(curve.windows(2).map(|w| 0.5 * (w[0] + w[1])).sum::<f64>() / (n - 1) as f64),
    }
}

/// Continual World's forward transfer of one task; `None` when the reference
/// AUC is 1 (the ratio is undefined) or a curve is missing.
pub fn forward_transfer(curve: &[f64], reference: &[f64]) -> Option<f64> {
    let (a, r) = (auc(curve)?, auc(reference)?);
    (r < 1.0).then(|| (a - r) / (1.0 - r))
}

/// Mean of the values present.
pub fn mean_present(v: &[Option<f64>]) -> Option<f64> {
    let p: Vec<f64> = v.iter().flatten().copied().collect();
    (!p.is_empty()).then(|| mean(p.into_iter()))
}

fn mean(it: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = it.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// The Table-1 row of one run.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    /// Mean success over all tasks after the last task.
    pub average_success: Option<f64>,
    /// Mean negative transfer (needs single-task references).
    pub negative_transfer: Option<f64>,
    /// Per-task negative transfer.
    pub negative_transfer_per_task: Vec<Option<f64>>,
    /// Mean forgetting `F_{T,i}` over i < T.
    pub forgetting: Option<f64>,
    /// Per-task forgetting `F_{T,i}`.
    pub forgetting_per_task: Vec<f64>,
    /// Mean forward transfer (needs reference curves).
    pub forward_transfer: Option<f64>,
    /// Per-task forward transfer.
    pub forward_transfer_per_task: Vec<Option<f64>>,
}

/// Computes every metric from R, the references and the training curves.
pub fn summarize(
    r: &[Vec<f64>],
    single: &[Option<f64>],
    curves: &[Vec<f64>],
    ref_curves: &[Option<Vec<f64>>],
) -> Summary {
    let nt = negative_transfer(r, single);
    let f = forgetting(r);
    let ft: Vec<Option<f64>> =
        curves.iter().enumerate().map(|(i, c)| forward_transfer(c, ref_curves.get(i)?.as_deref()?)).collect();
    Summary {
        average_success: average_success(r),
        negative_transfer: mean_present(&nt),
        negative_transfer_per_task: nt,
        forgetting: (!f.is_empty()).then(|| mean(f.iter().copied())),
        forgetting_per_task: f,
        forward_transfer: mean_present(&ft),
        forward_transfer_per_task: ft,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made 3-task R with known NT and forgetting.
    #[test]
    fn metrics_on_a_hand_made_matrix() {
        let r = vec![
            vec![0.9, 0.0, 0.1], // after task 0
            vec![0.6, 0.2, 0.0], // task 1 barely learned: negative transfer
            vec![0.3, 0.1, 1.0], // task 0 and 1 partly forgotten
        ];
        let single = [Some(1.0), Some(0.9), Some(1.0)];
        let nt = negative_transfer(&r, &single);
        let want_nt = [0.1, 0.7, 0.0];
        for (a, b) in nt.iter().zip(want_nt) {
            assert!((a.unwrap() - b).abs() < 1e-12);
        }
        let f = forgetting(&r);
        // F_{2,0} = max(0.9, 0.6) - 0.3 = 0.6; F_{2,1} = max(0.2) - 0.1 = 0.1
        assert_eq!(f.len(), 2);
        assert!((f[0] - 0.6).abs() < 1e-12 && (f[1] - 0.1).abs() < 1e-12);
        let s = summarize(&r, &single, &[], &[]);
        assert!((s.negative_transfer.unwrap() - 0.8 / 3.0).abs() < 1e-12);
        assert!((s.forgetting.unwrap() - 0.35).abs() < 1e-12);
        assert!((s.average_success.unwrap() - 1.4 / 3.0).abs() < 1e-12);
        assert_eq!(s.forward_transfer, None);
        // Missing references give None, not a number.
        let nt = negative_transfer(&r, &[Some(1.0), None, Some(1.0)]);
        assert!(nt[1].is_none());
        // A one-row matrix has nothing to forget.
        assert!(forgetting(&r[..1]).is_empty());
        assert!(forgetting(&[]).is_empty());
    }

    #[test]
    fn forward_transfer_continual_world() {
        // Learns faster than the reference: positive FT.
        let fast = [0.0, 1.0, 1.0, 1.0, 1.0];
        let slow = [0.0, 0.0, 0.0, 1.0, 1.0];
        let (af, as_) = (auc(&fast).unwrap(), auc(&slow).unwrap());
        assert!((af - 0.875).abs() < 1e-12 && (as_ - 0.375).abs() < 1e-12);
        assert!((forward_transfer(&fast, &slow).unwrap() - 0.8).abs() < 1e-12);
        assert!(forward_transfer(&slow, &fast).unwrap() < 0.0);
        assert_eq!(forward_transfer(&fast, &[1.0, 1.0]), None);
    }
}
