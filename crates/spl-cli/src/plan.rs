//! The experiments of `spl reproduce` as a plan of cached stages.
//!
//! Every stage is planned before anything runs (its key depends on its
//! inputs and on its upstream stages' keys, not on their outputs), so
//! `--dry-run` can print the whole plan, with what is cached, and the run
//! itself goes phase by phase: inputs → descriptors → training and classical
//! methods → localisation → evaluation → timing → report.

use crate::stage::{Stage, Workspace};
use anyhow::{Context, Result};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Settings of a reproduction run (the CLI's options, resolved).
#[derive(Clone, Debug)]
pub struct Settings {
    /// Encoder weights manifest.
    pub weights: PathBuf,
    /// TW of SPL / BL and of the sequence methods' length where they have one.
    pub tw: usize,
    /// Epochs on Gardens Point (paper: 200).
    pub gp_epochs: usize,
    /// Epochs on Nordland.
    pub nordland_epochs: usize,
    /// Mini-batch on Nordland (None = all windows, the paper's full batch).
    pub nordland_batch: Option<usize>,
    /// Frame tolerance of the single-tolerance metrics (Tables IV, V).
    pub tolerance: usize,
    /// Parallel jobs.
    pub jobs: usize,
    /// libtorch / rayon threads per job.
    pub threads_per_job: usize,
    /// Device for extraction, training and localisation (`auto`, `cpu`, `cuda`).
    pub device: String,
    /// Encoder precision (`fp32`, `bf16`).
    pub precision: String,
    /// Also time a synthetic 35,768-frame route.
    pub full: bool,
    /// Which experiments.
    pub gardens_point: bool,
    /// Nordland 64×32 summer→winter.
    pub nordland: bool,
    /// Table VI timing.
    pub timing: bool,
    /// Query-perturbation sweeps (noise, drift, speed) and the robustness-trained SPL models.
    pub sweeps: bool,
    /// TWs of the AUC-against-TW figure (empty: not run).
    pub tw_sweep: Vec<usize>,
}

/// What a stage does.
#[derive(Clone, Debug)]
pub enum Action {
    /// `spl-extract` on a list of images.
    Extract { images: Vec<PathBuf> },
    /// Pixel descriptors of two image lists (reference, query), in-process.
    Pixels {
        reference: Vec<PathBuf>,
        query: Vec<PathBuf>,
    },
    /// `spl-train`.
    Train {
        descriptors: PathBuf,
        positions: PathBuf,
        args: Vec<String>,
    },
    /// `spl-perturb` on a query traversal (descriptors and positions).
    Perturb {
        descriptors: PathBuf,
        positions: PathBuf,
        args: Vec<String>,
    },
    /// `spl-localize`.
    Localize {
        model: PathBuf,
        query: PathBuf,
        positions: PathBuf,
    },
    /// `spl-match <method> args`.
    Match {
        method: String,
        args: Vec<String>,
        reference: PathBuf,
        query: PathBuf,
    },
    /// `spl-eval evaluate`.
    Evaluate {
        methods: Vec<(String, PathBuf)>,
        args: Vec<String>,
    },
    /// Table VI timing on the Nordland pair.
    Timing {
        model: PathBuf,
        query_descriptors: PathBuf,
        query_positions: PathBuf,
        reference_descriptors: PathBuf,
        reference_images: PathBuf,
        query_images: PathBuf,
    },
    /// Table VI timing on a synthetic 35,768-frame route (`--full`).
    TimingSynthetic { frames: usize, dim: usize },
}

/// A planned stage.
#[derive(Clone, Debug)]
pub struct Planned {
    /// Folder, key, fingerprint.
    pub stage: Stage,
    /// What to run.
    pub action: Action,
    /// Phase (stages of one phase are independent).
    pub phase: u8,
    /// Rough cost, for ordering the pool (largest first).
    pub cost: f64,
}

/// One method of an experiment: label → stage whose folder holds
/// `scores.npy` / `matches.csv`.
#[derive(Clone, Debug)]
pub struct MethodRef {
    /// Label in tables and figures.
    pub label: String,
    /// The stage folder.
    pub dir: PathBuf,
    /// What the method is (front-end, parameters).
    pub description: String,
}

/// One reference → query comparison.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// Short id (`gp-dl-nr`).
    pub id: String,
    /// Dataset key.
    pub dataset: String,
    /// Reference traversal.
    pub reference: String,
    /// Query traversal.
    pub query: String,
    /// Title (`Gardens Point D-L→N-R`).
    pub title: String,
    /// Methods evaluated together (same query set).
    pub methods: Vec<MethodRef>,
    /// The evaluation stage.
    pub eval: Stage,
    /// What produced the descriptors.
    pub front_end: String,
    /// Training settings line.
    pub training: String,
}

/// An experiment of the paper that this run cannot do.
#[derive(Clone, Debug)]
pub struct Skipped {
    /// What (table and experiment).
    pub what: String,
    /// Why and how to get it.
    pub why: String,
}

/// The whole plan.
#[derive(Debug, Default)]
pub struct Plan {
    /// Stages in phase order.
    pub stages: Vec<Planned>,
    /// Experiments for the report.
    pub experiments: Vec<Experiment>,
    /// Table VI timing stages (Nordland 3,576 and, with --full, synthetic).
    pub timing: Vec<Stage>,
    /// Skipped experiments.
    pub skipped: Vec<Skipped>,
    /// Query-perturbation sweeps.
    pub sweeps: Vec<crate::sweep::Sweep>,
    /// The AUC-against-TW figure: (label, TW, evaluation stage).
    pub tw_points: Vec<(String, usize, Stage)>,
    /// Weights id, sha256 and whether they are the paper's.
    pub weights: WeightsInfo,
    /// Data provenance lines.
    pub data: Vec<String>,
}

