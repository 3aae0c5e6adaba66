//! The experiments of one dataset as data: descriptors per traversal (the
//! CNN, or pixels), the learned models trained per reference, each query
//! localised, the classical methods on the same descriptors, one evaluation
//! per pair, and a per-pair hook for what a dataset adds (figures, sweeps,
//! timing). Every dataset file of this folder describes a [`Family`] and
//! hands it to [`plan`].

use crate::graph::{MethodKind, MethodRef, Output, Phase};
use crate::inputs::TraversalInputs;
use crate::plan::{Experiment, FrontEnd, PaperDataset, PaperTable, Skipped};
use crate::planner::{MatchInputs, Planner};
use crate::settings::Settings;
use crate::stage::Stage;
use crate::tools::{
    Arch, Bayer, Distance, EvalArgs, ExtractArgs, GroundTruth, LearnedInputs, MatchArgs, Schedule,
    TorchModel, TrainArgs,
};
use anyhow::{Context, Result};
use std::collections::BTreeMap;

/// A learned model trained on every reference of a family.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Model {
    pub label: &'static str,
    pub arch: Arch,
    pub inputs: LearnedInputs,
}

impl Model {
    /// Its kind in the plan.
    pub fn kind(&self) -> MethodKind {
        MethodKind::Learned {
            arch: self.arch,
            inputs: self.inputs,
            augmented: false,
        }
    }
}

pub(crate) const SPL: Model = Model {
    label: "SPL",
    arch: Arch::Spl,
    inputs: LearnedInputs::Both,
};
pub(crate) const BL: Model = Model {
    label: "BL-DeepSeqSLAM",
    arch: Arch::DeepSeqSlam,
    inputs: LearnedInputs::Both,
};
pub(crate) const SPL_DESCRIPTORS: Model = Model {
    label: "SPL-descriptors-only",
    arch: Arch::Spl,
    inputs: LearnedInputs::Descriptors,
};
pub(crate) const SPL_POSITIONS: Model = Model {
    label: "SPL-positions-only",
    arch: Arch::Spl,
    inputs: LearnedInputs::Positions,
};
/// SPL, the DeepSeqSLAM baseline and the two ablations.
pub(crate) const MODELS: [Model; 4] = [SPL, BL, SPL_DESCRIPTORS, SPL_POSITIONS];

/// A model trained besides the family's on one reference (not localised by
/// the family; a hook uses it).
pub(crate) struct ExtraModel {
    pub reference: String,
    pub label: String,
    pub args: TrainArgs,
    pub cost: f64,
}

/// What a classical method reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum MatchOn {
    /// The family's descriptors.
    Descriptors,
    /// The traversals' image folders (the method's own pixel front-end).
    Images,
}

/// A classical method of a family.
#[derive(Clone, Debug)]
pub(crate) struct Classical {
    pub label: &'static str,
    pub args: MatchArgs,
    pub on: MatchOn,
    pub description: String,
    /// In the query-perturbation sweeps (when the family has them).
    pub in_sweeps: bool,
    /// Its options on a resampled query, which has descriptors but no image
    /// folder (for a method on images that is in the sweeps).
    pub on_resampled: Option<MatchArgs>,
    /// It reads the traversals' positions (the fusion filter): it runs on
    /// the pairs whose traversals both have positions (the positions
    /// variants included), with their positions files, and in every level
    /// of the sweeps with the level's positions.
    pub reads_positions: bool,
}

