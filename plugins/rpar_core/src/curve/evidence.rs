//! MacKay's evidence framework for the curve network, as Netlab 3.3's `evidence` does it: α and
//! β re-estimated from the eigenvalues of the exact data Hessian, and the log evidence used to
//! choose the number of hidden units.

use serde::Serialize;

/// The result of one evidence step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EvidenceStep {
    /// New weight-decay hyperparameter α.
    pub alpha: f64,
    /// New noise precision β.
    pub beta: f64,
    /// Number of well-determined parameters `γ = Σ βλ_i / (βλ_i + α)`.
    pub gamma: f64,
    /// Log evidence for the new α and β.
    pub log_evidence: f64,
}

/// One evidence step. `eigenvalues` are those of the Hessian of `E_D` (not scaled by β);
/// negative ones are clamped to 0 (and to machine epsilon inside the logarithm, as Netlab does).
/// `n` is the number of data points and `nout` the number of outputs.
pub fn evidence_step(
    weights: usize,
    n: usize,
    nout: usize,
    alpha: f64,
    beta: f64,
    ed: f64,
    ew: f64,
    eigenvalues: &[f64],
) -> EvidenceStep {
    let clamped: Vec<f64> = eigenvalues.iter().map(|&l| l.max(0.0)).collect();
    let gamma: f64 = clamped.iter().map(|&l| beta * l / (beta * l + alpha)).sum();
    let alpha_new = 0.5 * gamma / ew;
    let nn = (n * nout) as f64;
    let beta_new = 0.5 * (nn - gamma) / ed;
    let log_det: f64 = clamped
        .iter()
        .map(|&l| (beta_new * if l > 0.0 { l } else { f64::EPSILON } + alpha_new).ln())
        .sum();
    let log_evidence = 0.5 * weights as f64 * alpha_new.ln() + 0.5 * nn * beta_new.ln()
        - 0.5 * nn * (2.0 * std::f64::consts::PI).ln()
        - (beta_new * ed + alpha_new * ew)
        - 0.5 * log_det;
    EvidenceStep {
        alpha: alpha_new,
        beta: beta_new,
        gamma,
        log_evidence,
    }
}
