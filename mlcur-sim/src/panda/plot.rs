//! Pictures of the Panda task: the scene from above and from the side at a few test contexts,
//! with the obstacles, the goal and each method's end-effector path (collisions marked), and the
//! firmware check's moves against its safety distance.

use std::path::Path;

use mlcur_core::Rule;
use mlcur_core::panda::{
    GOAL_TOLERANCE, GOAL_X, HEIGHT, OBSTACLE_RADIUS, OBSTACLE_TOP, OBSTACLE_X,
};
use plotters::prelude::*;
use serde::Serialize;

use super::fits::{K, K_CHECKED, PandaConfig, firmware_model};
use super::geometry::PandaGeometry;
use super::playback::execute;
use super::run::PandaRun;
use super::scene::{JOINTS, Scene};
use super::selection::Selection;
use crate::chart::{Area, Lines, Picture, Series, legend, plotting, write};

/// One method's movement at one context: the end-effector path and where it touched an obstacle.
#[derive(Debug, Clone)]
struct Path3 {
    label: String,
    colour: RGBColor,
    points: Vec<[f64; 3]>,
    contacts: Vec<[f64; 3]>,
}

/// One test context with every method's path.
#[derive(Debug, Clone)]
struct View {
    index: usize,
    context: [f64; 4],
    paths: Vec<Path3>,
}

fn trace(
    scene: &Scene,
    context: &[f64; 4],
    trajectory: &[[f64; JOINTS]],
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut data = scene.data();
    scene.place(&mut data, context);
    let mut points = Vec::with_capacity(trajectory.len());
    let mut contacts = Vec::new();
    for q in trajectory {
        let c = scene.check(&mut data, q);
        points.push(c.ee);
        if c.obstacle_contact {
            contacts.push(c.ee);
        }
    }
    (points, contacts)
}

/// Top (x, y) or side (x, z).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Side {
    Top,
    Side,
}

struct Views<'a>(&'a [View]);

impl Picture for Views<'_> {
    fn panels(&self) -> usize {
        2 * self.0.len()
    }

    fn columns(&self) -> usize {
        2
    }

    fn draw<DB: DrawingBackend>(&self, index: usize, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let side = if index.is_multiple_of(2) { Side::Top } else { Side::Side };
        draw_view(area, &self.0[index / 2], side)
    }
}

