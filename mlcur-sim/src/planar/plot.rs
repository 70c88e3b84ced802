//! Pictures of the planar experiment (plotters, SVG and PNG): arm configurations with the
//! obstacles, panel by panel (like the paper's Fig. 2), and the context Gaussians of a model's
//! components as ellipses over the training targets (like its Fig. 6), each panel named, with
//! labelled axes. The arm panels carry no text; the README's captions name them.

use std::path::Path;

use plotters::prelude::*;

use super::arm::{LINKS, OBSTACLES, joint_positions};
use super::demonstrator::{Demonstrations, Mode};
use super::experiment::score;
use crate::chart::{Area, PALETTE, Picture, ellipse, write};
use crate::core_model::VectorModel;

/// One panel of arms: configurations with their targets.
#[derive(Debug, Clone)]
pub struct ArmPanel {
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
    area.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .build_cartesian_2d(-1.0f64..8.0, -4.5f64..7.0)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for o in OBSTACLES {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(o.x[0], o.y[0]), (o.x[1], o.y[1])],
                OBSTACLE.mix(0.8).filled(),
            )))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    for (target, q) in &panel.arms {
        let collided = score(target, q).collided;
        let Ok(q) = <[f64; LINKS]>::try_from(q.as_slice()) else { continue };
        let p = joint_positions(&q);
        let colour = if collided { COLLIDED.mix(0.9) } else { BLACK.mix(0.35) };
        chart
            .draw_series(std::iter::once(PathElement::new(
                p.iter().map(|v| (v[0], v[1])).collect::<Vec<_>>(),
                colour.stroke_width(1),
            )))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        chart
            .draw_series([
                Circle::new((p[LINKS][0], p[LINKS][1]), 3, RED.filled()),
                Circle::new((target[0], target[1]), 3, PURPLE.filled()),
            ])
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    Ok(())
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
        .build_cartesian_2d(4.0f64..6.5, 1.5f64..6.5)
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
    chart
        .draw_series(
            train
                .targets
                .iter()
                .zip(&train.modes)
                .map(|(t, m)| Circle::new((t[0], t[1]), 2, mode_colour(*m).mix(0.6).filled())),
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for o in 0..model.components() {
        let Some((mean, cov)) = model.context_gaussian(o) else { continue };
        let pts = ellipse([mean[0], mean[1]], [cov[0], cov[1], cov[3]]);
        let colour = PALETTE[o % PALETTE.len()];
        chart
            .draw_series(std::iter::once(PathElement::new(pts, colour.stroke_width(3))))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        chart
            .draw_series(std::iter::once(Circle::new((mean[0], mean[1]), 5, colour.filled())))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    Ok(())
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
    write(dir, stem, (360, 460), &Arms(panels))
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
