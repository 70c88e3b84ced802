//! The Panda task over many seeds, summarised per method. With the baselines a seed takes
//! minutes, so every finished seed is kept ([`crate::kept`]) and a rerun resumes.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::fits::PandaConfig;
use super::run::run;
use super::scene::Scene;
use crate::evaluate::Row;
use crate::kept::Kept;

/// One method's figures on one seed, as kept between runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedRow {
    /// Method.
    pub method: String,
    /// Collision rate of the mode predictions.
    pub collision_rate: f64,
    /// Share of contexts where the controller declined to move.
    pub refusal_rate: f64,
    /// Mean distance of the collision-free trajectories (m); `None` when every one collided.
    pub distance_collision_free: Option<f64>,
    /// Fit time (s), for trained methods.
    pub fit_seconds: Option<f64>,
}

impl SeedRow {
    /// The figures the summary needs of a run's row.
    pub fn of(row: &Row) -> SeedRow {
        let distance = row.mode.mean_distance_collision_free;
        SeedRow {
            method: row.method.clone(),
            collision_rate: row.mode.collision_rate,
            refusal_rate: row.mode.refusal_rate,
            distance_collision_free: distance.is_finite().then_some(distance),
            fit_seconds: row.fit_seconds,
        }
    }
}

/// One method over many seeds: mean and std of the collision rate and of the mean distance of
/// the collision-free trajectories.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedSummary {
    /// Method.
    pub method: String,
    /// Seeds.
    pub seeds: usize,
    /// Collision rate, mean and std over seeds.
    pub collision_rate: [f64; 2],
    /// Share of contexts where the controller declined to move, mean and std over seeds.
    pub refusal_rate: [f64; 2],
    /// Mean distance of collision-free trajectories (m), mean and std over seeds.
    pub distance_collision_free: [f64; 2],
    /// Fit time (s), mean and std over seeds, for trained methods.
    pub fit_seconds: Option<[f64; 2]>,
}

/// Where a comparison keeps its seeds: `kept`'s files `seed-S.json`, each under its
/// configuration.
#[derive(Debug, Clone)]
pub struct SeedStore {
    kept: Kept,
}

impl SeedStore {
    /// Finished seeds in `dir` (created when the first is saved).
    ///
    /// # Errors
    ///
    /// As [`Kept::new`].
    pub fn new(dir: &Path) -> anyhow::Result<SeedStore> {
        Ok(SeedStore { kept: Kept::new(dir)? })
    }

    fn name(cfg: &PandaConfig) -> String {
        format!("seed-{}", cfg.seed)
    }

    fn key(cfg: &PandaConfig) -> String {
        format!("config {cfg:?}")
    }

    /// The rows of `cfg`'s seed, if this program saved them with this configuration.
    pub fn load(&self, cfg: &PandaConfig) -> Option<Vec<SeedRow>> {
        self.kept.load(&Self::name(cfg), &Self::key(cfg))
    }

    /// Keeps the rows of `cfg`'s seed; written whole or not at all.
    ///
    /// # Errors
    ///
    /// When the folder or the file cannot be written.
    pub fn save(&self, cfg: &PandaConfig, rows: &[SeedRow]) -> anyhow::Result<()> {
        self.kept.save(&Self::name(cfg), &Self::key(cfg), &rows)
    }
}

/// The task on `seeds` seeds from `base.seed` on, summarised per method. Seeds kept in `store`
/// are reused and the new ones added to it. `done` is called after every seed, with whether
/// it was reused.
///
/// # Errors
///
/// A run's error, or a seed that cannot be kept.
pub fn compare(
    scene: &Scene,
    base: &PandaConfig,
    seeds: usize,
    store: Option<&SeedStore>,
    done: &dyn Fn(bool),
) -> anyhow::Result<Vec<SeedSummary>> {
    let mut per_seed = Vec::with_capacity(seeds);
    for s in 0..seeds as u64 {
        let cfg = PandaConfig { seed: base.seed.wrapping_add(s), ..base.clone() };
        if let Some(rows) = store.and_then(|st| st.load(&cfg)) {
            per_seed.push(rows);
            done(true);
            continue;
        }
        let rows: Vec<SeedRow> = run(scene, &cfg)?.rows.iter().map(SeedRow::of).collect();
        if let Some(st) = store {
            st.save(&cfg, &rows)?;
        }
        per_seed.push(rows);
        done(false);
    }
    Ok(summarise(&per_seed))
}