fn draw_view<DB: DrawingBackend>(area: &Area<'_, DB>, view: &View, side: Side) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    plotting(area.fill(&WHITE))?;
    let c = view.context;
    let (title, y_desc, y_range) = match side {
        Side::Top => ("from above", "y (m)", -0.22f64..0.22),
        Side::Side => ("from the side", "z (m)", 0.0f64..0.66),
    };
    let caption = format!(
        "test context {} {title}: obstacles at y = {:.3}, {:.3}, {:.3} m, goal at y = {:.3} m",
        view.index, c[0], c[1], c[2], c[3]
    );
    let mut chart = plotting(
        ChartBuilder::on(area)
            .margin(10)
            .caption(caption, ("sans-serif", 13))
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(0.25f64..0.85, y_range),
    )?;
    plotting(
        chart
            .configure_mesh()
            .x_desc("x (m), away from the robot's base")
            .y_desc(y_desc)
            .label_style(("sans-serif", 11))
            .axis_desc_style(("sans-serif", 13))
            .light_line_style(WHITE)
            .draw(),
    )?;
    let grey = RGBColor(90, 90, 90);
    let project = |p: &[f64; 3]| match side {
        Side::Top => (p[0], p[1]),
        Side::Side => (p[0], p[2]),
    };
    // Obstacles: circles from above, their upright extent from the side.
    for k in 0..3 {
        let drawn = match side {
            Side::Top => {
                let ring: Vec<(f64, f64)> = (0..=36)
                    .map(|i| {
                        let a = i as f64 / 36.0 * std::f64::consts::TAU;
                        (
                            OBSTACLE_X[k] + OBSTACLE_RADIUS * a.cos(),
                            c[k] + OBSTACLE_RADIUS * a.sin(),
                        )
                    })
                    .collect();
                plotting(chart.draw_series(std::iter::once(Polygon::new(ring, grey.mix(0.7)))))?
            }
            Side::Side => plotting(chart.draw_series(std::iter::once(Rectangle::new(
                [
                    (OBSTACLE_X[k] - OBSTACLE_RADIUS, 0.0),
                    (OBSTACLE_X[k] + OBSTACLE_RADIUS, OBSTACLE_TOP),
                ],
                grey.mix(0.4).filled(),
            ))))?,
        };
        if k == 0 {
            drawn.label("obstacle (r = 2 cm)").legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 12, y + 5)], grey.mix(0.6).filled())
            });
        }
    }
    let goal = [GOAL_X, c[3], HEIGHT];
    let ring: Vec<(f64, f64)> = (0..=36)
        .map(|i| {
            let a = i as f64 / 36.0 * std::f64::consts::TAU;
            let g = project(&goal);
            (g.0 + GOAL_TOLERANCE * a.cos(), g.1 + GOAL_TOLERANCE * a.sin())
        })
        .collect();
    plotting(chart.draw_series(std::iter::once(PathElement::new(ring, GREEN.stroke_width(2)))))?
        .label("goal, 2 cm tolerance")
        .legend(|(x, y)| Circle::new((x + 6, y), 5, GREEN.stroke_width(2)));
    for p in &view.paths {
        let colour = p.colour;
        plotting(
            chart
                .draw_series(LineSeries::new(p.points.iter().map(project), colour.stroke_width(2))),
        )?
        .label(p.label.as_str())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
    }
    let contacts: Vec<(f64, f64)> =
        view.paths.iter().flat_map(|p| p.contacts.iter().map(project)).collect();
    let red = RGBColor(220, 0, 0);
    plotting(chart.draw_series(contacts.iter().map(|&p| Cross::new(p, 4, red.stroke_width(2)))))?
        .label("end effector while the arm touches an obstacle")
        .legend(move |(x, y)| Cross::new((x + 6, y), 4, red.stroke_width(2)));
    // The legend where the side view is empty, above the obstacles; the top view has no room.
    if side == Side::Side { legend(&mut chart, SeriesLabelPosition::UpperLeft) } else { Ok(()) }
}

/// scene.png: the first `contexts` test contexts, each from above and from the side, with the
/// demonstration and the mode paths of EM and ML-Cur (K = 12, f32 through the core) and of
/// the firmware-checked ML-Cur (K = 24).
pub fn scene_views(
    out: &Path,
    scene: &Scene,
    cfg: &PandaConfig,
    run: &PandaRun,
    contexts: usize,
) -> anyhow::Result<()> {
    let em = firmware_model::<K>(&run.em)?;
    let cur = firmware_model::<K>(&run.ml_cur)?;
    let checked = firmware_model::<K_CHECKED>(&run.ml_cur_checked)?;
    let geometry = PandaGeometry::from_scene(scene)?;
    let chain = geometry.chain()?;
    let limits = mlcur_core::panda::limits::<f32>()?;
    let firmware = Selection::FirmwareCheck {
        rule: Rule::HighestPeak,
        limits: &limits,
        chain: &chain,
        safety: mlcur_core::panda::SAFETY,
    };
    let mode = Selection::Rule(Rule::MostLikely);
    let views: Vec<View> = run
        .test
        .iter()
        .take(contexts)
        .enumerate()
        .map(|(index, d)| {
            let mut movements = vec![(
                "demonstration".to_string(),
                RGBColor(120, 120, 120),
                Some(d.trajectory.clone()),
            )];
            movements.push((
                format!("EM K={K}, mode"),
                RGBColor(214, 39, 40),
                mode.trajectory(&*em, &d.context, cfg.rate).map(|t| t.1),
            ));
            movements.push((
                format!("ML-Cur K={K}, mode"),
                RGBColor(31, 119, 180),
                mode.trajectory(&*cur, &d.context, cfg.rate).map(|t| t.1),
            ));
            movements.push((
                format!("ML-Cur K={K_CHECKED}, firmware check"),
                RGBColor(44, 160, 44),
                firmware.trajectory(&*checked, &d.context, cfg.rate).map(|t| t.1),
            ));
            let paths = movements
                .into_iter()
                .map(|(label, colour, t)| match t {
                    Some(t) => {
                        let (points, contacts) = trace(scene, &d.context, &t);
                        Path3 { label, colour, points, contacts }
                    }
                    None => Path3 {
                        label: format!("{label}: refused, no move"),
                        colour,
                        points: Vec::new(),
                        contacts: Vec::new(),
                    },
                })
                .collect();
            View { index, context: d.context, paths }
        })
        .collect();
    write(out, "scene", (560, 420), &Views(&views))
}

