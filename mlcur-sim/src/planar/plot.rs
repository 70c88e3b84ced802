//! Pictures of the planar experiment (plotters, SVG and PNG): arm configurations with the
//! obstacles, panel by panel (like the paper's Fig. 2), and the context Gaussians of a model's
//! components as ellipses over the training targets (like its Fig. 6), and the collision rate
//! and distance against K over seeds; every panel titled, with labelled axes and a legend.

use std::path::Path;

use plotters::prelude::*;

use super::arm::{LINKS, OBSTACLES, joint_positions};
use super::demonstrator::{Demonstrations, Mode};
use super::experiment::{FitTimeRow, PlanarRun, SweepRow, score};
use crate::chart::{Area, Lines, PALETTE, Picture, Series, ellipse, legend, plotting, write};
use crate::core_model::VectorModel;

/// One panel of arms: configurations with their targets.
#[derive(Debug, Clone)]
pub struct ArmPanel {
    /// Title above the panel.
    pub title: String,
    /// (target, joint angles) pairs.
    pub arms: Vec<([f64; 2], Vec<f64>)>,
}

const PURPLE: RGBColor = RGBColor(128, 0, 160);
const OBSTACLE: RGBColor = RGBColor(220, 60, 50);
const COLLIDED: RGBColor = RGBColor(255, 150, 0);

fn draw_arms<DB: DrawingBackend>(area: &Area<'_, DB>, panel: &ArmPanel) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    plotting(area.fill(&WHITE))?;
    let mut chart = plotting(
        ChartBuilder::on(area)
            .margin(10)
            .caption(panel.title.as_str(), ("sans-serif", 15))
            .x_label_area_size(36)
            .y_label_area_size(40)
            .build_cartesian_2d(-1.0f64..8.0, -4.5f64..7.0),
    )?;
    plotting(
        chart
            .configure_mesh()
            .x_desc("x (links)")
            .y_desc("y (links)")
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 14))
            .light_line_style(WHITE)
            .draw(),
    )?;
    for (i, o) in OBSTACLES.iter().enumerate() {
        let drawn = plotting(chart.draw_series(std::iter::once(Rectangle::new(
            [(o.x[0], o.y[0]), (o.x[1], o.y[1])],
            OBSTACLE.mix(0.8).filled(),
        ))))?;
        if i == 0 {
            drawn.label("obstacle").legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 12, y + 5)], OBSTACLE.mix(0.8).filled())
            });
        }
    }
    let (mut free, mut hit) = (false, false);
    for (target, q) in &panel.arms {
        let collided = score(target, q).collided;
        let Ok(q) = <[f64; LINKS]>::try_from(q.as_slice()) else { continue };
        let p = joint_positions(&q);
        let colour = if collided { COLLIDED.mix(0.9) } else { BLACK.mix(0.35) };
        let drawn = plotting(chart.draw_series(std::iter::once(PathElement::new(
            p.iter().map(|v| (v[0], v[1])).collect::<Vec<_>>(),
            colour.stroke_width(1),
        ))))?;
        // One legend entry per kind of arm, the first time it is drawn.
        if collided && !hit {
            hit = true;
            drawn.label("arm that collides").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], COLLIDED.stroke_width(2))
            });
        } else if !collided && !free {
            free = true;
            drawn.label("arm, collision-free").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.5).stroke_width(2))
            });
        }
    }
    let ends = panel.arms.iter().filter_map(|(_, q)| <[f64; LINKS]>::try_from(q.as_slice()).ok());
    plotting(chart.draw_series(ends.map(|q| {
        let p = joint_positions(&q);
        Circle::new((p[LINKS][0], p[LINKS][1]), 3, RED.filled())
    })))?
    .label("end effector")
    .legend(|(x, y)| Circle::new((x + 6, y), 3, RED.filled()));
    plotting(chart.draw_series(
        panel.arms.iter().map(|(t, _)| Circle::new((t[0], t[1]), 3, PURPLE.filled())),
    ))?
    .label("target")
    .legend(|(x, y)| Circle::new((x + 6, y), 3, PURPLE.filled()));
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}