/// The fusion filter's two rows (issue 17; not in the paper): with the
/// traversals' positions, and on descriptors alone.
pub(crate) fn fusion_methods(front: &str) -> Vec<Classical> {
    let fused = "fusion filter (not in the paper): a bank of discrete Bayes filters over the reference places, vision calibrated on the reference alone, position noise, odometry and speed found online";
    vec![
        Classical {
            label: "Fusion",
            args: MatchArgs::Fusion,
            on: MatchOn::Descriptors,
            description: format!("{fused}; {front} and the query's positions"),
            in_sweeps: false,
            on_resampled: None,
            reads_positions: true,
        },
        Classical {
            label: "Fusion-descriptors-only",
            args: MatchArgs::Fusion,
            on: MatchOn::Descriptors,
            description: format!("{fused}; {front} only"),
            in_sweeps: true,
            on_resampled: None,
            reads_positions: false,
        },
        Classical {
            label: "Fusion-positions-only",
            args: MatchArgs::FusionPositionsOnly,
            on: MatchOn::Descriptors,
            description: format!("{fused}; the query's positions only (--no-vision)"),
            in_sweeps: false,
            on_resampled: None,
            reads_positions: true,
        },
    ]
}

/// The classical methods on the CNN descriptors (Table IV's, and SeqSLAM on
/// its own pixel front-end); those marked `in_sweeps` are Gardens Point's
/// sweep references.
pub(crate) fn classical_on_cnn(tw: usize) -> Vec<Classical> {
    classical_on(tw, "the CNN descriptors")
}

/// [`classical_on_cnn`]'s methods on descriptors from `front` (the fusion
/// rows' descriptions name it).
pub(crate) fn classical_on(tw: usize, front: &str) -> Vec<Classical> {
    let c = |label, args, on, description: String, in_sweeps| Classical {
        label,
        args,
        on,
        description,
        in_sweeps,
        on_resampled: None,
        reads_positions: false,
    };
    use MatchOn::{Descriptors, Images};
    vec![
        c("Pairwise", MatchArgs::Pairwise { metric: Distance::Cosine }, Descriptors, "cosine similarity of single descriptors".into(), true),
        c("SeqSLAM-cosine", MatchArgs::SeqSlam { difference: Some(Distance::Cosine), resize: None, ds: Some(tw) }, Descriptors, format!("OpenSeqSLAM on cosine distances of the descriptors, ds {tw}"), true),
        c("SeqSLAM-SAD-pixels", MatchArgs::SeqSlam { difference: None, resize: Some((64, 32)), ds: Some(tw) }, Images, format!("OpenSeqSLAM on its own pixel front-end (grey 64×32, 8×8 patch normalisation, SAD), ds {tw}"), false),
        c("DD", MatchArgs::Delta { l: 16 }, Descriptors, "Delta Descriptors, L 16 (its paper's default)".into(), true),
        c("HMM", MatchArgs::Hmm { difference: Some(Distance::Cosine), length: tw }, Descriptors, format!("HMM/Viterbi on cosine distances, length {tw}"), false),
        c("ABLE", MatchArgs::Able { length: tw }, Descriptors, format!("ABLE, Hamming of mean-binarised concatenations, length {tw}"), true),
        c("OPR", MatchArgs::Opr, Descriptors, "OPR lazy graph search, defaults".into(), false),
        c("ISM", MatchArgs::Ism, Descriptors, "ISM shortest path through the data-association graph, cost 1/cosine, fan-out 5, non-matching cost 6 (its authors' demo)".into(), true),
        c("MCN", MatchArgs::Mcn, Descriptors, "MCN: sLSBH codes (4,096 projections by seeded Hadamard rotations, s 0.25) into a minicolumn network learnt on the reference, Jaccard of winner cells; defaults of the RA-L model's port".into(), true),
        c("VPR", MatchArgs::Vpr, Descriptors, "VPR: OPR's lazy search relocalising by dimensions hashing when the last 5 path nodes are hidden (non-match cost 3.7); its authors' example config".into(), true),
    ]
    .into_iter()
    .chain(fusion_methods(front))
    .collect()
}

/// Where a family's descriptors come from.
#[derive(Clone, Debug)]
pub(crate) enum Source {
    /// `spl-extract` (VGG16-NetVLAD, the run's weights, or the TorchScript
    /// network `model` of `spl run --model`) on every traversal; `bayer`: the
    /// Bayer pattern of raw mosaic images (Oxford RobotCar).
    Cnn {
        bayer: Option<Bayer>,
        model: Option<TorchModel>,
    },
    /// Pixel descriptors of every traversal in one in-process stage;
    /// `line`: what they are, for the report.
    Pixels { line: String },
    /// Descriptors given in a file per traversal (`spl run
    /// --reference-descriptors`, [`TraversalInputs::given`]): no stage makes
    /// them and no weights are read; `line`: where they came from.
    Given { line: String },
}

