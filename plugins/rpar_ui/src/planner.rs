//! The planner's controls in the plan step, drawn from plain state so that a test can click
//! them: the search and its settings, Plan (disabled, with the reason, until a CFV and a goal
//! exist), Cancel while a job runs, its progress and a failed leg; and the planned legs' table,
//! with the searches compared for each leg on hover.

use bevy_egui::egui;
use rpar_core::plan::{Neighbourhood, PlannerChoice, Search};
use rpar_schedule::JobProgress;

use crate::{AMBER, RED};

/// What the planner's controls show, as plain state (a test draws and clicks them).
#[derive(Debug, Clone)]
pub struct PlannerView<'a> {
    /// The settings now.
    pub settings: &'a rpar_core::plan::TaskSettings,
    /// A plan job is running.
    pub running: bool,
    /// Whether Plan can start, or why not (no CFV, no goal).
    pub ready: Result<(), String>,
    /// The running job's progress.
    pub progress: Option<&'a JobProgress>,
    /// The failed leg (0-based) and why.
    pub failed: Option<(usize, String)>,
    /// The selection's refusal, if any.
    pub selection_error: Option<&'a str>,
}

/// What the planner's controls ask for.
#[derive(Debug, Clone, PartialEq)]
pub enum PlannerAction {
    /// New settings.
    Settings(rpar_core::plan::TaskSettings),
    /// Plan the selection.
    Plan,
    /// Stop the running job.
    Cancel,
}

/// The planner's settings, Plan (disabled with the reason until there is a CFV and a goal) and
/// Cancel, the progress and the failure; returns what was asked for.
pub fn planner_controls(ui: &mut egui::Ui, v: &PlannerView) -> Vec<PlannerAction> {
    let mut out = Vec::new();
    let mut settings = v.settings.clone();
    let s = &mut settings;
    ui.add_enabled_ui(!v.running, |ui| {
        let beam = matches!(s.planner, PlannerChoice::Beam { .. });
        egui::ComboBox::from_label("planner")
            .selected_text(if beam {
                "beam search (§3.3)"
            } else {
                "RRT-Connect"
            })
            .show_ui(ui, |ui| {
                if ui.selectable_label(beam, "beam search (§3.3)").clicked() && !beam {
                    s.planner = PlannerChoice::default();
                }
                if ui.selectable_label(!beam, "RRT-Connect").clicked() {
                    s.planner = PlannerChoice::RrtConnect;
                }
            });
        beam_settings(ui, &mut s.planner);
        planner_limits(ui, s);
    });
    if settings != *v.settings {
        out.push(PlannerAction::Settings(settings));
    }
    ui.horizontal(|ui| {
        let plan = ui.add_enabled(!v.running && v.ready.is_ok(), egui::Button::new("Plan"));
        if plan.clicked() {
            out.push(PlannerAction::Plan);
        }
        if v.running && ui.button("Cancel").clicked() {
            out.push(PlannerAction::Cancel);
        }
    });
    if let Err(why) = &v.ready {
        ui.colored_label(AMBER, why);
    }
    if let Some(e) = v.selection_error {
        ui.colored_label(RED, e);
    }
    if v.running
        && let Some(p) = v.progress
    {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label(format!(
                "{} · iteration {} · best dist-to-goal {:.2}° · {:.1} s",
                p.phase,
                p.iteration,
                p.best.to_degrees(),
                p.elapsed
            ));
        });
    }
    if let Some((leg, error)) = &v.failed {
        ui.colored_label(RED, format!("leg {}: {error}", leg + 1));
    }
    out
}

