//! Class II curve learning (§4.2): demonstrations, a Bayesian neural network in MacKay's
//! evidence framework (Netlab's `mlp` + `evidence`), closest-point re-parameterisation, the
//! output curve with error bars, and synthetic demonstrations with metrics against known curves.

pub mod demo;
pub mod evidence;
pub mod learn;
pub mod mlp;
pub mod synth;

pub use demo::{DEMO_COLUMNS, Demo, Rejection, read_demos};
pub use evidence::{EvidenceStep, evidence_step};
pub use learn::{CurveError, CurveSample, LearnReport, LearnSettings, LearnedCurve, learn};
pub use mlp::Mlp;