/// Rough stage costs, for ordering the pool (largest first).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Costs {
    /// Training per epoch: `[positions only, BL, SPL]`.
    pub learned: [f64; 3],
    pub localize: f64,
    pub classical: f64,
    pub evaluate: f64,
    /// Whether the costs above are for 200 frames and grow with the frames.
    pub per_200_frames: bool,
}

impl Costs {
    /// The CNN families' costs (Gardens Point, 200 frames: 1 per SPL epoch).
    pub const BY_FRAMES: Costs = Costs {
        learned: [0.3, 0.6, 1.0],
        localize: 5.0,
        classical: 2.0,
        evaluate: 1.0,
        per_200_frames: true,
    };

    fn scale(&self, inp: &TraversalInputs) -> f64 {
        if self.per_200_frames {
            inp.frames as f64 / 200.0
        } else {
            1.0
        }
    }

    fn train(&self, m: &Model) -> f64 {
        match (m.arch, m.inputs) {
            (_, LearnedInputs::Positions) => self.learned[0],
            (Arch::DeepSeqSlam, _) => self.learned[1],
            _ => self.learned[2],
        }
    }
}

/// What a [`Family`] planned for one pair, for its hook.
pub(crate) struct Pairing<'b> {
    pub pair: &'b PairSpec,
    pub reference: (&'b Output, &'b TraversalInputs),
    pub query: (&'b Output, &'b TraversalInputs),
    /// Every method of the experiment, in order.
    pub methods: &'b [MethodRef],
    /// The classical methods with their experiment method.
    pub classical: Vec<(&'b Classical, &'b MethodRef)>,
    pub eval: &'b EvalArgs,
    /// Trained models by (reference, label).
    pub models: &'b BTreeMap<(String, String), Stage>,
}

/// What a dataset adds to one pair after its evaluation is planned.
pub(crate) type PairHook = fn(&mut Planner, &Pairing) -> Result<()>;

/// How a [`Family`]'s matches are judged.
#[derive(Clone, Debug)]
pub(crate) enum Truth {
    /// By frame index (aligned traversals), within `--tolerance` frames.
    Frames,
    /// By position, within this many metres.
    Metres(f64),
    /// As given (a ground-truth file of `spl run`).
    File(GroundTruth),
}

/// One reference → query comparison of a [`Family`].
pub(crate) struct PairSpec {
    /// Experiment id, the prefix of its stage names (`gp-dl-nr`).
    pub id: String,
    pub reference: String,
    pub query: String,
    pub title: String,
    /// The paper's tables it has a column in.
    pub tables: Vec<PaperTable>,
    pub hook: Option<PairHook>,
    /// A variant of another pair that differs from it only in the query's
    /// positions: only the learned models that read positions are localised
    /// (each trained model is shared), no classical method runs.
    pub positions_variant: bool,
}

/// The experiments of one dataset.
pub(crate) struct Family {
    /// Stage-name tag (`gp` → `extract-gp-day_left`, `train-gp-day_left-spl`).
    pub tag: String,
    pub dataset: PaperDataset,
    /// Traversals in extraction order.
    pub traversals: Vec<(String, TraversalInputs)>,
    /// The traversals models are trained on, in order.
    pub references: Vec<String>,
    pub pairs: Vec<PairSpec>,
    pub source: Source,
    /// The learned models trained on each reference and localised on each pair.
    pub models: Vec<Model>,
    /// Each learned method's description.
    pub describe: fn(&Settings, &PairSpec, &Model) -> String,
    pub classical: Vec<Classical>,
    pub extra: Vec<ExtraModel>,
    pub epochs: usize,
    pub schedule: Schedule,
    /// How matches are judged.
    pub truth: Truth,
    /// The experiments' training line.
    pub training: String,
    pub costs: Costs,
}