/// The beam search's settings: the paper's switch, k, ε, the neighbourhood, the coarse factor,
/// the CFV's guide, threads and what to do when the beam dies (nothing for RRT-Connect).
fn beam_settings(ui: &mut egui::Ui, planner: &mut PlannerChoice) {
    if let PlannerChoice::Beam {
        k,
        eps_deg,
        neighbourhood,
        coarse,
        threads,
        backtrack,
        search,
        guide,
    } = planner
    {
        let mut paper = *search == Search::Paper;
        ui.checkbox(&mut paper, "paper's search (§3.3)")
            .on_hover_text(
                "the paper's beam search exactly: steps of ε only, and it stops with \"beam \
             exhausted\" when every path dies (slower; the default searches at a coarse factor first)",
            );
        *search = if paper {
            Search::Paper
        } else {
            Search::Default
        };
        egui::Grid::new("beam").show(ui, |ui| {
            ui.label("beam width k");
            ui.add(egui::DragValue::new(k).range(1..=200));
            ui.end_row();
            ui.label("ε per joint");
            if eps_deg.is_empty() {
                eps_deg.push(2.0);
            }
            ui.horizontal(|ui| {
                for e in eps_deg.iter_mut() {
                    ui.add(
                        egui::DragValue::new(e)
                            .range(0.1..=20.0)
                            .speed(0.1)
                            .suffix("°"),
                    );
                }
            });
            ui.end_row();
            ui.label("neighbourhood");
            egui::ComboBox::from_id_salt("nbh")
                .selected_text(match neighbourhood {
                    Neighbourhood::Axis => "±ε one joint (12)",
                    Neighbourhood::Full => "{−ε,0,ε}⁶ (728)",
                })
                .show_ui(ui, |ui| {
                    ui.selectable_value(neighbourhood, Neighbourhood::Axis, "±ε one joint (12)");
                    ui.selectable_value(neighbourhood, Neighbourhood::Full, "{−ε,0,ε}⁶ (728)");
                });
            ui.end_row();
            ui.add_enabled_ui(!paper, |ui| ui.label("coarse factor"));
            ui.add_enabled_ui(!paper, |ui| coarse_setting(ui, coarse));
            ui.end_row();
            ui.add_enabled_ui(!paper, |ui| ui.label("guided by the CFV"));
            ui.add_enabled_ui(!paper, |ui| guide_setting(ui, guide));
            ui.end_row();
            ui.label("threads");
            ui.add(egui::DragValue::new(threads).range(0..=rpar_core::plan::MAX_THREADS))
                .on_hover_text(
                    "threads that check each iteration's candidates (0: RPAR_THREADS, or one per core); \
                     the path is the same whatever the count",
                );
            ui.end_row();
            ui.label("when the beam dies");
            ui.add_enabled(
                !paper,
                egui::Checkbox::new(backtrack, "go on from the frontier"),
            )
            .on_hover_text(
                "when every path is stuck, take the next candidates from all the nodes \
                 kept so far instead of stopping (off: the paper's search, which stops \
                 with \"beam exhausted\")",
            );
            ui.end_row();
        });
    }
}

/// The limits per leg, the smoothing and the speed.
fn planner_limits(ui: &mut egui::Ui, s: &mut rpar_core::plan::TaskSettings) {
    egui::Grid::new("limits").show(ui, |ui| {
        ui.label("iterations per leg");
        ui.add(egui::DragValue::new(&mut s.max_iterations).range(10..=1_000_000));
        ui.end_row();
        ui.label("time per leg");
        ui.add(
            egui::DragValue::new(&mut s.max_time_s)
                .range(0.5..=600.0)
                .suffix(" s"),
        );
        ui.end_row();
        ui.label("smoothing rounds");
        ui.add(egui::DragValue::new(&mut s.smooth).range(0..=10));
        ui.end_row();
        ui.label("speed");
        ui.add(
            egui::Slider::new(&mut s.speed, 0.05..=1.0)
                .custom_formatter(|v, _| format!("{:.0} %", v * 100.0)),
        );
        ui.end_row();
    });
}

/// The CFV's guide: rpar's choice (unset), off (0) or a weight in radians for each reach of
/// the robot along the end-effector's way to the goal.
fn guide_setting(ui: &mut egui::Ui, guide: &mut Option<f64>) {
    ui.horizontal(|ui| {
        let label = match *guide {
            None => "auto".to_string(),
            Some(0.0) => "off".to_string(),
            Some(w) => format!("{w} rad a reach"),
        };
        egui::ComboBox::from_id_salt("guide")
            .selected_text(label)
            .show_ui(ui, |ui| {
                ui.selectable_value(guide, None, "auto")
                    .on_hover_text(format!(
                        "{} rad a reach when the factor is left to rpar and the search goes on \
                     from the frontier (then it also searches from the goal); off otherwise",
                        rpar_core::plan::GUIDE_WEIGHT
                    ));
                ui.selectable_value(guide, Some(0.0), "off");
                let weighted = guide.is_some_and(|w| w > 0.0);
                if ui.selectable_label(weighted, "weight").clicked() && !weighted {
                    *guide = Some(rpar_core::plan::GUIDE_WEIGHT);
                }
            })
            .response
            .on_hover_text(
                "rank candidates by their joint distance to the goal plus this many radians for \
                 each reach of the robot along the end-effector's way to the goal through the \
                 painted spheres; \
                 it ranks only, the validity check decides",
            );
        if let Some(w) = guide.as_mut().filter(|w| **w > 0.0) {
            ui.add(
                egui::DragValue::new(w)
                    .range(0.5..=256.0)
                    .speed(0.5)
                    .suffix(" rad a reach"),
            );
        }
    });
}