fn draw_ellipses<DB: DrawingBackend>(
    area: &Area<'_, DB>,
    train: &Demonstrations,
    (name, model): &(String, &dyn VectorModel),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .caption(name.as_str(), ("sans-serif", 16))
        .x_label_area_size(38)
        .y_label_area_size(44)
        .build_cartesian_2d(4.0f64..6.5, 1.5f64..7.5)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("target x (links)")
        .y_desc("target y (links)")
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mode_colour = |m: Mode| match m {
        Mode::Above => RGBColor(120, 120, 120),
        Mode::Between => RGBColor(90, 160, 220),
        Mode::Below => RGBColor(230, 140, 60),
    };
    for (mode, label) in [
        (Mode::Above, "demonstration above the boxes"),
        (Mode::Between, "demonstration between them"),
        (Mode::Below, "demonstration below them"),
    ] {
        let colour = mode_colour(mode).mix(0.6);
        let points = train.targets.iter().zip(&train.modes).filter(|(_, m)| **m == mode);
        plotting(
            chart.draw_series(points.map(|(t, _)| Circle::new((t[0], t[1]), 2, colour.filled()))),
        )?
        .label(label)
        .legend(move |(x, y)| Circle::new((x + 6, y), 3, colour.filled()));
    }
    for o in 0..model.components() {
        let Some((mean, cov)) = model.context_gaussian(o) else { continue };
        let pts = ellipse([mean[0], mean[1]], [cov[0], cov[1], cov[3]]);
        let colour = PALETTE[o % PALETTE.len()];
        let drawn = plotting(
            chart.draw_series(std::iter::once(PathElement::new(pts, colour.stroke_width(3)))),
        )?;
        if o == 0 {
            drawn.label("component: context mean, 2-sigma").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
            });
        }
        chart
            .draw_series(std::iter::once(Circle::new((mean[0], mean[1]), 5, colour.filled())))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

struct Arms<'a>(&'a [ArmPanel]);

impl Picture for Arms<'_> {
    fn panels(&self) -> usize {
        self.0.len()
    }

    fn draw<DB: DrawingBackend>(&self, index: usize, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_arms(area, &self.0[index])
    }
}

struct Gaussians<'a>(&'a Demonstrations, &'a [(String, &'a dyn VectorModel)]);

impl Picture for Gaussians<'_> {
    fn panels(&self) -> usize {
        self.1.len()
    }

    fn draw<DB: DrawingBackend>(&self, index: usize, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_ellipses(area, self.0, &self.1[index])
    }
}

/// Writes `<stem>.svg` and `<stem>.png` with the arm panels side by side.
pub fn arms(dir: &Path, stem: &str, panels: &[ArmPanel]) -> anyhow::Result<()> {
    write(dir, stem, (400, 500), &Arms(panels))
}

/// Writes `<stem>.svg` and `<stem>.png`: one panel per named model with its context Gaussians
/// over the training targets (coloured by the demonstrated mode).
pub fn context_gaussians(
    dir: &Path,
    stem: &str,
    train: &Demonstrations,
    models: &[(String, &dyn VectorModel)],
) -> anyhow::Result<()> {
    write(dir, stem, (400, 400), &Gaussians(train, models))
}

/// arms.png: 24 training demonstrations, then each model's mode predictions at the first 24
/// test targets, with the collisions counted in the titles.
pub fn arms_of_run(
    dir: &Path,
    run: &PlanarRun,
    models: &[(&str, &dyn VectorModel)],
    components: usize,
) -> anyhow::Result<()> {
    let shown = 24.min(run.test.targets.len());
    let demos = (0..shown.min(run.train.targets.len()))
        .map(|i| (run.train.targets[i], run.train.configurations[i].to_vec()))
        .collect();
    let mut panels = vec![ArmPanel { title: "demonstrations (three ways)".into(), arms: demos }];
    for (name, model) in models {
        let arms: Vec<([f64; 2], Vec<f64>)> = (0..shown)
            .map(|i| {
                let t = run.test.targets[i];
                (t, model.predict(&t).unwrap_or_else(|_| vec![f64::NAN; LINKS]))
            })
            .collect();
        let hits = arms.iter().filter(|(t, q)| score(t, q).collided).count();
        let title = format!("{name} K={components}: {hits} of {shown} collide");
        panels.push(ArmPanel { title, arms });
    }
    arms(dir, "arms", &panels)
}