/// What the encoder weights are.
#[derive(Clone, Debug, Default)]
pub struct WeightsInfo {
    /// Manifest path.
    pub manifest: PathBuf,
    /// Manifest `id`.
    pub id: String,
    /// sha256 of the safetensors file.
    pub sha256: String,
    /// Manifest `description`.
    pub description: String,
    /// Whether the manifest says these are the paper's weights.
    pub paper: bool,
}

impl WeightsInfo {
    /// One line naming the weights, for every number they produced.
    pub fn line(&self) -> String {
        format!(
            "{} (sha256 {}…){}",
            self.id,
            &self.sha256[..self.sha256.len().min(12)],
            if self.paper {
                ""
            } else {
                ", NOT the paper's weights"
            }
        )
    }
}

/// Reads the weights manifest (NAME.json beside NAME.safetensors).
pub fn read_weights(ws: &Workspace, manifest: &Path) -> Result<WeightsInfo> {
    let text = std::fs::read_to_string(manifest).with_context(|| {
        format!(
            "reading the weights manifest {} (build the offline default with `make weights`)",
            manifest.display()
        )
    })?;
    let v: Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not JSON", manifest.display()))?;
    let tensors = manifest.with_extension("safetensors");
    let sha = ws.file_sha(&tensors).with_context(|| {
        format!(
            "the weights manifest {} needs {} beside it",
            manifest.display(),
            tensors.display()
        )
    })?;
    let paper = v["paper_weights"].as_bool().unwrap_or(false);
    Ok(WeightsInfo {
        manifest: manifest.to_path_buf(),
        id: v["id"].as_str().unwrap_or("?").to_string(),
        sha256: sha,
        description: v["description"].as_str().unwrap_or("").to_string(),
        paper,
    })
}

fn tool_sha(ws: &Workspace, name: &str, dry: bool) -> Result<String> {
    match ws.tool(name) {
        Ok(p) => ws.file_sha(&p),
        Err(e) if dry => Ok(format!("missing: {e}")),
        Err(e) => Err(e),
    }
}

/// Writes `x,y` rows (no header) atomically.
fn write_positions(path: &Path, rows: &ndarray::Array2<f64>) -> Result<()> {
    let mut s = String::new();
    for r in rows.rows() {
        s.push_str(&format!("{},{}\n", r[0], r[1]));
    }
    spl_core::write_atomic(path, |w| w.write_all(s.as_bytes()))?;
    Ok(())
}

/// A loaded traversal's inputs on disk.
struct Inputs {
    images: Vec<PathBuf>,
    image_dir: PathBuf,
    positions: PathBuf,
    images_sha: String,
    positions_sha: String,
    /// The positions written, `[frames × 2]`.
    xy: ndarray::Array2<f64>,
}

/// Loads `dataset/traversal`.
fn load(
    dataset: &str,
    traversal: &str,
    opts: &spl_data::LoadOptions,
) -> Result<spl_data::Traversal> {
    spl_data::load(dataset, traversal, opts)
        .with_context(|| format!("loading {dataset}/{traversal}"))
}

/// Writes a loaded traversal's positions for the tools; with a projection,
/// GPS degrees become local metres (`-positions-m.csv`).
fn inputs(
    ws: &Workspace,
    dataset: &str,
    traversal: &str,
    t: spl_data::Traversal,
    projection: Option<&spl_data::LocalProjection>,
) -> Result<Inputs> {
    let pos = t
        .positions
        .as_ref()
        .with_context(|| format!("{dataset}/{traversal} has no positions"))?;
    let (pos, suffix) = match projection {
        Some(p) => (
            pos.to_metres(p)
                .with_context(|| format!("{dataset}/{traversal}: positions to metres"))?,
            "-m",
        ),
        None => (pos.clone(), ""),
    };
    let path = ws
        .cache
        .join("inputs")
        .join(format!("{dataset}-{traversal}-positions{suffix}.csv"));
    write_positions(&path, &pos.data)?;
    let image_dir = t
        .images
        .first()
        .and_then(|p| p.parent())
        .context("empty traversal")?
        .to_path_buf();
    Ok(Inputs {
        images_sha: ws.files_sha(&t.images)?,
        positions_sha: ws.file_sha(&path)?,
        image_dir,
        images: t.images,
        positions: path,
        xy: pos.data,
    })
}

/// A classical method: label, `spl-match` method, arguments, reference, query, description.
type ClassicalGp = (
    &'static str,
    &'static str,
    Vec<String>,
    PathBuf,
    PathBuf,
    String,
);
/// As [`ClassicalGp`], with whether the inputs are image folders.
type ClassicalNl = (
    &'static str,
    &'static str,
    Vec<String>,
    PathBuf,
    PathBuf,
    bool,
    String,
);

/// The training runs of one reference: (label suffix, arch, inputs).
const MODELS: [(&str, &str, &str); 4] = [
    ("SPL", "spl", "both"),
    ("BL-DeepSeqSLAM", "deepseqslam", "both"),
    ("SPL-descriptors-only", "spl", "descriptors"),
    ("SPL-positions-only", "spl", "positions"),
];

