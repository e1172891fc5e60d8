//! Joint-angle profiles like the paper's Fig. 19, with the gravity effort below them, drawn with
//! `plotters` into a PNG. Text uses `DejaVu Sans` from the system (`fonts-dejavu-core`).

use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;
use rpar_core::robot::{Joints, RobotModel};

use crate::ImageError;

const FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

fn font() -> Result<(), ImageError> {
    static REGISTERED: OnceLock<Result<(), ImageError>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let bytes = std::fs::read(FONT).map_err(|e| ImageError::Font {
                path: FONT,
                message: e.to_string(),
            })?;
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| {
                ImageError::Font {
                    path: FONT,
                    message: "not a usable font".into(),
                }
            })
        })
        .clone()
}

/// Draws the joint profiles (degrees) and the cumulative effort against time; PNG bytes.
pub fn joint_profiles(
    title: &str,
    robot: &RobotModel,
    t: &[f64],
    q: &[Joints],
) -> Result<Vec<u8>, ImageError> {
    font()?;
    let (w, h) = (900u32, 640u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let e = |x: &dyn std::fmt::Display| ImageError::Draw(x.to_string());
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let (top, bottom) = root.split_vertically(430);
        let t_end = t.last().copied().unwrap_or(1.0).max(1e-3);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for qi in q {
            for v in qi.iter() {
                lo = lo.min(v.to_degrees());
                hi = hi.max(v.to_degrees());
            }
        }
        if !(lo.is_finite() && hi.is_finite()) {
            (lo, hi) = (-1.0, 1.0);
        }
        let pad = ((hi - lo) * 0.08).max(1.0);
        let mut chart = ChartBuilder::on(&top)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(32)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("joint angle (°)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        let colors = [
            RGBColor(214, 39, 40),
            RGBColor(31, 119, 180),
            RGBColor(44, 160, 44),
            RGBColor(255, 127, 14),
            RGBColor(148, 103, 189),
            RGBColor(23, 190, 207),
            RGBColor(140, 86, 75),
        ];
        for (j, &c) in colors.iter().enumerate().take(robot.dof()) {
            chart
                .draw_series(LineSeries::new(
                    t.iter().zip(q).map(|(ti, qi)| (*ti, qi[j].to_degrees())),
                    c.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label(format!("q{}", j + 1))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        let effort = rpar_core::dynamics::cumulative_effort(robot, q);
        let e_max = effort.last().copied().unwrap_or(0.0).max(1e-6) * 1.08;
        let mut chart = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(32)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..t_end, 0.0..e_max)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("gravity effort (J)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(
                t.iter().zip(&effort).map(|(a, b)| (*a, *b)),
                BLACK.stroke_width(2),
            ))
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    crate::png::encode_rgb(&buf, w, h)
}

/// Bars per robot for each measure (one panel per measure, each on its own scale; a robot
/// without a value has no bar); PNG bytes. `measures` are `(name, unit, value per robot)`.
pub fn comparison_bars(
    title: &str,
    robots: &[String],
    measures: &[(&str, &str, Vec<Option<f64>>)],
) -> Result<Vec<u8>, ImageError> {
    font()?;
    let panels = measures.len().max(1) as u32;
    let (w, h) = (340 * panels, 380u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let e = |x: &dyn std::fmt::Display| ImageError::Draw(x.to_string());
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(|x| e(&x))?;
        let areas = root.split_evenly((1, panels as usize));
        let n = robots.len().max(1);
        for (area, (name, unit, values)) in areas.iter().zip(measures) {
            let top = values
                .iter()
                .flatten()
                .fold(0.0f64, |a, &b| a.max(b))
                .max(1e-9)
                * 1.15;
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{name} ({unit})"), ("sans-serif", 14))
                .margin(10)
                .x_label_area_size(60)
                .y_label_area_size(48)
                .build_cartesian_2d((0..n).into_segmented(), 0.0..top)
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_label_formatter(&|x| match x {
                    SegmentValue::CenterOf(i) => robots.get(*i).cloned().unwrap_or_default(),
                    _ => String::new(),
                })
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(|x| e(&x))?;
            chart
                .draw_series(values.iter().enumerate().filter_map(|(i, v)| {
                    v.map(|v| {
                        let mut bar = Rectangle::new(
                            [
                                (SegmentValue::Exact(i), 0.0),
                                (SegmentValue::Exact(i + 1), v),
                            ],
                            RGBColor(31, 119, 180).filled(),
                        );
                        bar.set_margin(0, 0, 8, 8);
                        bar
                    })
                }))
                .map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
    }
    crate::png::encode_rgb(&buf, w, h)
}

/// A heat map cell: its cycle (s), a lower bound on it (its yaws pruned) or nothing (no yaw
/// does every task).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Heat {
    /// The best yaw's cycle.
    Cycle(f64),
    /// Pruned: the cycle is over this.
    AtLeast(f64),
    /// No yaw does every task.
    Nothing,
}

/// A heat map of the cycle over a grid of cells (`xs` × `ys`, row by row, x fastest; a cell
/// without a cycle drawn grey, with its bound as `>t` when pruned), the `best` cell outlined;
/// PNG bytes.
pub fn placement_heat_map(
    title: &str,
    xs: &[f64],
    ys: &[f64],
    heat: &[Heat],
    best: Option<usize>,
) -> Result<Vec<u8>, ImageError> {
    let values: Vec<Option<f64>> = heat
        .iter()
        .map(|h| match h {
            Heat::Cycle(t) => Some(*t),
            Heat::AtLeast(_) | Heat::Nothing => None,
        })
        .collect();
    font()?;
    let (w, h) = (640u32, 600u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let e = |x: &dyn std::fmt::Display| ImageError::Draw(x.to_string());
    let half = |v: &[f64]| {
        if v.len() > 1 {
            (v[1] - v[0]) / 2.0
        } else {
            0.05
        }
    };
    let (hx, hy) = (half(xs), half(ys));
    let (lo, hi) = values
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let (x0, x1) = (
            xs.first().copied().unwrap_or(0.0) - hx,
            xs.last().copied().unwrap_or(0.0) + hx,
        );
        let (y0, y1) = (
            ys.first().copied().unwrap_or(0.0) - hy,
            ys.last().copied().unwrap_or(0.0) + hy,
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("x in B (m)")
            .y_desc("y in B (m)")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|x| e(&x))?;
        let colour = |v: Option<f64>| match v {
            None => RGBColor(200, 200, 200),
            Some(v) => {
                // Short cycles green, long ones red.
                let f = if hi > lo { (v - lo) / (hi - lo) } else { 0.0 };
                RGBColor((40.0 + 200.0 * f) as u8, (190.0 - 130.0 * f) as u8, 70)
            }
        };
        let mut k = 0;
        for &y in ys {
            for &x in xs {
                let v = values.get(k).copied().flatten();
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - hx, y - hy), (x + hx, y + hy)],
                        colour(v).filled(),
                    )))
                    .map_err(|x| e(&x))?;
                let label = match heat.get(k) {
                    Some(Heat::Cycle(v)) => Some(format!("{v:.1}")),
                    Some(Heat::AtLeast(v)) => Some(format!(">{v:.1}")),
                    Some(Heat::Nothing) | None => None,
                };
                if let Some(label) = label {
                    chart
                        .draw_series(std::iter::once(Text::new(
                            label,
                            (x - hx * 0.5, y),
                            ("sans-serif", 11),
                        )))
                        .map_err(|x| e(&x))?;
                }
                if best == Some(k) {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x - hx, y - hy), (x + hx, y + hy)],
                            BLACK.stroke_width(3),
                        )))
                        .map_err(|x| e(&x))?;
                }
                k += 1;
            }
        }
        root.present().map_err(|x| e(&x))?;
    }
    crate::png::encode_rgb(&buf, w, h)
}
