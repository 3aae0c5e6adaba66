//! The plan being built, and the only door into it: one method per kind of
//! stage, each keyed by one recipe — what determines its outputs (the tool's
//! hash, its typed options, its inputs named by stage key or file digest,
//! never by path) and [`KEY_VERSION`]. Every experiment, sweep and timing of
//! [`crate::experiments`] plans through these methods.

use crate::graph::{Action, MethodRef, Output, Phase, Planned, TimingInputs};
use crate::plan::{read_weights, Plan, WeightsInfo};
use crate::settings::Settings;
use crate::stage::{Stage, StageCache};
use crate::tools::{EvalArgs, ExtractArgs, MatchArgs, PerturbArgs, ToolHashes, TrainArgs};
use anyhow::{bail, Result};
use serde_json::{json, Value};

/// The version of the key recipes below. A change of what a key holds is a
/// deliberate step: bump this, and every stage runs again once.
///
/// 2 (issue 30): every stage kind has one recipe; inputs are named by stage
/// key or sha256 under `inputs`; the positions of a method that reads them
/// are inputs of its stage (no longer options of the fusion filter).
pub const KEY_VERSION: u32 = 2;

/// The inputs of an `spl-match` stage: reference and query (descriptors, or
/// image folders for a method on its own pixel front-end) and, for a method
/// that reads positions, the reference's and the query's positions.
pub(crate) struct MatchInputs {
    pub reference: Output,
    pub query: Output,
    pub positions: Option<(Output, Output)>,
}

/// The plan being built, with what every stage key needs.
pub(crate) struct Planner<'a> {
    pub cache: &'a StageCache,
    pub s: &'a Settings,
    pub tools: ToolHashes,
    pub plan: Plan,
}