/// How far the query season's GPS is from the reference season's at the
/// same (synchronised) frame: the positional input the learned models get on
/// Nordland. Median distance, and the median lag to the nearest reference
/// position, in frames.
fn gps_disagreement(reference: &ndarray::Array2<f64>, query: &ndarray::Array2<f64>) -> String {
    let n = reference.nrows().min(query.nrows());
    let dist = |a: ndarray::ArrayView1<f64>, b: ndarray::ArrayView1<f64>| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
    };
    let median = |mut v: Vec<f64>| -> f64 {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let same: Vec<f64> = (0..n)
        .map(|j| dist(reference.row(j), query.row(j)))
        .collect();
    let within = |m: f64| same.iter().filter(|&&d| d <= m).count() as f64 / n.max(1) as f64;
    // Lag to the nearest reference position, on every 10th query frame.
    let lags: Vec<f64> = (0..n)
        .step_by(10)
        .map(|j| {
            let best = (0..n)
                .min_by(|&a, &b| {
                    dist(reference.row(a), query.row(j))
                        .total_cmp(&dist(reference.row(b), query.row(j)))
                })
                .unwrap_or(j);
            (best as f64 - j as f64).abs()
        })
        .collect();
    format!(
        "Nordland GPS as the learned models' positional input: the winter log at frame j lies a median {:.1} km from the summer log at the same frame ({:.0} % of frames within 200 m, {:.0} % within 1 km); the nearest summer position is a median {:.0} frames away from j (measured here on the row-aligned logs). The frames are synchronised across seasons (ground truth j ↔ j), the per-second GPS logs are not: the query's positions point tens of frames away from its place, so on Nordland positions mislead SPL/BL rather than help them",
        median(same.clone()) / 1000.0,
        100.0 * within(200.0),
        100.0 * within(1000.0),
        median(lags)
    )
}

/// The robustness-trained SPL models (issue 7), trained on Gardens Point
/// day_left for the sweeps: label and the `spl-train` options.
const ROBUST_GP: [(&str, &[&str]); 2] = [
    (
        "SPL-noise-aug",
        &["--augment-noise", "2", "--augment-unit", "steps"],
    ),
    ("SPL-speed-aug", &["--augment-speed", "0.5,2"]),
];