/// The coarse factor: automatic (0), off (1) or a factor of 2 to 16.
fn coarse_setting(ui: &mut egui::Ui, coarse: &mut u32) {
    ui.horizontal(|ui| {
        let label = match *coarse {
            0 => "auto".to_string(),
            1 => "off".to_string(),
            c => format!("× {c}"),
        };
        egui::ComboBox::from_id_salt("coarse")
            .selected_text(label)
            .show_ui(ui, |ui| {
                ui.selectable_value(coarse, 0, "auto")
                    .on_hover_text("the largest factor ≤ 4 that the start and goal leave room for");
                ui.selectable_value(coarse, 1, "off");
                if ui.selectable_label(*coarse > 1, "factor").clicked() && *coarse < 2 {
                    *coarse = 4;
                }
            })
            .response
            .on_hover_text(
                "search at a multiple of ε first: auto keeps the coarse path for the \
                 post-processing, a factor set refines it at ε",
            );
        if *coarse > 1 {
            ui.add(egui::DragValue::new(coarse).range(2..=16).prefix("× "));
        }
    });
}

/// A line for each search compared for a leg: its factor, ranking and path, or that it found
/// none.
fn tried_lines(tried: &[rpar_core::plan::SearchTried]) -> String {
    let lines: Vec<String> = tried
        .iter()
        .map(|t| {
            let ranked = if t.guided { "guided" } else { "unguided" };
            let path = match t.path {
                Some(p) => format!(
                    "{:.2} J, {:.3} s, {} waypoints",
                    p.effort, p.duration_s, p.waypoints
                ),
                None => format!("no path in {} iterations", t.iterations),
            };
            let kept = if t.kept { " (kept)" } else { "" };
            format!("{}ε {ranked}: {path}{kept}", t.coarse)
        })
        .collect();
    lines.join("\n")
}

/// Each leg's search, iterations, checks, time and (when any) refills.
pub fn leg_table(ui: &mut egui::Ui, plan: &rpar_core::plan::TaskPlan) {
    // Iterations that went on from the frontier after the beam died, when there were any.
    let refilled = plan.legs.iter().any(|l| l.stats.refills > 0);
    egui::Grid::new("legs").striped(true).show(ui, |ui| {
        ui.label("leg");
        ui.label("search").on_hover_text(
            "at C·ε (C picked per leg unless set; the coarse path kept for the post-processing \
             then, refined at ε when C is set), the plain search at ε, or the paper's search; \
             whether it ranked by the CFV's guide and came from the goal; with C left to rpar, \
             the best of it and the paths also planned one factor lower and unguided",
        );
        ui.label("iterations");
        ui.label("checks");
        ui.label("ms");
        if refilled {
            ui.label("refills")
                .on_hover_text("iterations that went on from the frontier after every path died");
        }
        ui.end_row();
        for (i, l) in plan.legs.iter().enumerate() {
            ui.label(format!("{}", i + 1));
            let search = match l.stats.search {
                "coarse_to_fine" => format!("{}ε, then ε", l.stats.coarse),
                "coarse" => format!("{}ε", l.stats.coarse),
                "coarse_to_fine_fell_back" => format!("{}ε failed, ε", l.stats.coarse),
                "" => "—".to_string(),
                other => other.to_string(),
            };
            let mut label = search;
            if l.stats.from_goal {
                label += ", from the goal";
            }
            let tried = &l.stats.tried;
            if tried.len() > 1 {
                label += &format!(" (best of {})", tried.len());
            }
            let coarse = l.stats.search.starts_with("coarse");
            let ranked = if l.stats.guided {
                "ranked by the joint distance plus the end-effector's way through the CFV (guided)"
            } else {
                "ranked by the joint distance alone (unguided)"
            };
            let response = ui.label(label);
            if coarse {
                response.on_hover_text(if tried.len() > 1 {
                    format!(
                        "{ranked}; the best by effort and cycle time of these searches' paths:\n{}",
                        tried_lines(tried)
                    )
                } else {
                    ranked.to_string()
                });
            }
            ui.label(format!("{}", l.stats.iterations));
            ui.label(format!("{}", l.stats.validity_checks));
            ui.label(format!("{:.0}", l.stats.planning_ms));
            if refilled {
                ui.label(format!("{}", l.stats.refills));
            }
            ui.end_row();
        }
    });
}
