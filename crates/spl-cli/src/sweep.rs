//! Query-perturbation sweeps (issue 7): how SPL and the other methods fare
//! when the query's positions are as imperfect as real odometry or GPS, and
//! when the query drives at another speed.
//!
//! For each level of each perturbation, `spl-perturb` writes a perturbed
//! query (descriptors, positions and the map back to the original frames),
//! every learned model localises it, and `spl-eval` evaluates them together
//! with the classical methods. Noise, drift and offsets change only the
//! positions, so the classical methods' unperturbed results stand for every
//! level (they do not read positions); a speed change resamples the
//! descriptors too, so the classical methods run again on each resampled
//! query. Ground truth follows the resampling through `query_map.csv`.

use crate::graph::{Action, MethodKind, MethodRef, Output, Phase, Planned};
use crate::stage::{Stage, StageCache};
use crate::tools::{EvalArgs, LearnedInputs, MatchArgs, ToolHashes};
use serde_json::json;
use std::path::PathBuf;

/// A perturbation swept over levels.
#[derive(Clone, Debug)]
pub struct Kind {
    /// `noise`, `drift` or `speed` (the CSV column and file names).
    pub key: &'static str,
    /// Axis label, units included.
    pub x_label: String,
    /// Levels, the unperturbed one included.
    pub levels: Vec<f64>,
    /// `spl-perturb` arguments that stay fixed across levels.
    pub fixed_args: Vec<String>,
    /// Whether the perturbation resamples the descriptors.
    pub resamples: bool,
}

impl Kind {
    /// Whether `level` leaves the query as it is (noise or drift 0), so
    /// that every such level shares one set of stages.
    pub fn is_identity(&self, level: f64) -> bool {
        !self.resamples && level == 0.0
    }

    /// `spl-perturb` arguments for one level (none for an identity level).
    pub fn args(&self, level: f64) -> Vec<String> {
        if self.is_identity(level) {
            return Vec::new();
        }
        let mut a = self.fixed_args.clone();
        a.extend([format!("--{}", self.key), level.to_string()]);
        a
    }

    /// One line: what the sweep does.
    pub fn describe(&self) -> String {
        format!(
            "{} at {} (spl-perturb {})",
            self.x_label,
            self.levels
                .iter()
                .map(|l| l.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            self.fixed_args.join(" ")
        )
    }
}

/// Drift rates swept on Gardens Point.
pub const DRIFT_LEVELS: [f64; 6] = [0.0, 0.1, 0.2, 0.5, 1.0, 2.0];
/// Speed ratios swept on Gardens Point.
pub const SPEED_LEVELS: [f64; 5] = [0.5, 0.75, 1.0, 1.5, 2.0];

/// The three sweeps of an experiment. `noise_unit` is `steps` (synthetic
/// positions: σ in mean inter-frame steps) or `native` (metres);
/// `noise_levels` in that unit.
pub fn kinds(
    noise_unit: &str,
    noise_levels: Vec<f64>,
    drift_levels: Vec<f64>,
    speed_levels: Vec<f64>,
) -> Vec<Kind> {
    let unit_label = if noise_unit == "steps" {
        "mean inter-frame steps"
    } else {
        "m"
    };
    vec![
        Kind {
            key: "noise",
            x_label: format!("query position noise σ ({unit_label})"),
            levels: noise_levels,
            fixed_args: vec![
                "--unit".into(),
                noise_unit.into(),
                "--seed".into(),
                "1".into(),
            ],
            resamples: false,
        },
        Kind {
            key: "drift",
            x_label: "query position drift rate (σ of each step's error / step length)".into(),
            levels: drift_levels,
            fixed_args: vec!["--seed".into(), "2".into()],
            resamples: false,
        },
        Kind {
            key: "speed",
            x_label: "query speed / reference speed (±25 % variation, period 50 frames)".into(),
            levels: speed_levels,
            fixed_args: vec![
                "--speed-variation".into(),
                "0.25".into(),
                "--speed-period".into(),
                "50".into(),
                "--seed".into(),
                "3".into(),
            ],
            resamples: true,
        },
    ]
}

/// A learned model of the sweep.
#[derive(Clone, Debug)]
pub struct Learned {
    /// Label in tables and figures.
    pub label: String,
    /// Its training stage (`run/` holds the model).
    pub train: Stage,
    /// What it is.
    pub description: String,
    /// Learned how.
    pub kind: MethodKind,
}

/// A classical method re-run on resampled queries.
#[derive(Clone, Debug)]
pub struct Classical {
    /// Label.
    pub label: String,
    /// `spl-match` method and options.
    pub args: MatchArgs,
    /// Reference descriptors.
    pub reference: Output,
    /// What it is.
    pub description: String,
}

/// Everything a sweep of one experiment builds on.
pub struct Base {
    /// Experiment id (`gp-dl-nr`).
    pub id: String,
    /// Title.
    pub title: String,
    /// Query descriptors.
    pub query: Output,
    /// Query positions and their sha256.
    pub positions: (PathBuf, String),
    /// Reference positions and their sha256 (for the methods that read positions).
    pub reference_positions: (PathBuf, String),
    /// Learned models.
    pub learned: Vec<Learned>,
    /// Classical methods' unperturbed stages (for noise and drift).
    pub classical_fixed: Vec<MethodRef>,
    /// Classical methods to re-run on resampled queries.
    pub classical_speed: Vec<Classical>,
    /// Methods that read positions (the fusion filter), re-run at every
    /// level with the level's descriptors and positions.
    pub fusion: Vec<Classical>,
    /// `spl-eval evaluate` options of the experiment (ground truth, names).
    pub eval_args: EvalArgs,
    /// Sweeps.
    pub kinds: Vec<Kind>,
}

/// One planned sweep: its evaluation stage per level.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// Experiment id.
    pub id: String,
    /// Experiment title.
    pub title: String,
    /// The perturbation.
    pub kind: Kind,
    /// `(level, evaluation stage)`.
    pub points: Vec<(f64, Stage)>,
    /// Labels of the classical methods (reference lines).
    pub classical: Vec<String>,
    /// The learned models: label and kind.
    pub learned: Vec<(String, MethodKind)>,
    /// Labels of the methods that read positions besides the learned ones
    /// (the fusion filter).
    pub fusion: Vec<String>,
}