/// Builds the plan. With `dry`, missing tools do not stop planning.
pub fn build(ws: &Workspace, s: &Settings, dry: bool) -> Result<Plan> {
    let mut plan = Plan::default();
    let t_extract = tool_sha(ws, "spl-extract", dry)?;
    let t_train = tool_sha(ws, "spl-train", dry)?;
    let t_loc = tool_sha(ws, "spl-localize", dry)?;
    let t_match = tool_sha(ws, "spl-match", dry)?;
    let t_eval = tool_sha(ws, "spl-eval", dry)?;
    let sweep_tools = crate::sweep::Tools {
        perturb: if s.sweeps {
            tool_sha(ws, "spl-perturb", dry)?
        } else {
            String::new()
        },
        localize: t_loc.clone(),
        matcher: t_match.clone(),
        eval: t_eval.clone(),
    };
    let threads = s.threads_per_job;
    let opts = spl_data::LoadOptions::default();

    // ---------------------------------------------------------------- Gardens Point
    if s.gardens_point {
        let w = read_weights(ws, &s.weights)?;
        plan.weights = w.clone();
        let gp = "gardens_point";
        let root = spl_data::locate(spl_data::Dataset::GardensPoint)
            .context("Gardens Point is needed (`make data-gardens_point`)")?;
        plan.data.push(format!(
            "Gardens Point Walking: {} (day_left, day_right, night_right; 200 frames each; synthetic positions `positions_synthetic.csv`, the same for all three, as the paper's protocol)",
            root.display()
        ));
        let mut ext = std::collections::BTreeMap::new();
        for t in ["day_left", "day_right", "night_right"] {
            let inp = inputs(ws, gp, t, load(gp, t, &opts)?, None)?;
            let st = ws.stage(
                &format!("extract-gp-{t}"),
                json!({"tool": t_extract, "weights": w.sha256, "manifest": ws.file_sha(&s.weights)?,
                       "images": inp.images_sha, "precision": s.precision, "resize": "exact", "size": 224}),
            );
            plan.stages.push(Planned {
                stage: st.clone(),
                action: Action::Extract {
                    images: inp.images.clone(),
                },
                phase: 1,
                cost: 200.0,
            });
            ext.insert(t, (st, inp));
        }
        let front = format!(
            "VGG16-NetVLAD, weights {}, 224×224, {}",
            w.line(),
            s.precision
        );
        let mut models = std::collections::BTreeMap::new();
        for r in ["day_left", "day_right"] {
            let (est, inp) = &ext[r];
            for (label, arch, inputs_kind) in MODELS {
                let args = vec![
                    "--arch".into(),
                    arch.into(),
                    "--inputs".into(),
                    inputs_kind.into(),
                    "--tw".into(),
                    s.tw.to_string(),
                    "--epochs".into(),
                    s.gp_epochs.to_string(),
                    "--seed".into(),
                    "0".into(),
                ];
                let st = ws.stage(
                    &format!("train-gp-{r}-{}", label.to_lowercase()),
                    json!({"tool": t_train, "descriptors": est.key, "positions": inp.positions_sha, "args": args}),
                );
                let cost = match inputs_kind {
                    "positions" => 0.3,
                    _ if arch == "deepseqslam" => 0.6,
                    _ => 1.0,
                } * s.gp_epochs as f64;
                plan.stages.push(Planned {
                    stage: st.clone(),
                    action: Action::Train {
                        descriptors: est.path("descriptors.npy"),
                        positions: inp.positions.clone(),
                        args,
                    },
                    phase: 2,
                    cost,
                });
                models.insert((r, label.to_string()), st);
            }
            if s.sweeps && r == "day_left" {
                for (label, aug) in ROBUST_GP {
                    let mut args = vec![
                        "--tw".to_string(),
                        s.tw.to_string(),
                        "--epochs".into(),
                        s.gp_epochs.to_string(),
                        "--seed".into(),
                        "0".into(),
                    ];
                    args.extend(aug.iter().map(|a| a.to_string()));
                    let st = ws.stage(
                        &format!("train-gp-{r}-{}", label.to_lowercase()),
                        json!({"tool": t_train, "descriptors": est.key, "positions": inp.positions_sha, "args": args}),
                    );
                    plan.stages.push(Planned {
                        stage: st.clone(),
                        action: Action::Train {
                            descriptors: est.path("descriptors.npy"),
                            positions: inp.positions.clone(),
                            args,
                        },
                        phase: 2,
                        cost: 2.0 * s.gp_epochs as f64,
                    });
                    models.insert((r, label.to_string()), st);
                }
            }
        }
        for (id, r, q, title) in [
            (
                "gp-dl-nr",
                "day_left",
                "night_right",
                "Gardens Point D-L→N-R",
            ),
            ("gp-dr-dl", "day_right", "day_left", "Gardens Point D-R→D-L"),
            (
                "gp-dr-nr",
                "day_right",
                "night_right",
                "Gardens Point D-R→N-R",
            ),
        ] {
            let (rst, rin) = &ext[r];
            let (qst, qin) = &ext[q];
            let mut methods = Vec::new();
            for (label, _, inputs_kind) in MODELS {
                let m = &models[&(r, label.to_string())];
                let st = ws.stage(
                    &format!("localize-{id}-{}", label.to_lowercase()),
                    json!({"tool": t_loc, "model": m.key, "query": qst.key, "positions": qin.positions_sha}),
                );
                plan.stages.push(Planned {
                    stage: st.clone(),
                    action: Action::Localize {
                        model: m.path("run"),
                        query: qst.path("descriptors.npy"),
                        positions: qin.positions.clone(),
                    },
                    phase: 3,
                    cost: 5.0,
                });
                methods.push(MethodRef {
                    label: label.to_string(),
                    dir: st.dir.clone(),
                    description: format!(
                        "trained on {r} ({inputs_kind}), softmax scores, TW {}",
                        s.tw
                    ),
                });
            }
            let desc = |st: &Stage| st.path("descriptors.npy");
            let classical: Vec<ClassicalGp> = vec![
                ("Pairwise", "pairwise", vec!["--metric".into(), "cosine".into()], desc(rst), desc(qst), "cosine similarity of single descriptors".into()),
                ("SeqSLAM-cosine", "seqslam", vec!["--difference".into(), "cosine".into(), "--ds".into(), s.tw.to_string()], desc(rst), desc(qst), format!("OpenSeqSLAM on cosine distances of the descriptors, ds {}", s.tw)),
                ("SeqSLAM-SAD-pixels", "seqslam", vec!["--resize".into(), "64x32".into(), "--ds".into(), s.tw.to_string()], rin.image_dir.clone(), qin.image_dir.clone(), format!("OpenSeqSLAM on its own pixel front-end (grey 64×32, 8×8 patch normalisation, SAD), ds {}", s.tw)),
                ("DD", "delta", vec!["--l".into(), "16".into()], desc(rst), desc(qst), "Delta Descriptors, L 16 (its paper's default)".into()),
                ("HMM", "hmm", vec!["--difference".into(), "cosine".into(), "--length".into(), s.tw.to_string()], desc(rst), desc(qst), format!("HMM/Viterbi on cosine distances, length {}", s.tw)),
                ("ABLE", "able", vec!["--length".into(), s.tw.to_string()], desc(rst), desc(qst), format!("ABLE, Hamming of mean-binarised concatenations, length {}", s.tw)),
                ("OPR", "opr", vec![], desc(rst), desc(qst), "OPR lazy graph search, defaults".into()),
            ];
            for (label, method, args, rp, qp, d) in classical {
                let upstream = if method == "seqslam" && label.contains("pixels") {
                    json!([rin.images_sha, qin.images_sha])
                } else {
                    json!([rst.key, qst.key])
                };
                let st = ws.stage(
                    &format!("match-{id}-{}", label.to_lowercase()),
                    json!({"tool": t_match, "method": method, "args": args, "inputs": upstream}),
                );
                plan.stages.push(Planned {
                    stage: st.clone(),
                    action: Action::Match {
                        method: method.into(),
                        args,
                        reference: rp,
                        query: qp,
                    },
                    phase: 2,
                    cost: 2.0,
                });
                methods.push(MethodRef {
                    label: label.into(),
                    dir: st.dir.clone(),
                    description: d,
                });
            }
            let args = vec![
                "--tolerance".into(),
                s.tolerance.to_string(),
                "--dataset".into(),
                gp.into(),
                "--reference".into(),
                r.into(),
                "--query".into(),
                q.into(),
                "--tw".into(),
                s.tw.to_string(),
                "--weights".into(),
                w.line(),
                "--reference-images".into(),
                rin.image_dir.display().to_string(),
                "--query-images".into(),
                qin.image_dir.display().to_string(),
            ];
            let keys: Vec<&str> = methods
                .iter()
                .map(|m| m.dir.file_name().and_then(|n| n.to_str()).unwrap_or(""))
                .collect();
            let eval = ws.stage(
                &format!("eval-{id}"),
                json!({"tool": t_eval, "methods": keys, "labels": methods.iter().map(|m| m.label.clone()).collect::<Vec<_>>(), "args": args}),
            );
            plan.stages.push(Planned {
                stage: eval.clone(),
                action: Action::Evaluate {
                    methods: methods
                        .iter()
                        .map(|m| (m.label.clone(), m.dir.clone()))
                        .collect(),
                    args: args.clone(),
                },
                phase: 4,
                cost: 1.0,
            });
            if !s.tw_sweep.is_empty() && id == "gp-dl-nr" {
                // The paper's AUC-against-TW figure: SPL and SPL on descriptors
                // alone, trained on day_left at each TW, localising night_right.
                for &tw in &s.tw_sweep {
                    for (label, inputs_kind) in
                        [("SPL", "both"), ("SPL-descriptors-only", "descriptors")]
                    {
                        let targs = vec![
                            "--inputs".to_string(),
                            inputs_kind.into(),
                            "--tw".into(),
                            tw.to_string(),
                            "--epochs".into(),
                            s.gp_epochs.to_string(),
                            "--seed".into(),
                            "0".into(),
                        ];
                        let tag = format!("{}-tw{tw}", label.to_lowercase());
                        let tst = ws.stage(
                            &format!("train-gp-{r}-{tag}"),
                            json!({"tool": t_train, "descriptors": rst.key, "positions": rin.positions_sha, "args": targs}),
                        );
                        plan.stages.push(Planned {
                            stage: tst.clone(),
                            action: Action::Train {
                                descriptors: desc(rst),
                                positions: rin.positions.clone(),
                                args: targs,
                            },
                            phase: 2,
                            cost: s.gp_epochs as f64 * tw as f64 / 10.0,
                        });
                        let lst = ws.stage(
                            &format!("localize-{id}-{tag}"),
                            json!({"tool": t_loc, "model": tst.key, "query": qst.key, "positions": qin.positions_sha}),
                        );
                        plan.stages.push(Planned {
                            stage: lst.clone(),
                            action: Action::Localize {
                                model: tst.path("run"),
                                query: desc(qst),
                                positions: qin.positions.clone(),
                            },
                            phase: 3,
                            cost: 1.0,
                        });
                        let mut eargs = crate::sweep::without_image_args(&args);
                        if let Some(i) = eargs.iter().position(|a| a == "--tw") {
                            eargs[i + 1] = tw.to_string();
                        }
                        let est = ws.stage(
                            &format!("eval-{id}-{tag}"),
                            json!({"tool": t_eval, "method": lst.key, "label": label, "args": eargs}),
                        );
                        plan.stages.push(Planned {
                            stage: est.clone(),
                            action: Action::Evaluate {
                                methods: vec![(label.to_string(), lst.dir.clone())],
                                args: eargs,
                            },
                            phase: 4,
                            cost: 0.5,
                        });
                        plan.tw_points.push((label.to_string(), tw, est));
                    }
                }
            }
            if s.sweeps && id == "gp-dl-nr" {
                let mut learned: Vec<crate::sweep::Learned> = MODELS
                    .iter()
                    .map(|(label, _, inputs_kind)| crate::sweep::Learned {
                        label: label.to_string(),
                        train: models[&(r, label.to_string())].clone(),
                        description: format!("trained on {r} ({inputs_kind}), TW {}", s.tw),
                    })
                    .collect();
                for (label, aug) in ROBUST_GP {
                    learned.push(crate::sweep::Learned {
                        label: label.to_string(),
                        train: models[&(r, label.to_string())].clone(),
                        description: format!(
                            "SPL trained on {r} with `{}` (robustness option), TW {}",
                            aug.join(" "),
                            s.tw
                        ),
                    });
                }
                let fixed = ["Pairwise", "SeqSLAM-cosine", "DD", "ABLE"];
                let classical_fixed = methods
                    .iter()
                    .filter(|m| fixed.contains(&m.label.as_str()))
                    .cloned()
                    .collect();
                let cs =
                    |label: &str, method: &str, args: &[&str], d: &str| crate::sweep::Classical {
                        label: label.into(),
                        method: method.into(),
                        args: args.iter().map(|a| a.to_string()).collect(),
                        reference: (desc(rst), rst.key.clone()),
                        description: format!("{d}, on the resampled query"),
                    };
                let ds = s.tw.to_string();
                let len = s.tw.to_string();
                let base = crate::sweep::Base {
                    id: id.into(),
                    title: title.into(),
                    query: (desc(qst), qst.key.clone()),
                    positions: (qin.positions.clone(), qin.positions_sha.clone()),
                    learned,
                    classical_fixed,
                    classical_speed: vec![
                        cs(
                            "Pairwise",
                            "pairwise",
                            &["--metric", "cosine"],
                            "cosine similarity of single descriptors",
                        ),
                        cs(
                            "SeqSLAM-cosine",
                            "seqslam",
                            &["--difference", "cosine", "--ds", &ds],
                            "OpenSeqSLAM on cosine distances",
                        ),
                        cs("DD", "delta", &["--l", "16"], "Delta Descriptors, L 16"),
                        cs("ABLE", "able", &["--length", &len], "ABLE"),
                    ],
                    eval_args: args.clone(),
                    kinds: crate::sweep::kinds(
                        "steps",
                        vec![0.0, 1.0, 2.0, 5.0, 10.0, 20.0],
                        crate::sweep::DRIFT_LEVELS.to_vec(),
                        crate::sweep::SPEED_LEVELS.to_vec(),
                    ),
                };
                let (st, sw) = crate::sweep::plan(ws, &sweep_tools, &base);
                plan.stages.extend(st);
                plan.sweeps.extend(sw);
            }
            plan.experiments.push(Experiment {
                id: id.into(),
                dataset: gp.into(),
                reference: r.into(),
                query: q.into(),
                title: title.into(),
                methods,
                eval,
                front_end: front.clone(),
                training: format!(
                    "{} epochs, full batch (all windows), Adam lr 1e-3, plateau on top-1, TW {}, positions standardised × 500, seed 0",
                    s.gp_epochs, s.tw
                ),
            });
        }
    }

    // ---------------------------------------------------------------- Nordland
    if s.nordland {
        let nl = "nordland_64x32";
        let root = spl_data::locate(spl_data::Dataset::Nordland64x32)
            .context("Nordland 64×32 is needed (`make data-nordland_64x32 data-nordland_gps`)")?;
        // GPS in local metres (one transverse-Mercator projection for both
        // seasons), so position noise and drift have units; spl-train
        // standardises them per axis on summer (SPEC §2).
        let (summer, winter) = (load(nl, "summer", &opts)?, load(nl, "winter", &opts)?);
        let all: Vec<&spl_data::Positions> = [&summer, &winter]
            .iter()
            .filter_map(|t| t.positions.as_ref())
            .collect();
        let proj = spl_data::LocalProjection::fit(&all)
            .context("Nordland positions are not GPS degrees")?;
        let su = inputs(ws, nl, "summer", summer, Some(&proj))?;
        let wi = inputs(ws, nl, "winter", winter, Some(&proj))?;
        plan.data.push(format!(
            "Nordland 64×32 summer/winter: {} (3,576 frames each, every 10th frame of the 1-fps extraction; GPS from nordland_gps, row-aligned and tail-padded, projected to local metres (transverse Mercator centred at {:.4}°N {:.4}°E), standardised per axis on summer by spl-train)",
            root.display(),
            proj.lat0,
            proj.lon0
        ));
        plan.data.push(gps_disagreement(&su.xy, &wi.xy));
        let px = ws.stage(
            "pixels-nordland",
            json!({"version": crate::pixels::VERSION, "summer": su.images_sha, "winter": wi.images_sha}),
        );
        plan.stages.push(Planned {
            stage: px.clone(),
            action: Action::Pixels {
                reference: su.images.clone(),
                query: wi.images.clone(),
            },
            phase: 1,
            cost: 5.0,
        });
        let mut methods = Vec::new();
        let mut spl_model = None;
        let mut nl_learned = Vec::new();
        for (label, arch, inputs_kind) in [MODELS[0], MODELS[1], MODELS[3]] {
            let mut args = vec![
                "--arch".into(),
                arch.into(),
                "--inputs".into(),
                inputs_kind.into(),
                "--tw".into(),
                s.tw.to_string(),
                "--epochs".into(),
                s.nordland_epochs.to_string(),
                "--seed".into(),
                "0".into(),
            ];
            if let Some(b) = s.nordland_batch {
                args.extend(["--batch-size".into(), b.to_string()]);
            }
            let st = ws.stage(
                &format!("train-nordland-summer-{}", label.to_lowercase()),
                json!({"tool": t_train, "descriptors": px.key, "positions": su.positions_sha, "args": args}),
            );
            let cost = match inputs_kind {
                "positions" => 3.0,
                _ if arch == "deepseqslam" => 10.0,
                _ => 18.0,
            } * s.nordland_epochs as f64;
            plan.stages.push(Planned {
                stage: st.clone(),
                action: Action::Train {
                    descriptors: px.path("summer.npy"),
                    positions: su.positions.clone(),
                    args,
                },
                phase: 2,
                cost,
            });
            let lst = ws.stage(
                &format!("localize-nordland-summer-winter-{}", label.to_lowercase()),
                json!({"tool": t_loc, "model": st.key, "query": px.key, "positions": wi.positions_sha}),
            );
            plan.stages.push(Planned {
                stage: lst.clone(),
                action: Action::Localize {
                    model: st.path("run"),
                    query: px.path("winter.npy"),
                    positions: wi.positions.clone(),
                },
                phase: 3,
                cost: 20.0,
            });
            if label == "SPL" {
                spl_model = Some(st.clone());
            }
            let description = format!(
                "trained on summer pixel descriptors ({inputs_kind}), winter GPS as query positions, TW {}",
                s.tw
            );
            nl_learned.push(crate::sweep::Learned {
                label: label.into(),
                train: st.clone(),
                description: description.clone(),
            });
            methods.push(MethodRef {
                label: label.into(),
                dir: lst.dir.clone(),
                description,
            });
        }
        let classical: Vec<ClassicalNl> = vec![
            ("Pairwise", "pairwise", vec!["--metric".into(), "cosine".into()], px.path("summer.npy"), px.path("winter.npy"), false, "cosine similarity of pixel descriptors".into()),
            ("SeqSLAM-SAD-pixels", "seqslam", vec!["--ds".into(), s.tw.to_string()], su.image_dir.clone(), wi.image_dir.clone(), true, format!("OpenSeqSLAM on its pixel front-end (64×32 grey, 8×8 patch normalisation, SAD), ds {}", s.tw)),
            ("DD", "delta", vec!["--l".into(), "16".into()], px.path("summer.npy"), px.path("winter.npy"), false, "Delta Descriptors on pixel descriptors, L 16".into()),
            ("HMM-SAD-pixels", "hmm", vec!["--length".into(), s.tw.to_string()], su.image_dir.clone(), wi.image_dir.clone(), true, format!("HMM/Viterbi on the SAD pixel difference matrix, length {}", s.tw)),
        ];
        for (label, method, args, rp, qp, on_images, d) in classical {
            let upstream = if on_images {
                json!([su.images_sha, wi.images_sha])
            } else {
                json!([px.key])
            };
            let st = ws.stage(
                &format!("match-nordland-summer-winter-{}", label.to_lowercase()),
                json!({"tool": t_match, "method": method, "args": args, "inputs": upstream}),
            );
            plan.stages.push(Planned {
                stage: st.clone(),
                action: Action::Match {
                    method: method.into(),
                    args,
                    reference: rp,
                    query: qp,
                },
                phase: 2,
                cost: 30.0,
            });
            methods.push(MethodRef {
                label: label.into(),
                dir: st.dir.clone(),
                description: d,
            });
        }
        let weights_line = "no CNN: pixel descriptors (64×32 grey, 8×8 patch-normalised, centred, L2-normalised); SeqSLAM/HMM on OpenSeqSLAM's SAD pixel front-end".to_string();
        let args = vec![
            "--tolerance".into(),
            s.tolerance.to_string(),
            "--dataset".into(),
            "nordland".into(),
            "--reference".into(),
            "summer".into(),
            "--query".into(),
            "winter".into(),
            "--tw".into(),
            s.tw.to_string(),
            "--weights".into(),
            weights_line.clone(),
            "--reference-images".into(),
            su.image_dir.display().to_string(),
            "--query-images".into(),
            wi.image_dir.display().to_string(),
        ];
        let keys: Vec<&str> = methods
            .iter()
            .map(|m| m.dir.file_name().and_then(|n| n.to_str()).unwrap_or(""))
            .collect();
        let eval = ws.stage(
            "eval-nordland-summer-winter",
            json!({"tool": t_eval, "methods": keys, "labels": methods.iter().map(|m| m.label.clone()).collect::<Vec<_>>(), "args": args}),
        );
        plan.stages.push(Planned {
            stage: eval.clone(),
            action: Action::Evaluate {
                methods: methods
                    .iter()
                    .map(|m| (m.label.clone(), m.dir.clone()))
                    .collect(),
                args: args.clone(),
            },
            phase: 4,
            cost: 2.0,
        });
        if s.sweeps {
            let fixed = ["Pairwise", "SeqSLAM-SAD-pixels", "DD"];
            let classical_fixed = methods
                .iter()
                .filter(|m| fixed.contains(&m.label.as_str()))
                .cloned()
                .collect();
            let reference = (px.path("summer.npy"), px.key.clone());
            let cs =
                |label: &str, method: &str, args: Vec<String>, d: &str| crate::sweep::Classical {
                    label: label.into(),
                    method: method.into(),
                    args,
                    reference: reference.clone(),
                    description: format!("{d}, on the resampled query"),
                };
            let base = crate::sweep::Base {
                id: "nordland-summer-winter".into(),
                title: "Nordland 0.1 fps summer→winter".into(),
                query: (px.path("winter.npy"), px.key.clone()),
                positions: (wi.positions.clone(), wi.positions_sha.clone()),
                learned: nl_learned
                    .into_iter()
                    .filter(|m| m.label != "BL-DeepSeqSLAM")
                    .collect(),
                classical_fixed,
                classical_speed: vec![
                    cs("Pairwise", "pairwise", vec!["--metric".into(), "cosine".into()], "cosine similarity of pixel descriptors"),
                    cs("SeqSLAM-SAD-pixels", "seqslam", vec!["--difference".into(), "sad".into(), "--ds".into(), s.tw.to_string()], "OpenSeqSLAM, SAD on the pixel descriptors (the resampled query has no image folder)"),
                    cs("DD", "delta", vec!["--l".into(), "16".into()], "Delta Descriptors, L 16"),
                ],
                eval_args: args.clone(),
                // Fewer levels and models than on Gardens Point: each Nordland
                // localisation scores 3,576 × 3,567 places.
                kinds: crate::sweep::kinds(
                    "native",
                    vec![0.0, 200.0, 1000.0],
                    vec![0.0, 0.5, 2.0],
                    vec![0.5, 1.0, 2.0],
                ),
            };
            let (st, sw) = crate::sweep::plan(ws, &sweep_tools, &base);
            plan.stages.extend(st);
            plan.sweeps.extend(sw);
        }
        plan.experiments.push(Experiment {
            id: "nordland-summer-winter".into(),
            dataset: "nordland".into(),
            reference: "summer".into(),
            query: "winter".into(),
            title: "Nordland 0.1 fps summer→winter (64×32 mirror, 3,576 frames)".into(),
            methods,
            eval,
            front_end: weights_line,
            training: format!(
                "{} epochs, {}, Adam lr 1e-3, plateau on top-1, TW {}, GPS standardised × 500, seed 0",
                s.nordland_epochs,
                match s.nordland_batch {
                    Some(b) => format!("mini-batches of {b} windows"),
                    None => "full batch".into(),
                },
                s.tw
            ),
        });
        if s.timing {
            if let Some(m) = spl_model {
                let st = ws.stage(
                    "timing-nordland-3576",
                    json!({"tools": [t_loc, t_match], "model": m.key, "pixels": px.key,
                           "images": [su.images_sha, wi.images_sha], "device": s.device}),
                );
                plan.stages.push(Planned {
                    stage: st.clone(),
                    action: Action::Timing {
                        model: m.path("run"),
                        query_descriptors: px.path("winter.npy"),
                        query_positions: wi.positions.clone(),
                        reference_descriptors: px.path("summer.npy"),
                        reference_images: su.image_dir.clone(),
                        query_images: wi.image_dir.clone(),
                    },
                    phase: 5,
                    cost: 0.0,
                });
                plan.timing.push(st);
            }
        }
    }
    if s.timing && s.full {
        let st = ws.stage(
            "timing-synthetic-35768",
            json!({"tools": [t_train, t_loc, t_match], "frames": 35768, "dim": 4096, "device": s.device, "version": 1}),
        );
        plan.stages.push(Planned {
            stage: st.clone(),
            action: Action::TimingSynthetic {
                frames: 35768,
                dim: 4096,
            },
            phase: 5,
            cost: 0.0,
        });
        plan.timing.push(st);
    }
    let _ = threads;
    skipped(&mut plan, s);
    plan.stages.sort_by(|a, b| {
        a.phase.cmp(&b.phase).then(
            b.cost
                .partial_cmp(&a.cost)
                .unwrap_or(std::cmp::Ordering::Equal),
        )
    });
    Ok(plan)
}