impl Planner<'_> {
    /// A stage named `name` keyed by `key` (with the recipe's version);
    /// planned once: a second stage with the same folder is the first one.
    fn add(
        &mut self,
        name: &str,
        mut key: Value,
        action: Action,
        phase: Phase,
        cost: f64,
    ) -> Stage {
        key["recipe"] = json!(KEY_VERSION);
        let stage = self.cache.stage(name, key);
        if !self.plan.stages.iter().any(|p| p.stage.dir == stage.dir) {
            self.plan.stages.push(Planned {
                stage: stage.clone(),
                action,
                phase,
                cost,
            });
        }
        stage
    }

    /// The encoder weights (read once).
    pub fn weights(&mut self) -> Result<WeightsInfo> {
        if self.plan.weights.id.is_empty() {
            self.plan.weights = read_weights(self.cache, &self.s.weights)?;
        }
        Ok(self.plan.weights.clone())
    }

    /// The TorchScript network `m` as the run's front-end (read once): what
    /// the report names where it names the weights.
    pub fn model_weights(&mut self, m: &crate::tools::TorchModel) -> WeightsInfo {
        if self.plan.weights.id.is_empty() {
            let file = m
                .path
                .file_name()
                .map_or(String::new(), |f| f.to_string_lossy().into_owned());
            self.plan.weights = WeightsInfo {
                manifest: m.path.clone(),
                id: format!("torchscript:{file}"),
                sha256: m.sha.clone(),
                description: format!(
                    "a TorchScript descriptor network ({}, `spl run --model`), input normalised `{}`{}",
                    m.path.display(),
                    m.normalise,
                    if m.l2_normalise { ", outputs L2-normalised" } else { "" }
                ),
                paper: false,
                fitted_on: None,
                fitted_on_queries: Vec::new(),
            };
        }
        self.plan.weights.clone()
    }

    /// Notes `query` (a query traversal on the CNN front-end, its images'
    /// digest `images_sha`) when the weights were fitted on those very
    /// images: the report then says its numbers are not held out.
    pub fn note_fitting_on_query(&mut self, images_sha: &str, query: &str) {
        let w = &mut self.plan.weights;
        let fitted = w.fitted_on.as_ref().and_then(|f| f.digest.as_deref());
        if fitted == Some(images_sha) && !w.fitted_on_queries.iter().any(|q| q == query) {
            w.fitted_on_queries.push(query.to_string());
        }
    }

    /// An `spl-extract` stage: the run's weights on `images` (digest
    /// `images_sha`); returns its descriptors.
    pub fn extract(
        &mut self,
        name: &str,
        images: (&[std::path::PathBuf], &str),
        args: ExtractArgs,
    ) -> Result<Output> {
        let network = match &args.model {
            Some(m) => {
                json!({"model": m.sha, "normalise": m.normalise, "l2_normalise": m.l2_normalise})
            }
            None => {
                let w = self.weights()?;
                let manifest_sha = self.cache.file_sha(&self.s.weights)?;
                json!({"weights": w.sha256, "manifest": manifest_sha})
            }
        };
        let key = json!({"tool": self.tools.extract, "network": network,
            "inputs": {"images": images.1}, "precision": args.precision.as_arg(),
            "bayer": args.bayer.map(|b| b.as_arg()), "resize": "exact", "size": 224});
        let action = Action::Extract {
            images: images.0.to_vec(),
            args,
        };
        let cost = images.0.len() as f64;
        let st = self.add(name, key, action, Phase::Descriptors, cost);
        Ok(Output::of(&st, "descriptors.npy"))
    }

    /// The in-process pixel descriptors of every `(traversal, images,
    /// images digest)`, one file `<traversal>.npy` each.
    pub fn pixels(&mut self, name: &str, lists: &[(&str, &[std::path::PathBuf], &str)]) -> Stage {
        let inputs: serde_json::Map<String, Value> = lists
            .iter()
            .map(|(t, _, sha)| (t.to_string(), json!(sha)))
            .collect();
        let key = json!({"version": crate::pixels::VERSION, "inputs": inputs});
        let lists = lists
            .iter()
            .map(|(t, images, _)| (images.to_vec(), format!("{t}.npy")))
            .collect();
        self.add(name, key, Action::Pixels { lists }, Phase::Descriptors, 5.0)
    }

    /// An `spl-train` stage on `descriptors` and `positions` (none for a
    /// route without them).
    pub fn train(
        &mut self,
        name: &str,
        descriptors: &Output,
        positions: Option<&Output>,
        args: TrainArgs,
        cost: f64,
    ) -> Stage {
        let key = json!({"tool": self.tools.train, "args": args.to_args(),
            "inputs": {"descriptors": descriptors.key, "positions": positions.map(|p| &p.key)}});
        let action = Action::Train {
            descriptors: descriptors.file.clone(),
            positions: positions.map(|p| p.file.clone()),
            args,
        };
        self.add(name, key, action, Phase::TrainingAndClassical, cost)
    }

    /// An `spl-perturb` stage on a query's descriptors and positions; its
    /// folder holds `descriptors.npy`, `positions.csv`, `query_map.csv`.
    pub fn perturb(
        &mut self,
        name: &str,
        query: &Output,
        positions: &Output,
        args: PerturbArgs,
    ) -> Stage {
        let key = json!({"tool": self.tools.perturb, "args": args.to_args(),
            "inputs": {"descriptors": query.key, "positions": positions.key}});
        let action = Action::Perturb {
            descriptors: query.file.clone(),
            positions: positions.file.clone(),
            args,
        };
        self.add(name, key, action, Phase::TrainingAndClassical, 1.0)
    }

    /// An `spl-localize` stage: the model of `model` on `query` with its
    /// `positions` (none for a route without them).
    pub fn localize(
        &mut self,
        name: &str,
        model: &Stage,
        query: &Output,
        positions: Option<&Output>,
        cost: f64,
    ) -> Stage {
        let key = json!({"tool": self.tools.localize,
            "inputs": {"model": model.key, "query": query.key, "positions": positions.map(|p| &p.key)}});
        let action = Action::Localize {
            model: model.path("run"),
            query: query.file.clone(),
            positions: positions.map(|p| p.file.clone()),
        };
        self.add(name, key, action, Phase::Localisation, cost)
    }

    /// An `spl-match` stage. Positions go only to a method that reads them:
    /// a plan that gives them to another is an error, not a silent fusion.
    pub fn classical(
        &mut self,
        name: &str,
        args: MatchArgs,
        inputs: MatchInputs,
        (phase, cost): (Phase, f64),
    ) -> Result<Stage> {
        if inputs.positions.is_some() && !args.method().reads_positions() {
            bail!(
                "{name}: `spl-match {}` reads no positions, but the plan gives it some",
                args.method().as_arg()
            );
        }
        let key = json!({"tool": self.tools.matcher, "method": args.method().as_arg(), "args": args.to_args(),
            "inputs": {"reference": inputs.reference.key, "query": inputs.query.key,
                       "positions": inputs.positions.as_ref().map(|(r, q)| [&r.key, &q.key])}});
        let action = Action::Match {
            args,
            reference: inputs.reference.file,
            query: inputs.query.file,
            positions: inputs.positions.map(|(r, q)| (r.file, q.file)),
        };
        Ok(self.add(name, key, action, phase, cost))
    }

    /// An `spl-eval evaluate` stage of labelled methods; `ground_truth_sha`:
    /// the digest of a ground-truth file the options name.
    pub fn evaluate(
        &mut self,
        name: &str,
        methods: &[MethodRef],
        args: EvalArgs,
        cost: f64,
    ) -> Stage {
        let keys: Vec<&str> = methods
            .iter()
            .map(|m| m.dir.file_name().and_then(|n| n.to_str()).unwrap_or(""))
            .collect();
        let key = json!({"tool": self.tools.eval, "args": args.key_args(),
            "labels": methods.iter().map(|m| m.label.as_str()).collect::<Vec<_>>(),
            "inputs": {"methods": keys, "ground_truth": args.ground_truth.file_sha()}});
        let action = Action::Evaluate {
            methods: methods
                .iter()
                .map(|m| (m.label.clone(), m.dir.clone()))
                .collect(),
            args,
        };
        self.add(name, key, action, Phase::Evaluation, cost)
    }

    /// A Table VI timing stage on a real pair; `inputs`: what identifies
    /// the files of `t`.
    pub fn timing(&mut self, name: &str, t: TimingInputs, inputs: Value) -> Stage {
        let key = json!({"tools": [self.tools.localize, self.tools.matcher],
            "device": self.s.device.as_arg(), "inputs": inputs});
        self.add(name, key, Action::Timing(Box::new(t)), Phase::Timing, 0.0)
    }

    /// A Table VI timing stage on a synthetic route of `frames` × `dim`.
    pub fn timing_synthetic(&mut self, frames: usize, dim: usize) -> Stage {
        let key = json!({"tools": [self.tools.train, self.tools.localize, self.tools.matcher],
            "frames": frames, "dim": dim, "device": self.s.device.as_arg(), "version": 1});
        let action = Action::TimingSynthetic { frames, dim };
        self.add(
            &format!("timing-synthetic-{frames}"),
            key,
            action,
            Phase::Timing,
            0.0,
        )
    }
}