/// The `spl-match` stage of method `c` (with `args`) on the perturbed query
/// `pst` of level `tag`, and its method; `extra`: one more input of its key
/// (the reference positions' sha256 for a method that reads them).
fn match_on_level(
    cache: &StageCache,
    tools: &ToolHashes,
    tag: &str,
    pst: &Stage,
    c: &Classical,
    args: MatchArgs,
    extra: Option<&str>,
) -> (Planned, MethodRef) {
    let mut inputs = vec![json!(c.reference.key), json!(pst.key)];
    inputs.extend(extra.map(|e| json!(e)));
    let st = cache.stage(
        &format!("match-{tag}-{}", c.label.to_lowercase()),
        json!({"tool": tools.matcher, "method": args.method(), "args": args.key_args(), "inputs": inputs}),
    );
    let method = MethodRef {
        label: c.label.clone(),
        dir: st.dir.clone(),
        description: c.description.clone(),
        kind: MethodKind::Classical(args.method()),
    };
    let planned = Planned {
        stage: st,
        action: Action::Match {
            args,
            reference: c.reference.file.clone(),
            query: pst.path("descriptors.npy"),
        },
        phase: Phase::Localisation,
        cost: 2.0,
    };
    (planned, method)
}

/// Plans every stage of the sweeps of `base`; returns the stages and the sweeps.
pub fn plan(cache: &StageCache, tools: &ToolHashes, base: &Base) -> (Vec<Planned>, Vec<Sweep>) {
    let mut stages = Vec::new();
    let mut sweeps = Vec::new();
    // The strip figure reads query images by index, which resampling breaks.
    let eval_args = EvalArgs {
        images: None,
        ..base.eval_args.clone()
    };
    let mut planned = std::collections::HashSet::new();
    let mut push = |stages: &mut Vec<Planned>, p: Planned| {
        if planned.insert(p.stage.key.clone()) {
            stages.push(p);
        }
    };
    for kind in &base.kinds {
        let mut points = Vec::new();
        for &level in &kind.levels {
            let tag = if kind.is_identity(level) {
                format!("{}-unperturbed", base.id)
            } else {
                format!("{}-{}-{}", base.id, kind.key, level)
            };
            // The perturbed query of a level, planned once.
            let perturbed = |stages: &mut Vec<Planned>,
                             push: &mut dyn FnMut(&mut Vec<Planned>, Planned),
                             tag: &str,
                             level: f64| {
                let args = kind.args(level);
                let st = cache.stage(
                    &format!("perturb-{tag}"),
                    json!({"tool": tools.perturb, "query": base.query.key, "positions": base.positions.1, "args": args}),
                );
                push(
                    stages,
                    Planned {
                        stage: st.clone(),
                        action: Action::Perturb {
                            descriptors: base.query.file.clone(),
                            positions: base.positions.0.clone(),
                            args,
                        },
                        phase: Phase::TrainingAndClassical,
                        cost: 1.0,
                    },
                );
                st
            };
            let pst = perturbed(&mut stages, &mut push, &tag, level);
            let mut methods = Vec::new();
            // Where only positions change, a model that reads none localises
            // as on the unperturbed query: that one localisation stands for
            // every level.
            let unperturbed = (!kind.resamples).then(|| {
                let tag = format!("{}-unperturbed", base.id);
                let st = perturbed(&mut stages, &mut push, &tag, 0.0);
                (tag, st)
            });
            for m in &base.learned {
                let reads_positions = !matches!(
                    m.kind,
                    MethodKind::Learned {
                        inputs: LearnedInputs::Descriptors,
                        ..
                    }
                );
                let (tag, pst) = match &unperturbed {
                    Some((t, p)) if !reads_positions => (t, p),
                    _ => (&tag, &pst),
                };
                let st = cache.stage(
                    &format!("localize-{tag}-{}", m.label.to_lowercase()),
                    json!({"tool": tools.localize, "model": m.train.key, "query": pst.key}),
                );
                push(
                    &mut stages,
                    Planned {
                        stage: st.clone(),
                        action: Action::Localize {
                            model: m.train.path("run"),
                            query: pst.path("descriptors.npy"),
                            positions: Some(pst.path("positions.csv")),
                        },
                        phase: Phase::Localisation,
                        cost: 4.0,
                    },
                );
                methods.push(MethodRef {
                    label: m.label.clone(),
                    dir: st.dir.clone(),
                    description: m.description.clone(),
                    kind: m.kind,
                });
            }
            for c in &base.fusion {
                let args = MatchArgs::Fusion {
                    positions: Some((
                        base.reference_positions.0.clone(),
                        pst.path("positions.csv"),
                    )),
                };
                let extra = Some(base.reference_positions.1.as_str());
                let (p, m) = match_on_level(cache, tools, &tag, &pst, c, args, extra);
                push(&mut stages, p);
                methods.push(m);
            }
            if kind.resamples {
                for c in &base.classical_speed {
                    let (p, m) = match_on_level(cache, tools, &tag, &pst, c, c.args.clone(), None);
                    push(&mut stages, p);
                    methods.push(m);
                }
            } else {
                methods.extend(base.classical_fixed.iter().cloned());
            }
            let what = match kind.is_identity(level) {
                true => "query not perturbed".to_string(),
                false => format!(
                    "query perturbed: spl-perturb {}",
                    kind.args(level).join(" ")
                ),
            };
            let args = EvalArgs {
                query_map: Some(pst.path("query_map.csv")),
                note: Some(what),
                ..eval_args.clone()
            };
            let keys: Vec<String> = methods
                .iter()
                .map(|m| {
                    m.dir
                        .file_name()
                        .and_then(|n| n.to_str())
                        .unwrap_or("")
                        .to_string()
                })
                .collect();
            let eval = cache.stage(
                &format!("eval-{tag}"),
                json!({"tool": tools.eval, "methods": keys, "perturb": pst.key,
                       "labels": methods.iter().map(|m| m.label.clone()).collect::<Vec<_>>(), "args": eval_args.to_args()}),
            );
            push(
                &mut stages,
                Planned {
                    stage: eval.clone(),
                    action: Action::Evaluate {
                        methods: methods
                            .iter()
                            .map(|m| (m.label.clone(), m.dir.clone()))
                            .collect(),
                        args,
                    },
                    phase: Phase::Evaluation,
                    cost: 1.0,
                },
            );
            points.push((level, eval));
        }
        sweeps.push(Sweep {
            id: base.id.clone(),
            title: base.title.clone(),
            kind: kind.clone(),
            points,
            classical: if kind.resamples {
                base.classical_speed
                    .iter()
                    .map(|c| c.label.clone())
                    .collect()
            } else {
                base.classical_fixed
                    .iter()
                    .map(|m| m.label.clone())
                    .collect()
            },
            learned: base
                .learned
                .iter()
                .map(|m| (m.label.clone(), m.kind))
                .collect(),
            fusion: base.fusion.iter().map(|c| c.label.clone()).collect(),
        });
    }
    (stages, sweeps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base(cache: &StageCache) -> Base {
        let train = cache.stage("train-x", json!({"a": 1}));
        let output = |file: &str, key: &str| Output {
            file: file.into(),
            key: key.into(),
        };
        Base {
            id: "x".into(),
            title: "X".into(),
            query: output("q.npy", "qkey"),
            positions: ("q.csv".into(), "qsha".into()),
            reference_positions: ("r.csv".into(), "rsha".into()),
            learned: vec![Learned {
                label: "SPL".into(),
                train,
                description: "spl".into(),
                kind: MethodKind::Learned {
                    arch: crate::tools::Arch::Spl,
                    inputs: crate::tools::LearnedInputs::Both,
                    augmented: false,
                },
            }],
            classical_fixed: vec![MethodRef {
                label: "DD".into(),
                dir: "/cache/match-x-dd".into(),
                description: "dd".into(),
                kind: MethodKind::Classical("delta"),
            }],
            classical_speed: vec![Classical {
                label: "DD".into(),
                args: MatchArgs::Delta { l: 16 },
                reference: output("r.npy", "rkey"),
                description: "dd".into(),
            }],
            fusion: vec![Classical {
                label: "Fusion".into(),
                args: MatchArgs::Fusion { positions: None },
                reference: output("r.npy", "rkey"),
                description: "fusion".into(),
            }],
            eval_args: EvalArgs {
                ground_truth: crate::tools::GroundTruth::Frames(2),
                dataset: "d".into(),
                reference: "r".into(),
                query: "q".into(),
                tw: 10,
                weights: "w".into(),
                images: Some(("/r".into(), "/q".into())),
                query_map: None,
                note: None,
            },
            kinds: kinds(
                "steps",
                vec![0.0, 1.0],
                DRIFT_LEVELS.to_vec(),
                SPEED_LEVELS.to_vec(),
            ),
        }
    }

    /// Noise and drift change only positions: a model on descriptors alone
    /// is localised once, on the unperturbed query, for every such level,
    /// and again on every resampled query.
    #[test]
    fn a_model_that_reads_no_positions_is_localised_once_for_position_levels() {
        let tmp = tempfile::tempdir().unwrap();
        let cache = StageCache::new(tmp.path().into(), tmp.path().join("cache"));
        let tools = ToolHashes {
            perturb: "p".into(),
            localize: "l".into(),
            ..ToolHashes::default()
        };
        let mut b = base(&cache);
        let mut descriptors_only = b.learned[0].clone();
        descriptors_only.label = "SPL-descriptors-only".into();
        descriptors_only.train = cache.stage("train-d", json!({"a": 2}));
        descriptors_only.kind = MethodKind::Learned {
            arch: crate::tools::Arch::Spl,
            inputs: LearnedInputs::Descriptors,
            augmented: false,
        };
        b.learned.push(descriptors_only);
        let (stages, sweeps) = plan(&cache, &tools, &b);
        let localize = |label: &str| {
            stages
                .iter()
                .filter(|p| p.stage.name.starts_with("localize-") && p.stage.name.ends_with(label))
                .map(|p| p.stage.name.clone())
                .collect::<Vec<_>>()
        };
        let speed_levels = SPEED_LEVELS.len();
        let both = localize("-spl");
        let alone = localize("-spl-descriptors-only");
        assert_eq!(alone.len(), 1 + speed_levels, "{alone:?}");
        assert!(alone.contains(&"localize-x-unperturbed-spl-descriptors-only".to_string()));
        assert!(both.len() > alone.len(), "{both:?}");
        // every evaluation of a position level reads that one localisation
        let once = &stages
            .iter()
            .find(|p| p.stage.name == "localize-x-unperturbed-spl-descriptors-only")
            .unwrap()
            .stage
            .dir;
        let mut levels = 0;
        for sw in sweeps.iter().filter(|sw| !sw.kind.resamples) {
            for (_, eval) in &sw.points {
                let p = stages.iter().find(|p| p.stage.key == eval.key).unwrap();
                let Action::Evaluate { methods, .. } = &p.action else {
                    panic!("{} is not an evaluation", p.stage.name)
                };
                let (_, dir) = methods
                    .iter()
                    .find(|(label, _)| label == "SPL-descriptors-only")
                    .expect("evaluated");
                assert_eq!(dir, once, "{}", p.stage.name);
                levels += 1;
            }
        }
        assert!(levels > 2);
    }

    #[test]
    fn plans_a_perturbed_query_per_level_and_reruns_classical_methods_only_when_resampled() {
        let tmp = tempfile::tempdir().unwrap();
        let cache = StageCache::new(tmp.path().into(), tmp.path().join("cache"));
        let tools = ToolHashes {
            perturb: "p".into(),
            localize: "l".into(),
            matcher: "m".into(),
            eval: "e".into(),
            ..ToolHashes::default()
        };
        let (stages, sweeps) = plan(&cache, &tools, &base(&cache));
        let levels: usize = kinds(
            "steps",
            vec![0.0, 1.0],
            DRIFT_LEVELS.to_vec(),
            SPEED_LEVELS.to_vec(),
        )
        .iter()
        .map(|k| k.levels.len())
        .sum();
        let count = |prefix: &str| {
            stages
                .iter()
                .filter(|p| p.stage.name.starts_with(prefix))
                .count()
        };
        // Noise 0 and drift 0 share one unperturbed query.
        assert_eq!(count("perturb-"), levels - 1);
        assert_eq!(count("localize-"), levels - 1);
        assert_eq!(count("eval-"), levels - 1);
        assert_eq!(count("perturb-x-unperturbed"), 1);
        assert_eq!(sweeps[0].points[0].1.key, sweeps[1].points[0].1.key);
        // Only the speed sweep (5 levels) re-runs the classical method; the
        // fusion filter runs at every level, with that level's positions.
        assert_eq!(count("match-") - count_fusion(&stages), 5);
        assert_eq!(count_fusion(&stages), levels - 1);
        for p in &stages {
            if let Action::Match {
                args: MatchArgs::Fusion { positions },
                query,
                ..
            } = &p.action
            {
                let (r, q) = positions.as_ref().expect("the sweep gives positions");
                assert_eq!(r, std::path::Path::new("r.csv"));
                assert_eq!(q.parent(), query.parent(), "{q:?} beside {query:?}");
            }
        }
        assert_eq!(sweeps.len(), 3);
        for p in &stages {
            if let Action::Evaluate { methods, args } = &p.action {
                let args = args.to_args();
                assert!(args.contains(&"--query-map".to_string()), "{args:?}");
                assert!(!args.iter().any(|a| a.ends_with("-images")), "{args:?}");
                let dd = &methods.iter().find(|m| m.0 == "DD").unwrap().1;
                let resampled = p.stage.name.contains("-speed-");
                assert_eq!(
                    dd.to_str() == Some("/cache/match-x-dd"),
                    !resampled,
                    "{dd:?}"
                );
            }
            if let Action::Perturb { args, .. } = &p.action {
                // Each perturbed level names its perturbation and a seed.
                let unperturbed = p.stage.name.ends_with("unperturbed");
                assert_eq!(
                    args.contains(&"--seed".to_string()),
                    !unperturbed,
                    "{args:?}"
                );
            }
        }
        // Stage keys differ between levels.
        let mut keys: Vec<&str> = stages.iter().map(|p| p.stage.key.as_str()).collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), stages.len());
    }

    fn count_fusion(stages: &[Planned]) -> usize {
        stages
            .iter()
            .filter(|p| {
                matches!(
                    &p.action,
                    Action::Match {
                        args: MatchArgs::Fusion { .. },
                        ..
                    }
                )
            })
            .count()
    }

    #[test]
    fn level_arguments_name_the_perturbation() {
        let k = kinds("native", vec![0.0, 50.0], vec![0.0, 1.0], vec![1.0, 2.0]);
        assert_eq!(
            k[0].args(50.0)[..2],
            ["--unit".to_string(), "native".into()]
        );
        assert!(k[0]
            .args(50.0)
            .ends_with(&["--noise".to_string(), "50".into()]));
        assert!(k[2]
            .args(1.5)
            .ends_with(&["--speed".to_string(), "1.5".into()]));
        assert!(k[2].resamples && !k[0].resamples && !k[1].resamples);
    }
}
