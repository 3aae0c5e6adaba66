//! Planning the query-perturbation sweeps of one experiment (what a sweep
//! is: [`crate::sweep`]). For each level of each perturbation: one
//! `spl-perturb` stage, every learned model localised on it, the methods
//! that read positions re-run with its positions, the classical methods
//! re-run where it resamples the descriptors, and one evaluation. All of it
//! through the [`Planner`], so each stage kind has its one key recipe.

use super::family::{MatchOn, Pairing};
use crate::graph::{MethodKind, MethodRef, Output, Phase};
use crate::planner::{MatchInputs, Planner};
use crate::stage::Stage;
use crate::sweep::{Kind, Sweep};
use crate::tools::{EvalArgs, LearnedInputs, MatchArgs};
use anyhow::Result;

/// A learned model of the sweep.
#[derive(Clone, Debug)]
pub(crate) struct Learned {
    /// Label in tables and figures.
    pub label: String,
    /// Its training stage (`run/` holds the model).
    pub train: Stage,
    /// What it is.
    pub description: String,
    /// Learned how.
    pub kind: MethodKind,
}

impl Learned {
    /// Whether the model reads the query's positions.
    fn reads_positions(&self) -> bool {
        !matches!(
            self.kind,
            MethodKind::Learned {
                inputs: LearnedInputs::Descriptors,
                ..
            }
        )
    }
}

