//! `spl-match`: its methods and their options.

/// A difference or similarity measure of `spl-match` (`--metric`, `--difference`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Distance {
    /// Cosine.
    Cosine,
    /// Sum of absolute differences.
    Sad,
}

impl Distance {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            Distance::Cosine => "cosine",
            Distance::Sad => "sad",
        }
    }
}

/// `spl-match METHOD` and its options (inputs and output are the stage's).
#[derive(Clone, Debug, PartialEq)]
pub enum MatchArgs {
    /// Single-image matching.
    Pairwise { metric: Distance },
    /// OpenSeqSLAM; `resize` makes it read image folders at that size.
    SeqSlam {
        difference: Option<Distance>,
        resize: Option<(u32, u32)>,
        ds: Option<usize>,
    },
    /// Delta Descriptors.
    Delta { l: usize },
    /// HMM / Viterbi.
    Hmm {
        difference: Option<Distance>,
        length: usize,
    },
    /// ABLE.
    Able { length: usize },
    /// OPR lazy graph search, its defaults.
    Opr,
    /// ISM shortest path through the data-association graph, its defaults.
    Ism,
    /// MCN (sLSBH codes into a minicolumn network), its defaults.
    Mcn,
    /// VPR (OPR's search, relocalising by hashing when lost), its defaults.
    Vpr,
    /// The fusion filter, its defaults (with the traversals' positions
    /// when the stage has them as inputs: [`Matcher::reads_positions`]).
    Fusion,
    /// The fusion filter on the positions alone (`--no-vision`), its
    /// defaults otherwise: the positions-only mode the fused filter is
    /// measured against (issue 33).
    FusionPositionsOnly,
}

/// A method of `spl-match` (its subcommand).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Matcher {
    Pairwise,
    SeqSlam,
    Delta,
    Hmm,
    Able,
    Opr,
    Ism,
    Mcn,
    Vpr,
    Fusion,
}

impl Matcher {
    /// The subcommand.
    pub fn as_arg(self) -> &'static str {
        match self {
            Matcher::Pairwise => "pairwise",
            Matcher::SeqSlam => "seqslam",
            Matcher::Delta => "delta",
            Matcher::Hmm => "hmm",
            Matcher::Able => "able",
            Matcher::Opr => "opr",
            Matcher::Ism => "ism",
            Matcher::Mcn => "mcn",
            Matcher::Vpr => "vpr",
            Matcher::Fusion => "fusion",
        }
    }

    /// Whether the subcommand takes the traversals' positions
    /// (`--reference-positions`, `--query-positions`): a stage of a method
    /// that reads positions gives them, and the planner refuses to give
    /// them to one that does not.
    pub fn reads_positions(self) -> bool {
        matches!(self, Matcher::Fusion)
    }
}

impl MatchArgs {
    /// The `spl-match` method.
    pub fn method(&self) -> Matcher {
        match self {
            MatchArgs::Pairwise { .. } => Matcher::Pairwise,
            MatchArgs::SeqSlam { .. } => Matcher::SeqSlam,
            MatchArgs::Delta { .. } => Matcher::Delta,
            MatchArgs::Hmm { .. } => Matcher::Hmm,
            MatchArgs::Able { .. } => Matcher::Able,
            MatchArgs::Opr => Matcher::Opr,
            MatchArgs::Ism => Matcher::Ism,
            MatchArgs::Mcn => Matcher::Mcn,
            MatchArgs::Vpr => Matcher::Vpr,
            MatchArgs::Fusion | MatchArgs::FusionPositionsOnly => Matcher::Fusion,
        }
    }

    /// Whether `spl-match` can run these options on traversals of
    /// `n_reference` and `n_query` frames: the matcher's own parameter check
    /// and the same checks of the traversals' lengths that it makes before
    /// matching (`check_lengths`, [`spl_baselines::MinFrames`], MCN's memory
    /// bound), so a plan learns before any work what a short route or an odd
    /// `--tw` leaves out. `Err` is the matcher's reason, naming its parameter.
    pub fn runs_on(&self, n_reference: usize, n_query: usize) -> Result<(), String> {
        use spl_baselines::{AbleParams, DeltaParams, HmmParams, McnParams, SeqSlamParams};
        let (nr, nq) = (n_reference, n_query);
        let verdict = match self {
            MatchArgs::SeqSlam { ds, .. } => {
                let p = ds.map_or_else(SeqSlamParams::default, |d| SeqSlamParams::default().ds(d));
                p.check().and_then(|m| m.check_lengths(nr, nq))
            }
            MatchArgs::Hmm { length, .. } => HmmParams::default()
                .length(*length)
                .check()
                .and_then(|m| m.check_lengths(nr, nq)),
            MatchArgs::Delta { l } => {
                let p = DeltaParams::default().l(*l);
                p.check().and_then(|_| p.min_frames().check(nr, nq))
            }
            MatchArgs::Able { length } => {
                let p = AbleParams::default().length(*length);
                p.check().and_then(|_| p.min_frames().check(nr, nq))
            }
            MatchArgs::Mcn => McnParams::default().check_memory(nr, nq),
            // One frame on each side is enough for the others.
            MatchArgs::Pairwise { .. }
            | MatchArgs::Opr
            | MatchArgs::Ism
            | MatchArgs::Vpr
            | MatchArgs::Fusion
            | MatchArgs::FusionPositionsOnly => Ok(()),
        };
        verdict.map_err(|e| e.to_string())
    }

    /// The subcommand's options.
    pub fn to_args(&self) -> Vec<String> {
        let opt = |name: &str, v: String| vec![name.to_string(), v];
        match self {
            MatchArgs::Pairwise { metric } => opt("--metric", metric.as_arg().into()),
            MatchArgs::SeqSlam {
                difference,
                resize,
                ds,
            } => {
                let mut a = Vec::new();
                if let Some(d) = difference {
                    a.extend(opt("--difference", d.as_arg().into()));
                }
                if let Some((w, h)) = resize {
                    a.extend(opt("--resize", format!("{w}x{h}")));
                }
                if let Some(ds) = ds {
                    a.extend(opt("--ds", ds.to_string()));
                }
                a
            }
            MatchArgs::Delta { l } => opt("--l", l.to_string()),
            MatchArgs::Hmm { difference, length } => {
                let mut a = Vec::new();
                if let Some(d) = difference {
                    a.extend(opt("--difference", d.as_arg().into()));
                }
                a.extend(opt("--length", length.to_string()));
                a
            }
            MatchArgs::Able { length } => opt("--length", length.to_string()),
            MatchArgs::Opr
            | MatchArgs::Ism
            | MatchArgs::Mcn
            | MatchArgs::Vpr
            | MatchArgs::Fusion => Vec::new(),
            MatchArgs::FusionPositionsOnly => vec!["--no-vision".into()],
        }
    }
}
