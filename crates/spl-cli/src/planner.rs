//! The plan being built: one method per kind of stage, each keyed by what
//! determines its outputs (tool hash, typed options, upstream keys, input
//! hashes). The experiments of [`crate::experiments`] are written with it.

use crate::graph::{Action, MethodRef, Output, Phase, Planned};
use crate::inputs::TraversalInputs;
use crate::plan::{read_weights, Plan, WeightsInfo};
use crate::settings::Settings;
use crate::stage::{Stage, StageCache};
use crate::tools::{EvalArgs, MatchArgs, ToolHashes, TrainArgs};
use anyhow::Result;
use serde_json::{json, Value};
use std::path::PathBuf;

/// The plan being built, with what every stage key needs.
pub(crate) struct Planner<'a> {
    pub cache: &'a StageCache,
    pub s: &'a Settings,
    pub tools: ToolHashes,
    pub plan: Plan,
}

impl Planner<'_> {
    /// Adds a stage.
    pub fn push(&mut self, stage: &Stage, action: Action, phase: Phase, cost: f64) {
        self.plan.stages.push(Planned {
            stage: stage.clone(),
            action,
            phase,
            cost,
        });
    }

    /// The encoder weights (read once).
    pub fn weights(&mut self) -> Result<WeightsInfo> {
        if self.plan.weights.id.is_empty() {
            self.plan.weights = read_weights(self.cache, &self.s.weights)?;
        }
        Ok(self.plan.weights.clone())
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

    /// An `spl-train` stage on `descriptors` and the positions of `inp`.
    pub fn train(
        &mut self,
        name: &str,
        descriptors: &Output,
        inp: &TraversalInputs,
        args: TrainArgs,
        cost: f64,
    ) -> Stage {
        let st = self.cache.stage(
            name,
            json!({"tool": self.tools.train, "descriptors": descriptors.key, "positions": inp.positions.as_ref().map(|p| &p.sha), "args": args.to_args()}),
        );
        let action = Action::Train {
            descriptors: descriptors.file.clone(),
            positions: inp.positions.as_ref().map(|p| p.path.clone()),
            args,
        };
        self.push(&st, action, Phase::TrainingAndClassical, cost);
        st
    }

    /// An `spl-localize` stage: the model of `model` on `query` with the
    /// positions of `inp`.
    pub fn localize(
        &mut self,
        name: &str,
        model: &Stage,
        query: &Output,
        inp: &TraversalInputs,
        cost: f64,
    ) -> Stage {
        let st = self.cache.stage(
            name,
            json!({"tool": self.tools.localize, "model": model.key, "query": query.key, "positions": inp.positions.as_ref().map(|p| &p.sha)}),
        );
        let action = Action::Localize {
            model: model.path("run"),
            query: query.file.clone(),
            positions: inp.positions.as_ref().map(|p| p.path.clone()),
        };
        self.push(&st, action, Phase::Localisation, cost);
        st
    }

    /// An `spl-match` stage; `upstream` identifies its inputs in the key.
    pub fn classical(
        &mut self,
        name: &str,
        args: MatchArgs,
        upstream: Value,
        (reference, query): (PathBuf, PathBuf),
        cost: f64,
    ) -> Stage {
        let st = self.cache.stage(
            name,
            json!({"tool": self.tools.matcher, "method": args.method(), "args": args.key_args(), "inputs": upstream}),
        );
        let action = Action::Match {
            args,
            reference,
            query,
        };
        self.push(&st, action, Phase::TrainingAndClassical, cost);
        st
    }

    /// The `spl-eval evaluate` stage of one experiment's methods.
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
        let mut key = json!({"tool": self.tools.eval, "methods": keys, "labels": methods.iter().map(|m| m.label.clone()).collect::<Vec<_>>(), "args": args.to_args()});
        // Only when there is one: the keys of the other evaluations stay as they were.
        if let Some(sha) = args.ground_truth.file_sha() {
            key["ground_truth_sha256"] = json!(sha);
        }
        let st = self.cache.stage(name, key);
        let action = Action::Evaluate {
            methods: methods
                .iter()
                .map(|m| (m.label.clone(), m.dir.clone()))
                .collect(),
            args,
        };
        self.push(&st, action, Phase::Evaluation, cost);
        st
    }
}