/// A classical method re-run at a level.
#[derive(Clone, Debug)]
pub(crate) struct Classical {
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
pub(crate) struct Base {
    /// Experiment id (`gp-dl-nr`).
    pub id: String,
    /// Title.
    pub title: String,
    /// Query descriptors.
    pub query: Output,
    /// Query positions.
    pub positions: Output,
    /// Reference positions (for the methods that read positions).
    pub reference_positions: Output,
    /// Learned models.
    pub learned: Vec<Learned>,
    /// Classical methods' unperturbed stages (for noise and drift).
    pub classical_fixed: Vec<MethodRef>,
    /// Classical methods to re-run on resampled queries.
    pub classical_speed: Vec<Classical>,
    /// Methods that read positions (the fusion filter), re-run at every
    /// level with the level's descriptors and positions.
    pub reads_positions: Vec<Classical>,
    /// `spl-eval evaluate` options of the experiment (ground truth, names).
    pub eval_args: EvalArgs,
    /// Sweeps.
    pub kinds: Vec<Kind>,
}

/// Plans the query-perturbation sweeps of a pair: `learned` models against
/// the pair's classical methods marked `in_sweeps`, at the levels of `kinds`.
pub(crate) fn plan_for(
    p: &mut Planner,
    c: &Pairing,
    title: String,
    learned: Vec<Learned>,
    kinds: Vec<Kind>,
) -> Result<()> {
    let what = "the query-perturbation sweeps";
    let base = Base {
        id: c.pair.id.clone(),
        title,
        query: c.query.0.clone(),
        positions: c.query.1.positions_file(what)?.input(),
        reference_positions: c.reference.1.positions_file(what)?.input(),
        learned,
        classical_fixed: c
            .classical
            .iter()
            .filter(|(spec, _)| spec.in_sweeps && !spec.reads_positions)
            .map(|(_, m)| (*m).clone())
            .collect(),
        classical_speed: rerun(
            c,
            |spec| spec.in_sweeps && !spec.reads_positions,
            "on the resampled query",
        ),
        reads_positions: rerun(c, |spec| spec.reads_positions, "with the level's positions"),
        eval_args: c.eval.clone(),
        kinds,
    };
    plan(p, &base)
}

/// The pair's classical methods that `keep` picks, to re-run at a level (a
/// method on images runs on descriptors there: a perturbed query has no
/// image folder).
fn rerun(
    c: &Pairing,
    keep: impl Fn(&super::family::Classical) -> bool,
    how: &str,
) -> Vec<Classical> {
    c.classical
        .iter()
        .filter(|(spec, _)| keep(spec))
        .map(|(spec, _)| Classical {
            label: spec.label.into(),
            args: match spec.on {
                MatchOn::Descriptors => spec.args.clone(),
                MatchOn::Images => spec
                    .on_resampled
                    .clone()
                    .expect("a method on images in the sweeps says how it runs on descriptors"),
            },
            reference: c.reference.0.clone(),
            description: format!("{}, {how}", spec.description),
        })
        .collect()
}

/// Plans every stage of the sweeps of `base`.
pub(crate) fn plan(p: &mut Planner, base: &Base) -> Result<()> {
    for kind in &base.kinds {
        let mut points = Vec::new();
        for &level in &kind.levels {
            points.push((level, plan_level(p, base, kind, level)?));
        }
        let classical = match kind.resamples() {
            true => base
                .classical_speed
                .iter()
                .map(|c| (c.label.clone(), MethodKind::Classical(c.args.method())))
                .collect(),
            false => base
                .classical_fixed
                .iter()
                .map(|m| (m.label.clone(), m.kind))
                .collect(),
        };
        p.plan.sweeps.push(Sweep {
            id: base.id.clone(),
            title: base.title.clone(),
            kind: kind.clone(),
            points,
            classical,
            learned: base
                .learned
                .iter()
                .map(|m| (m.label.clone(), m.kind))
                .collect(),
            fusion: base
                .reads_positions
                .iter()
                .filter(|c| c.args == MatchArgs::Fusion)
                .map(|c| c.label.clone())
                .collect(),
        });
    }
    Ok(())
}

/// Plans one level of a sweep; returns its evaluation stage.
fn plan_level(p: &mut Planner, base: &Base, kind: &Kind, level: f64) -> Result<Stage> {
    let unperturbed_tag = format!("{}-unperturbed", base.id);
    let tag = match kind.is_identity(level) {
        true => unperturbed_tag.clone(),
        false => format!("{}-{}-{}", base.id, kind.key, level),
    };
    let perturbed = |p: &mut Planner, tag: &str, level: f64| {
        let name = format!("perturb-{tag}");
        p.perturb(&name, &base.query, &base.positions, kind.args(level))
    };
    let pst = perturbed(p, &tag, level);
    // Where only positions change, a model that reads none localises as on
    // the unperturbed query: that one localisation stands for every level.
    let unperturbed = (!kind.resamples()).then(|| perturbed(p, &unperturbed_tag, 0.0));
    let mut methods = Vec::new();
    for m in &base.learned {
        let (tag, pst) = match &unperturbed {
            Some(u) if !m.reads_positions() => (&unperturbed_tag, u),
            _ => (&tag, &pst),
        };
        let name = format!("localize-{tag}-{}", m.label.to_lowercase());
        let query = Output::of(pst, "descriptors.npy");
        let positions = Output::of(pst, "positions.csv");
        let st = p.localize(&name, &m.train, &query, Some(&positions), 4.0);
        methods.push(MethodRef {
            label: m.label.clone(),
            dir: st.dir.clone(),
            description: m.description.clone(),
            kind: m.kind,
        });
    }
    let level_positions = (
        base.reference_positions.clone(),
        Output::of(&pst, "positions.csv"),
    );
    for c in &base.reads_positions {
        methods.push(match_on_level(
            p,
            &tag,
            &pst,
            c,
            Some(level_positions.clone()),
        )?);
    }
    // At the level that leaves the query as it is, the experiment's own
    // stages stand for the classical methods.
    if kind.resamples() && !kind.is_identity(level) {
        for c in &base.classical_speed {
            methods.push(match_on_level(p, &tag, &pst, c, None)?);
        }
    } else {
        methods.extend(base.classical_fixed.iter().cloned());
    }
    let note = match kind.is_identity(level) {
        true => "query not perturbed".to_string(),
        false => format!(
            "query perturbed: spl-perturb {}",
            kind.args(level).to_args().join(" ")
        ),
    };
    let jumps = kind.jumps && !kind.is_identity(level);
    let args = EvalArgs {
        query_map: Some(Output::of(&pst, "query_map.csv")),
        jumps: jumps.then(|| Output::of(&pst, "perturbation.json")),
        note: Some(note),
        // The strip figure reads query images by index, which resampling breaks.
        images: None,
        ..base.eval_args.clone()
    };
    Ok(p.evaluate(&format!("eval-{tag}"), &methods, args, 1.0))
}

/// The `spl-match` stage of method `c` on the perturbed query `pst` of
/// level `tag` (with `positions`, for a method that reads them).
fn match_on_level(
    p: &mut Planner,
    tag: &str,
    pst: &Stage,
    c: &Classical,
    positions: Option<(Output, Output)>,
) -> Result<MethodRef> {
    let inputs = MatchInputs {
        reference: c.reference.clone(),
        query: Output::of(pst, "descriptors.npy"),
        positions,
    };
    let name = format!("match-{tag}-{}", c.label.to_lowercase());
    let st = p.classical(&name, c.args.clone(), inputs, (Phase::Localisation, 2.0))?;
    Ok(MethodRef {
        label: c.label.clone(),
        dir: st.dir.clone(),
        description: c.description.clone(),
        kind: MethodKind::Classical(c.args.method()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{Action, Planned};
    use crate::plan::Plan;
    use crate::settings::Settings;
    use crate::stage::StageCache;
    use crate::sweep::{kinds, DRIFT_LEVELS, SPEED_LEVELS};
    use crate::tools::{NoiseUnit, ToolHashes};
    use serde_json::json;

    /// Plans the sweeps of `b`; returns the stages and the sweeps.
    fn planned(cache: &StageCache, tools: ToolHashes, b: &Base) -> (Vec<Planned>, Vec<Sweep>) {
        let s = Settings::example();
        let mut p = Planner {
            cache,
            s: &s,
            tools,
            plan: Plan::default(),
        };
        plan(&mut p, b).unwrap();
        (p.plan.stages, p.plan.sweeps)
    }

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
            positions: output("q.csv", "qsha"),
            reference_positions: output("r.csv", "rsha"),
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
                kind: MethodKind::Classical(crate::tools::Matcher::Delta),
            }],
            classical_speed: vec![Classical {
                label: "DD".into(),
                args: MatchArgs::Delta { l: 16 },
                reference: output("r.npy", "rkey"),
                description: "dd".into(),
            }],
            reads_positions: vec![Classical {
                label: "Fusion".into(),
                args: MatchArgs::Fusion,
                reference: output("r.npy", "rkey"),
                description: "fusion".into(),
            }],
            eval_args: EvalArgs {
                ground_truth: crate::tools::GroundTruth::frames(2),
                dataset: "d".into(),
                reference: "r".into(),
                query: "q".into(),
                tw: 10,
                weights: "w".into(),
                images: Some(("/r".into(), "/q".into())),
                query_map: None,
                note: None,
                jumps: None,
            },
            kinds: kinds(
                NoiseUnit::Steps,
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
        let (stages, sweeps) = planned(&cache, tools, &b);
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
        for sw in sweeps.iter().filter(|sw| !sw.kind.resamples()) {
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
        let (stages, sweeps) = planned(&cache, tools, &base(&cache));
        let levels: usize = kinds(
            NoiseUnit::Steps,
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
                args: MatchArgs::Fusion,
                query,
                positions,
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
                let args = args.to_args();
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

    /// The relocalisation sweep (a kind added as one file): its one-piece
    /// level is the unperturbed level of the others, and at each cut query
    /// every method runs again on `spl-perturb --pieces N`'s output.
    #[test]
    fn a_relocalisation_sweep_shares_the_query_in_order_and_reruns_each_method_on_the_cut_ones() {
        let tmp = tempfile::tempdir().unwrap();
        let cache = StageCache::new(tmp.path().into(), tmp.path().join("cache"));
        let mut b = base(&cache);
        b.kinds
            .push(super::super::relocalisation::kind(vec![1.0, 4.0]));
        let (stages, sweeps) = planned(&cache, ToolHashes::default(), &b);
        let sweep = |key: &str| sweeps.iter().find(|s| s.kind.key == key).unwrap();
        let (pieces, noise) = (sweep("pieces"), sweep("noise"));
        assert_eq!(pieces.points[0].1.dir, noise.points[0].1.dir);
        let stage = |name: &str| {
            stages
                .iter()
                .find(|p| p.stage.name == name)
                .unwrap_or_else(|| panic!("no stage {name}"))
        };
        let Action::Perturb { args, .. } = &stage("perturb-x-pieces-4").action else {
            panic!("not a perturbation")
        };
        assert_eq!(
            args.to_args(),
            ["--seed", "4", "--pieces", "4"].map(String::from)
        );
        for name in [
            "localize-x-pieces-4-spl",
            "match-x-pieces-4-dd",
            "match-x-pieces-4-fusion",
        ] {
            stage(name);
        }
        assert!(!stages.iter().any(|p| p.stage.name.contains("pieces-1")));
        assert_eq!(
            pieces.classical,
            vec![(
                "DD".to_string(),
                MethodKind::Classical(crate::tools::Matcher::Delta)
            )]
        );
    }

    fn count_fusion(stages: &[Planned]) -> usize {
        stages
            .iter()
            .filter(|p| {
                matches!(
                    &p.action,
                    Action::Match {
                        args: MatchArgs::Fusion,
                        ..
                    }
                )
            })
            .count()
    }
}