impl Family {
    /// A family on the CNN front-end with the paper's four learned models
    /// and the classical methods on its descriptors, trained as the datasets
    /// beyond the mirror are (`--large-epochs`, full batch), judged by frame;
    /// a dataset sets what differs.
    pub fn cnn(
        tag: &str,
        dataset: PaperDataset,
        traversals: Vec<(String, TraversalInputs)>,
        references: Vec<String>,
        pairs: Vec<PairSpec>,
        s: &Settings,
    ) -> Self {
        Family {
            tag: tag.into(),
            dataset,
            traversals,
            references,
            pairs,
            source: Source::Cnn {
                bayer: None,
                model: None,
            },
            models: MODELS.to_vec(),
            describe: describe_cnn_model,
            classical: classical_on_cnn(s.tw),
            extra: Vec::new(),
            epochs: s.large_epochs,
            schedule: Schedule::PAPER,
            truth: Truth::Frames,
            training: super::dataset::training_beyond(s, &Schedule::PAPER),
            costs: Costs::BY_FRAMES,
        }
    }
}

/// The CNN families' learned-method description.
pub(crate) fn describe_cnn_model(s: &Settings, pair: &PairSpec, m: &Model) -> String {
    format!(
        "trained on {} ({}), softmax scores, TW {}",
        pair.reference,
        m.inputs.as_arg(),
        s.tw
    )
}

/// Plans the descriptors of every traversal; returns them by traversal,
/// the front-end line and the `--weights` line of the evaluations.
fn descriptors(
    p: &mut Planner,
    f: &Family,
) -> Result<(BTreeMap<String, Output>, FrontEnd, String)> {
    let s = p.s;
    let mut out = BTreeMap::new();
    match &f.source {
        Source::Cnn { bayer, model } => {
            let (w, network) = match model {
                Some(m) => (p.model_weights(m), "TorchScript network"),
                None => (p.weights()?, "VGG16-NetVLAD, weights"),
            };
            let args = ExtractArgs {
                precision: s.precision,
                bayer: *bayer,
                model: model.clone(),
            };
            for (t, inp) in &f.traversals {
                let name = format!("extract-{}-{t}", f.tag);
                let images = (inp.images.as_slice(), inp.images_sha.as_str());
                out.insert(t.clone(), p.extract(&name, images, args.clone())?);
            }
            let line = format!(
                "{network} {}, 224×224, {}{}",
                w.line(),
                s.precision,
                bayer
                    .map(|b| format!(
                        " (raw Bayer {} images demosaiced bilinearly at full resolution)",
                        b.as_arg().to_uppercase()
                    ))
                    .unwrap_or_default()
            );
            Ok((out, FrontEnd { line, cnn: true }, w.line()))
        }
        Source::Pixels { line } => {
            let lists: Vec<_> = f
                .traversals
                .iter()
                .map(|(t, inp)| (t.as_str(), inp.images.as_slice(), inp.images_sha.as_str()))
                .collect();
            let st = p.pixels(&format!("pixels-{}", f.tag), &lists);
            for (t, _) in &f.traversals {
                out.insert(t.clone(), Output::of(&st, &format!("{t}.npy")));
            }
            let front = FrontEnd {
                line: line.clone(),
                cnn: false,
            };
            Ok((out, front, line.clone()))
        }
        Source::Given { line } => {
            for (t, inp) in &f.traversals {
                let given = inp
                    .given
                    .as_ref()
                    .with_context(|| format!("{t}: no descriptors given"))?;
                out.insert(t.clone(), given.input());
            }
            let front = FrontEnd {
                line: line.clone(),
                cnn: false,
            };
            let weights = "none (the descriptors were given, not extracted)".to_string();
            Ok((out, front, weights))
        }
    }
}

/// A traversal's descriptors and inputs.
type Side<'b> = (&'b Output, &'b TraversalInputs);