/// Mean and std (over the seeds) of every method, in the order the methods first appear.
pub fn summarise(per_seed: &[Vec<SeedRow>]) -> Vec<SeedSummary> {
    let mut methods: Vec<&str> = Vec::new();
    for row in per_seed.iter().flatten() {
        if !methods.contains(&row.method.as_str()) {
            methods.push(&row.method);
        }
    }
    methods
        .into_iter()
        .map(|method| {
            let rows: Vec<&SeedRow> =
                per_seed.iter().flatten().filter(|r| r.method == method).collect();
            let of = |f: &dyn Fn(&SeedRow) -> Option<f64>| -> Vec<f64> {
                rows.iter().filter_map(|r| f(r)).collect()
            };
            let fits = of(&|r| r.fit_seconds);
            SeedSummary {
                method: method.to_string(),
                seeds: rows.len(),
                collision_rate: mean_std(&of(&|r| Some(r.collision_rate))),
                refusal_rate: mean_std(&of(&|r| Some(r.refusal_rate))),
                distance_collision_free: mean_std(&of(&|r| r.distance_collision_free)),
                fit_seconds: (!fits.is_empty()).then(|| mean_std(&fits)),
            }
        })
        .collect()
}

/// Mean and population standard deviation; NaN for no values.
fn mean_std(v: &[f64]) -> [f64; 2] {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    [m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt()]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, collision: f64, distance: Option<f64>, fit: Option<f64>) -> SeedRow {
        SeedRow {
            method: method.into(),
            collision_rate: collision,
            refusal_rate: 0.0,
            distance_collision_free: distance,
            fit_seconds: fit,
        }
    }

    #[test]
    fn the_summary_averages_each_method_over_its_seeds() {
        let seeds = vec![
            vec![row("EM", 0.2, Some(0.01), Some(1.0)), row("1-NN", 0.5, None, None)],
            vec![row("EM", 0.4, Some(0.03), Some(3.0)), row("1-NN", 0.3, Some(0.02), None)],
        ];
        let s = summarise(&seeds);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].method.as_str(), s[0].seeds), ("EM", 2));
        assert!((s[0].collision_rate[0] - 0.3).abs() < 1e-12);
        assert!((s[0].collision_rate[1] - 0.1).abs() < 1e-12);
        assert!((s[0].distance_collision_free[0] - 0.02).abs() < 1e-12);
        assert_eq!(s[0].fit_seconds, Some([2.0, 1.0]));
        // A seed where every trajectory collided has no distance: the other seeds give it.
        assert_eq!(s[1].distance_collision_free, [0.02, 0.0]);
        assert_eq!(s[1].fit_seconds, None);
    }

    #[test]
    fn a_kept_seed_is_reused_only_with_the_same_configuration() {
        let dir = tempfile::tempdir().unwrap();
        let store = SeedStore::new(dir.path()).unwrap();
        let cfg = PandaConfig { seed: 7, ..PandaConfig::default() };
        let rows = vec![row("EM", 0.25, Some(0.002), Some(0.3))];
        assert_eq!(store.load(&cfg), None);
        store.save(&cfg, &rows).unwrap();
        assert_eq!(store.load(&cfg), Some(rows.clone()));
        assert!(dir.path().join("seed-7.json").exists());
        // Another configuration of the same seed runs it again.
        assert_eq!(store.load(&PandaConfig { baselines: true, ..cfg.clone() }), None);
        assert_eq!(store.load(&PandaConfig { seed: 8, ..cfg.clone() }), None);
    }
}