/// The firmware check at one safety distance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SafetyRow {
    /// Components of the model checked.
    pub components: usize,
    /// Distance the check keeps from the obstacles (m).
    pub safety: f64,
    /// Share of the test contexts at which the check lets the robot move.
    pub moved: f64,
    /// Share of those moves that touch an obstacle or leave the joint ranges in MuJoCo.
    pub collided: f64,
    /// Mean final distance to the goal of the moves (m).
    pub distance: f64,
}

/// The firmware check (highest peak first, f32 through the core) of the K = 12 and the K = 24
/// model at each safety distance, every move executed in the scene.
pub fn safety_sweep(
    scene: &Scene,
    cfg: &PandaConfig,
    run: &PandaRun,
    safeties: &[f64],
    done: &dyn Fn(),
) -> anyhow::Result<Vec<SafetyRow>> {
    let cur = firmware_model::<K>(&run.ml_cur)?;
    let checked = firmware_model::<K_CHECKED>(&run.ml_cur_checked)?;
    let geometry = PandaGeometry::from_scene(scene)?;
    let chain = geometry.chain()?;
    let limits = mlcur_core::panda::limits::<f32>()?;
    let mut rows = Vec::new();
    for &safety in safeties {
        let check = Selection::FirmwareCheck {
            rule: Rule::HighestPeak,
            limits: &limits,
            chain: &chain,
            safety,
        };
        for components in [K, K_CHECKED] {
            let (mut moved, mut collided, mut distance) = (0usize, 0usize, 0.0);
            for d in &run.test {
                let t = if components == K {
                    check.trajectory(&*cur, &d.context, cfg.rate)
                } else {
                    check.trajectory(&*checked, &d.context, cfg.rate)
                };
                if let Some((_, t)) = t {
                    let o = execute(scene, &d.context, &t, cfg.rate, cfg.execution).outcome();
                    moved += 1;
                    collided += usize::from(o.collided);
                    distance += o.distance;
                }
            }
            let n = run.test.len().max(1) as f64;
            rows.push(SafetyRow {
                components,
                safety,
                moved: moved as f64 / n,
                collided: if moved > 0 { collided as f64 / moved as f64 } else { 0.0 },
                distance: if moved > 0 { distance / moved as f64 } else { f64::NAN },
            });
            done();
        }
    }
    Ok(rows)
}

/// safety.png: the share of test contexts the firmware check lets move, and the collisions of
/// those moves, against the safety distance.
pub fn safety(out: &Path, rows: &[SafetyRow], contexts: usize) -> anyhow::Result<()> {
    let series = |value: fn(&SafetyRow) -> f64| -> Vec<Series> {
        [(K, RGBColor(31, 119, 180)), (K_CHECKED, RGBColor(44, 160, 44))]
            .into_iter()
            .map(|(k, colour)| Series {
                label: format!("ML-Cur K={k}"),
                colour,
                points: rows
                    .iter()
                    .filter(|r| r.components == k)
                    .map(|r| (1e3 * r.safety, value(r), 0.0))
                    .collect(),
            })
            .collect()
    };
    let panels = [
        Lines {
            title: format!("firmware check: moves allowed ({contexts} test contexts)"),
            x_desc: "safety distance kept from the obstacles (mm)".into(),
            y_desc: "share of test contexts the robot moves".into(),
            series: series(|r| r.moved),
            log_x: false,
            log_y: false,
            legend: SeriesLabelPosition::UpperRight,
        },
        Lines {
            title: "collisions of the allowed moves in MuJoCo".into(),
            x_desc: "safety distance kept from the obstacles (mm)".into(),
            y_desc: "share of moves that collide".into(),
            series: series(|r| r.collided),
            log_x: false,
            log_y: false,
            legend: SeriesLabelPosition::UpperRight,
        },
    ];
    write(out, "safety", (520, 400), &panels[..])
}