/// Plans a [`Family`] (see there).
pub(crate) fn plan(p: &mut Planner, f: &Family) -> Result<()> {
    let (desc, front, weights_line) = descriptors(p, f)?;
    let traversal = |t: &str| -> Result<Side> {
        let inp = f
            .traversals
            .iter()
            .find(|(n, _)| n == t)
            .map(|(_, i)| i)
            .with_context(|| format!("{}: no traversal {t}", f.dataset.key()))?;
        Ok((&desc[t], inp))
    };
    let mut models = BTreeMap::new();
    for r in &f.references {
        train_on(p, f, r, traversal(r)?, &mut models);
    }
    for pair in &f.pairs {
        let sides = (traversal(&pair.reference)?, traversal(&pair.query)?);
        plan_pair(p, f, pair, sides, (&front, &weights_line), &models)?;
    }
    Ok(())
}

/// Plans the family's learned models (and its extra ones) on reference `r`.
fn train_on(
    p: &mut Planner,
    f: &Family,
    r: &str,
    (d, inp): Side,
    models: &mut BTreeMap<(String, String), Stage>,
) {
    let s = p.s;
    if let Err(why) = trains_on(s.tw, inp.frames) {
        p.plan.skipped.push(Skipped {
            what: format!("The learned models on {} {r}", f.dataset.name()),
            why,
        });
        return;
    }
    let positions = inp.positions_input();
    for m in &f.models {
        let mut args = TrainArgs::model(m.arch, m.inputs, s.tw, f.epochs);
        args.schedule = f.schedule;
        let cost = f.costs.train(m) * f.epochs as f64 * f.costs.scale(inp);
        let name = format!("train-{}-{r}-{}", f.tag, m.label.to_lowercase());
        let st = p.train(&name, d, positions.as_ref(), args, cost);
        models.insert((r.to_string(), m.label.to_string()), st);
    }
    for x in f.extra.iter().filter(|x| x.reference == r) {
        let name = format!("train-{}-{r}-{}", f.tag, x.label.to_lowercase());
        let st = p.train(&name, d, positions.as_ref(), x.args.clone(), x.cost);
        models.insert((r.to_string(), x.label.clone()), st);
    }
}

/// Plans one pair of a family: its learned and classical methods, their
/// evaluation, the pair's hook and the experiment the report reads.
fn plan_pair(
    p: &mut Planner,
    f: &Family,
    pair: &PairSpec,
    ((rd, rin), (qd, qin)): (Side, Side),
    (front, weights_line): (&FrontEnd, &str),
    models: &BTreeMap<(String, String), Stage>,
) -> Result<()> {
    let s = p.s;
    let id = pair.id.as_str();
    if front.cnn {
        p.note_fitting_on_query(
            &qin.images_sha,
            &format!("{} {}", f.dataset.name(), pair.query),
        );
    }
    let mut methods = learned_methods(p, f, pair, (qd, qin), models);
    let mut classical = Vec::new();
    for c in f
        .classical
        .iter()
        .filter(|c| !pair.positions_variant || c.reads_positions)
    {
        if let Some(m) = classical_method(p, f, pair, c, ((rd, rin), (qd, qin)))? {
            methods.push(m.clone());
            classical.push((c, m));
        }
    }
    let ground_truth = match &f.truth {
        Truth::Metres(metres) => GroundTruth::by_position(
            *metres,
            rin.positions_file("ground truth by position")?.path.clone(),
            qin.positions_file("ground truth by position")?.path.clone(),
        ),
        Truth::Frames => GroundTruth::frames(s.tolerance),
        Truth::File(gt) => gt.clone(),
    };
    let eval_args = EvalArgs {
        ground_truth: ground_truth.clone(),
        dataset: f.dataset.key().into(),
        reference: pair.reference.clone(),
        query: pair.query.clone(),
        tw: s.tw,
        weights: weights_line.to_string(),
        images: rin.image_dir.clone().zip(qin.image_dir.clone()),
        query_map: None,
        note: None,
        jumps: None,
    };
    let cost = f.costs.evaluate * f.costs.scale(qin);
    let eval = p.evaluate(&format!("eval-{id}"), &methods, eval_args.clone(), cost);
    if let Some(hook) = pair.hook {
        hook(
            p,
            &Pairing {
                pair,
                reference: (rd, rin),
                query: (qd, qin),
                methods: &methods,
                classical: classical.iter().map(|(c, m)| (*c, m)).collect(),
                eval: &eval_args,
                models,
            },
        )?;
    }
    p.plan.experiments.push(Experiment {
        id: id.into(),
        dataset: f.dataset,
        reference: pair.reference.clone(),
        query: pair.query.clone(),
        title: pair.title.clone(),
        methods,
        eval,
        front_end: front.clone(),
        training: f.training.clone(),
        ground_truth,
        tables: pair.tables.clone(),
    });
    Ok(())
}

