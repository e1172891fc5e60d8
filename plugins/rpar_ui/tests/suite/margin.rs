//! "Measure tracking error": refused while the probe or the base is not seen; Start, then
//! Cancel while it runs; a result offers its `b` and sends exactly it; a refusal is shown.

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use rpar_core::tracking::{MarginError, TrackingMargin};
use rpar_ui::margin::{MarginAction, MarginView, margin_panel};

struct Panel {
    progress: Option<f64>,
    result: Option<Result<TrackingMargin, MarginError>>,
    current: f64,
    live: bool,
    sent: Vec<MarginAction>,
}

fn harness(state: Panel) -> Harness<'static, Panel> {
    Harness::new_ui_state(
        |ui, s: &mut Panel| {
            let view = MarginView {
                progress: s.progress,
                frames: 42,
                result: s.result.as_ref(),
                current: s.current,
                probe_live: s.live,
            };
            let out = margin_panel(ui, &view);
            s.sent.extend(out);
        },
        state,
    )
}

fn panel(live: bool) -> Panel {
    Panel {
        progress: None,
        result: None,
        current: 0.005,
        live,
        sent: Vec::new(),
    }
}

fn measured() -> TrackingMargin {
    TrackingMargin {
        frames: 90,
        seconds: 3.0,
        tip_3sigma: 0.0002,
        base_jitter_3sigma: 0.00013,
        fit_p99: 0.0046,
        pivot_residual: 0.0,
        b: 0.00493,
    }
}

#[test]
fn measuring_waits_for_the_probe_and_runs_until_cancelled() {
    let mut h = harness(panel(false));
    h.run();
    assert!(
        h.get_by_label("Measure tracking error")
            .accesskit_node()
            .is_disabled()
    );
    h.get_by_label("Measure tracking error").click();
    h.run();
    assert!(h.state().sent.is_empty());
    let mut h = harness(panel(true));
    h.run();
    h.get_by_label("Measure tracking error").click();
    h.run();
    assert_eq!(h.state().sent, vec![MarginAction::Start]);
    h.state_mut().progress = Some(0.4);
    h.run();
    h.get_by_label_contains("hold the probe still… 40 %");
    h.get_by_label("Cancel").click();
    h.run();
    assert_eq!(
        h.state().sent,
        vec![MarginAction::Start, MarginAction::Cancel]
    );
}

#[test]
fn a_result_offers_its_b_and_a_refusal_says_why() {
    let mut p = panel(true);
    p.result = Some(Ok(measured()));
    let mut h = harness(p);
    h.run();
    h.get_by_label_contains("b = 4.9 mm (3σ, 90 frames in 3.0 s)");
    h.get_by_label("Use b = 4.9 mm").click();
    h.run();
    assert_eq!(h.state().sent, vec![MarginAction::Use(0.00493)]);
    // Once taken, there is nothing more to take.
    h.state_mut().current = 0.00493;
    h.run();
    assert!(
        h.get_by_label("Use b = 4.9 mm")
            .accesskit_node()
            .is_disabled()
    );
    let mut p = panel(true);
    p.result = Some(Err(MarginError::Moved {
        moved_mm: 35.0,
        limit_mm: 20.0,
    }));
    let mut h = harness(p);
    h.run();
    h.get_by_label_contains("the tip moved 35 mm");
}

/// An accepted registration offers eq. (3)'s robot margin `a` as its RMS plus three sigmas of
/// the mount, and sends exactly that; without one nothing is offered; when the brush already
/// uses it the button is disabled.
#[test]
fn an_accepted_registration_offers_its_robot_margin() {
    use rpar_core::pose::from_xyz_rpy;
    use rpar_core::register::{RegisterSettings, register_pairs, synthetic_pairs};
    use rpar_ui::margin::robot_margin_offer;
    let pairs = synthetic_pairs(
        &from_xyz_rpy([0.03, -0.02, 0.005], [0.0, 0.0, 0.05]),
        &from_xyz_rpy([0.0, 0.0, 0.06], [0.0, 0.0, 0.3]),
        12,
        0.5,
        0.1,
        4,
    );
    let reg = register_pairs(&pairs, &RegisterSettings::default()).expect("solves");
    let want = (reg.rms_mm + 3.0 * reg.sigma_mm) * 1e-3;
    struct Offer {
        reg: Option<rpar_core::register::Registration>,
        a: f64,
        taken: Vec<f64>,
    }
    let harness = |reg, a| {
        Harness::new_ui_state(
            |ui, s: &mut Offer| {
                let residuals = s.reg.as_ref().map(|r| (r.rms_mm, r.sigma_mm));
                if let Some(a) = robot_margin_offer(ui, residuals, s.a) {
                    s.taken.push(a);
                }
            },
            Offer {
                reg,
                a,
                taken: Vec::new(),
            },
        )
    };
    let mut none = harness(None, 0.002);
    none.run();
    assert!(none.query_by_label_contains("Use a =").is_none());
    let mut h = harness(Some(reg.clone()), 0.002);
    h.run();
    let label = format!("Use a = {:.1} mm", want * 1e3);
    h.get_by_label(&label).click();
    h.run();
    assert_eq!(h.state().taken, vec![want]);
    let mut same = harness(Some(reg), want);
    same.run();
    assert!(same.get_by_label(&label).accesskit_node().is_disabled());
}