/// sweep.png: the mode predictions' collision rate and mean distance against K, EM and ML-Cur,
/// mean +- std over the seeds as bands.
pub fn sweep(dir: &Path, rows: &[SweepRow]) -> anyhow::Result<()> {
    let seeds = rows.first().map_or(0, |r| r.seeds);
    let series = |value: fn(&SweepRow) -> (f64, f64)| -> Vec<Series> {
        [("EM", RGBColor(214, 39, 40)), ("ML-Cur", RGBColor(31, 119, 180))]
            .into_iter()
            .map(|(method, colour)| Series {
                label: format!("{method}, mean +- std"),
                colour,
                points: rows
                    .iter()
                    .filter(|r| r.method == method)
                    .map(|r| {
                        let (m, d) = value(r);
                        (r.components as f64, m, d)
                    })
                    .collect(),
            })
            .collect()
    };
    let panels = [
        Lines {
            title: format!("collisions of the mode predictions ({seeds} seeds)"),
            x_desc: "components K".into(),
            y_desc: "collision rate (share of test targets)".into(),
            series: series(|r| (r.collision_rate.mean, r.collision_rate.std)),
            log_x: false,
            log_y: false,
            legend: SeriesLabelPosition::UpperRight,
        },
        Lines {
            title: format!("distance to the target ({seeds} seeds)"),
            x_desc: "components K".into(),
            y_desc: "mean end-effector distance (links)".into(),
            series: series(|r| (r.mean_distance.mean, r.mean_distance.std)),
            log_x: false,
            log_y: false,
            legend: SeriesLabelPosition::UpperRight,
        },
    ];
    write(dir, "sweep", (520, 400), &panels[..])
}

/// fit-times.png: fit time against N at each K, and against K at the largest N, for EM and
/// ML-Cur (mean +- std over seeds), on the machine `cpu` names.
pub fn fit_times(dir: &Path, rows: &[FitTimeRow], cpu: &str) -> anyhow::Result<()> {
    let largest = rows.iter().map(|r| r.n).max().unwrap_or(0);
    let mut ks: Vec<usize> = rows.iter().map(|r| r.components).collect();
    ks.sort_unstable();
    ks.dedup();
    let methods = [("EM", [214u8, 39, 40]), ("ML-Cur", [31, 119, 180])];
    let mut against_n = Vec::new();
    for (method, [r, g, b]) in methods {
        for (i, &k) in ks.iter().enumerate() {
            // Lighter for fewer components.
            let shade =
                |c: u8| c + ((255 - c) as usize * (ks.len() - 1 - i) / (ks.len() + 1)) as u8;
            against_n.push(Series {
                label: format!("{method} K={k}"),
                colour: RGBColor(shade(r), shade(g), shade(b)),
                points: rows
                    .iter()
                    .filter(|x| x.method == method && x.components == k)
                    .map(|x| (x.n as f64, x.seconds.mean, x.seconds.std))
                    .collect(),
            });
        }
    }
    let against_k = methods
        .into_iter()
        .map(|(method, [r, g, b])| Series {
            label: method.to_string(),
            colour: RGBColor(r, g, b),
            points: rows
                .iter()
                .filter(|x| x.method == method && x.n == largest)
                .map(|x| (x.components as f64, x.seconds.mean, x.seconds.std))
                .collect(),
        })
        .collect();
    let panels = [
        Lines {
            title: format!("fit time against N ({cpu})"),
            x_desc: "training demonstrations N".into(),
            y_desc: "fit time (s, log scale), default settings".into(),
            series: against_n,
            log_x: false,
            log_y: true,
            legend: SeriesLabelPosition::UpperLeft,
        },
        Lines {
            title: format!("fit time against K at N = {largest}"),
            x_desc: "components K".into(),
            y_desc: "fit time (s, log scale), default settings".into(),
            series: against_k,
            log_x: false,
            log_y: true,
            legend: SeriesLabelPosition::UpperLeft,
        },
    ];
    write(dir, "fit-times", (560, 420), &panels[..])
}