/// The learned models of `pair` localised on its query (a positions
/// variant: only those that read positions).
fn learned_methods(
    p: &mut Planner,
    f: &Family,
    pair: &PairSpec,
    (qd, qin): Side,
    models: &BTreeMap<(String, String), Stage>,
) -> Vec<MethodRef> {
    let s = p.s;
    let mut methods = Vec::new();
    let reads_positions = |m: &&Model| m.inputs != LearnedInputs::Descriptors;
    for m in f
        .models
        .iter()
        .filter(|m| !pair.positions_variant || reads_positions(m))
    {
        // Not trained: the reference is too short for TW (said above).
        let Some(model) = models.get(&(pair.reference.clone(), m.label.to_string())) else {
            continue;
        };
        if qin.frames < s.tw {
            p.plan.skipped.push(Skipped {
                what: format!("{} on {}", m.label, pair.title),
                why: format!(
                    "the query has {} frames, fewer than TW = {} (`--tw`), so no window of it can be scored; a smaller --tw runs it",
                    qin.frames,
                    s.tw
                ),
            });
            continue;
        }
        let name = format!("localize-{}-{}", pair.id, m.label.to_lowercase());
        let cost = f.costs.localize * f.costs.scale(qin);
        let positions = qin.positions_input();
        let st = p.localize(&name, model, qd, positions.as_ref(), cost);
        methods.push(MethodRef {
            label: m.label.to_string(),
            dir: st.dir.clone(),
            description: (f.describe)(s, pair, m),
            kind: m.kind(),
        });
    }
    methods
}

/// Plans classical method `c` on `pair`; `None` (said in the plan's
/// skipped list, or silently for a method that reads positions on a pair
/// without them) when it cannot run.
fn classical_method(
    p: &mut Planner,
    f: &Family,
    pair: &PairSpec,
    c: &Classical,
    ((rd, rin), (qd, qin)): (Side, Side),
) -> Result<Option<MethodRef>> {
    let skip = |p: &mut Planner, why: String| {
        p.plan.skipped.push(Skipped {
            what: format!("{} on {}", c.label, pair.title),
            why,
        });
    };
    let (reference, query) = match c.on {
        MatchOn::Images => match (rin.images_input(), qin.images_input()) {
            (Some(r), Some(q)) => (r, q),
            _ => {
                skip(p, "it reads the images themselves (its own pixel front-end), and only descriptors were given; give the image folders beside them (--reference, --query) to run it".into());
                return Ok(None);
            }
        },
        MatchOn::Descriptors => (rd.clone(), qd.clone()),
    };
    if let Err(why) = c.args.runs_on(rin.frames, qin.frames) {
        skip(p, format!("{}{why}", tw_origin(&c.args, p.s.tw)));
        return Ok(None);
    }
    let positions = match c.reads_positions {
        // Both traversals need positions; without them the row is left out.
        true => match (rin.positions_input(), qin.positions_input()) {
            (Some(r), Some(q)) => Some((r, q)),
            _ => return Ok(None),
        },
        false => None,
    };
    let inputs = MatchInputs {
        reference,
        query,
        positions,
    };
    let name = format!("match-{}-{}", pair.id, c.label.to_lowercase());
    let cost = f.costs.classical * f.costs.scale(qin);
    let phase = Phase::TrainingAndClassical;
    let st = p.classical(&name, c.args.clone(), inputs, (phase, cost))?;
    Ok(Some(MethodRef {
        label: c.label.into(),
        dir: st.dir.clone(),
        description: c.description.clone(),
        kind: MethodKind::Classical(c.args.method()),
    }))
}