/// The paper's experiments this run does not do, each with why and how.
fn skipped(plan: &mut Plan, s: &Settings) {
    use spl_data::Dataset;
    let missing = |ds: Dataset| -> Option<String> {
        match spl_data::locate(ds) {
            Ok(p) => {
                if ds == Dataset::Nordland && !p.join("fall").is_dir() {
                    Some(format!("{} has no fall/ folder", p.display()))
                } else {
                    None
                }
            }
            Err(e) => Some(e.to_string()),
        }
    };
    let not_run = "present, but this version of `spl reproduce` does not run it yet (run the stages by hand: spl-extract → spl-train → spl-localize / spl-match → spl-eval, as the report's stage list shows)";
    for (what, ds, how) in [
        (
            "Table III Nordland summer→fall (full frames, NetVLAD front-end)",
            Dataset::Nordland,
            "get the full Nordland frames with `make data DATASET=nordland` (see data/README.md); the mirror has only 64×32 summer/winter",
        ),
        (
            "Table III Oxford RobotCar overcast→sunlight and overcast→night",
            Dataset::OxfordRobotCar,
            "get the three runs with `make data DATASET=oxford_robotcar` (see data/README.md; the RobotCar site needs a registered account)",
        ),
        (
            "St Lucia table (8 query traversals, 20 m)",
            Dataset::StLucia,
            "get St Lucia Multiple Times of Day with `make data DATASET=st_lucia` (see data/README.md)",
        ),
    ] {
        let why = match missing(ds) {
            Some(e) => format!("data missing: {e}; {how}"),
            None => not_run.to_string(),
        };
        plan.skipped.push(Skipped {
            what: what.into(),
            why,
        });
    }
    if s.nordland {
        plan.skipped.push(Skipped {
            what: "Table III/V Nordland summer→winter with the paper's NetVLAD front-end".into(),
            why: "the mirror's Nordland frames are 64×32 grey, too small for VGG16-NetVLAD at 224×224; this run uses pixel descriptors instead (said in every Nordland number). Full frames: `make data DATASET=nordland`".into(),
        });
    }
    if !plan.weights.paper && s.gardens_point {
        plan.skipped.push(Skipped {
            what: "Every Gardens Point number with the paper's weights (NetVLAD + WPCA 4096 trained on Pittsburgh 30k)".into(),
            why: "not available offline; this run uses the offline default weights. To use them: download Patch-NetVLAD's `pitts_WPCA4096.pth.tar` (Hugging Face TobiasRobotics/Patch-NetVLAD, 1.13 GB), convert with `scripts/convert_torch_checkpoint.py pitts_WPCA4096.pth.tar models/built/patchnetvlad-pitts30k-wpca4096 --id patchnetvlad-pitts30k-wpca4096 --paper-weights`, then `spl reproduce --weights models/built/patchnetvlad-pitts30k-wpca4096.json`".into(),
        });
    }
    plan.skipped.push(Skipped {
        what: "Table IV methods ISM, VPR (hashing relocalisation) and MCN".into(),
        why: "not implemented in spl-baselines (its other Table IV methods — pairwise, ABLE, OPR, HMM, SeqSLAM, DD — are run)".into(),
    });
    if s.tw_sweep.is_empty() {
        plan.skipped.push(Skipped {
            what: "Figure: AUC against TW (1…18)".into(),
            why: "not run by default (two SPL trainings per TW); run `spl reproduce --tw-sweep 1,2,4,6,8,10,12,14,16,18` (Gardens Point D-L→N-R, SPL and SPL-descriptors-only)".into(),
        });
    }
    if s.timing && !s.full {
        plan.skipped.push(Skipped {
            what: "Table VI on a 35,768-frame route".into(),
            why: "not run by default (about 9 more minutes on a quiet 2-core machine, 2 × 586 MB of synthetic descriptors and 5 GB score matrices, deleted after timing); run `spl reproduce --full`".into(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::gps_disagreement;
    use ndarray::Array2;

    /// A straight track, 100 m per frame.
    fn track(n: usize, shift: f64) -> Array2<f64> {
        Array2::from_shape_fn((n, 2), |(i, c)| {
            if c == 0 {
                (i as f64 + shift) * 100.0
            } else {
                0.0
            }
        })
    }

    #[test]
    fn gps_disagreement_measures_distance_and_lag_in_frames() {
        let r = track(200, 0.0);
        let same = gps_disagreement(&r, &r);
        assert!(
            same.contains("median 0.0 km")
                && same.contains("100 % of frames within 200 m")
                && same.contains("median 0 frames away"),
            "{same}"
        );
        // The query's GPS lags 30 frames (3 km) behind its place.
        let lagged = gps_disagreement(&r, &track(200, -30.0));
        assert!(
            lagged.contains("median 3.0 km")
                && lagged.contains("0 % of frames within 200 m")
                && lagged.contains("median 30 frames away"),
            "{lagged}"
        );
    }
}