/// Whether the learned models can train on a reference of `frames` frames
/// with window length `tw`: spl-train needs `1 ≤ TW < frames` (at least two
/// windows, so that there are two places to tell apart).
fn trains_on(tw: usize, frames: usize) -> std::result::Result<(), String> {
    if tw < frames {
        Ok(())
    } else {
        Err(format!(
            "the reference has {frames} frames, and training needs more than TW = {tw} (`--tw`): a smaller --tw runs them"
        ))
    }
}

/// Where a classical method's sequence length comes from, when it is the
/// run's `--tw` (so that its reason for not running names the option the
/// user typed, not only the matcher's parameter).
fn tw_origin(args: &MatchArgs, tw: usize) -> String {
    let from_tw = match args {
        MatchArgs::SeqSlam { ds, .. } => *ds == Some(tw),
        MatchArgs::Hmm { length, .. } | MatchArgs::Able { length } => *length == tw,
        _ => false,
    };
    if from_tw {
        format!("its sequence length is TW = {tw} (`--tw`): ")
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::{classical_on_cnn, MatchOn};
    use crate::stage::StageCache;
    use crate::tools::match_cmd;

    /// `runs_on`, which decides at planning what a short route leaves out,
    /// agrees with what `spl-match` itself then accepts, for every classical
    /// method of the CNN families at several TWs and around every length
    /// boundary: the planner cannot list a method as runnable that then
    /// fails, nor leave out one that would have run.
    #[test]
    fn runs_on_agrees_with_spl_match_around_every_length_boundary() {
        let exe = std::env::current_exe().unwrap();
        // target/<profile>/deps/<test> → target/<profile>/spl-match
        let bin = exe.parent().and_then(|d| d.parent()).unwrap().to_path_buf();
        assert!(
            bin.join("spl-match").is_file(),
            "{} has no spl-match: build the workspace first (make build)",
            bin.display()
        );
        let tmp = tempfile::tempdir().unwrap();
        let cache = StageCache::new(bin, tmp.path().join("cache"));
        let descriptors = |n: usize, seed: usize| {
            let path = tmp.path().join(format!("d{n}-{seed}.npy"));
            let a = ndarray::Array2::from_shape_fn((n, 8), |(t, k)| {
                // Non-zero rows that differ from frame to frame.
                1.0 + ((t * 31 + k * 17 + seed * 7) % 23) as f32
            });
            spl_core::npy::write_f32(&path, &a).unwrap();
            path
        };
        let mut checked = 0;
        for tw in [4, 5, 10] {
            for c in classical_on_cnn(tw) {
                if c.on == MatchOn::Images || c.reads_positions {
                    continue;
                }
                for (nr, nq) in [
                    (2, 2),
                    (3, 5),
                    (6, 6),
                    (7, 4),
                    (9, 9),
                    (10, 10),
                    (11, 11),
                    (12, 9),
                    (16, 16),
                    (17, 15),
                ] {
                    let (r, q) = (descriptors(nr, 0), descriptors(nq, 1));
                    let out = tmp.path().join("out");
                    let o = match_cmd(&cache, &c.args, (&r, &q, None), &out, "1")
                        .unwrap()
                        .output()
                        .unwrap();
                    let planned = c.args.runs_on(nr, nq);
                    assert_eq!(
                        o.status.success(),
                        planned.is_ok(),
                        "{} (TW {tw}) on {nr} reference and {nq} query frames: spl-match {}, the planner {planned:?}\n{}",
                        c.label,
                        if o.status.success() { "ran" } else { "failed" },
                        String::from_utf8_lossy(&o.stderr)
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 200, "{checked}");
    }
}
