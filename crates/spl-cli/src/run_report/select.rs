//! Which experiment, method or timing goes where in the report, asked of
//! the plan's typed fields (the paper's tables of an experiment, its
//! dataset, front-end and ground truth; the kind of each method), one named
//! function each.

use crate::graph::MethodKind;
use crate::plan::{Experiment, PaperDataset, PaperTable};
use crate::sweep::Sweep;
use crate::timing::TimedMethod;
use crate::tools::{Arch, LearnedInputs};

/// Table III's columns (the plan says which experiments have one).
pub(super) fn in_table_iii(e: &Experiment) -> bool {
    e.tables.contains(&PaperTable::III)
}

/// Table IV's columns: Gardens Point, one front-end for every method.
pub(super) fn in_table_iv(e: &Experiment) -> bool {
    e.tables.contains(&PaperTable::IV)
}

/// An Oxford RobotCar experiment (its own note under Table III and in the
/// differences).
pub(super) fn is_oxford(e: &Experiment) -> bool {
    e.dataset == PaperDataset::OxfordRobotCar
}

/// A Nordland experiment on full frames (the CNN front-end; trained for
/// `--large-epochs`).
pub(super) fn is_nordland_full(e: &Experiment) -> bool {
    e.dataset == PaperDataset::Nordland && e.front_end.cnn
}

/// An experiment judged by position (St Lucia), which the frame-tolerance
/// tables leave out.
pub(super) fn by_position(e: &Experiment) -> bool {
    e.ground_truth.metres().is_some()
}

/// An experiment whose descriptors come from the CNN front-end (the
/// experiments the weights line speaks for).
pub(super) fn is_netvlad(e: &Experiment) -> bool {
    e.front_end.cnn
}

/// Table IV's column heading: the title without its dataset's name.
pub(super) fn table_iv_column(e: &Experiment) -> &str {
    e.title.trim_start_matches(e.dataset.name()).trim_start()
}

/// The kind of the method `label` of `e`, when it has one of that label.
fn kind(e: &Experiment, label: &str) -> Option<MethodKind> {
    e.method(label).map(|m| m.kind)
}

/// An ablation (a learned model on descriptors or positions alone): the
/// paper has no number for it.
pub(super) fn is_ablation(e: &Experiment, label: &str) -> bool {
    kind(e, label).is_some_and(MethodKind::is_ablation)
}

/// The positions-only ablation, which the main tables leave out (it stands
/// beside the paper's protocol, issue 7).
pub(super) fn is_positions_only(e: &Experiment, label: &str) -> bool {
    kind(e, label).is_some_and(MethodKind::is_positions_only)
}

/// SPL or one of its robustness-trained variants, not an ablation: the
/// methods of a sweep asked "does it still beat the classical methods".
pub(super) fn is_learned_spl(sw: &Sweep, label: &str) -> bool {
    sw.learned.iter().any(|(l, k)| l == label && k.is_spl())
}

/// The ablations table's columns, in order: heading and the method kind it
/// shows.
pub(super) const ABLATION_COLUMNS: [(&str, MethodKind); 5] = [
    ("SPL", learned(Arch::Spl, LearnedInputs::Both)),
    (
        "SPL-descriptors-only",
        learned(Arch::Spl, LearnedInputs::Descriptors),
    ),
    (
        "SPL-positions-only",
        learned(Arch::Spl, LearnedInputs::Positions),
    ),
    (
        "BL-DeepSeqSLAM",
        learned(Arch::DeepSeqSlam, LearnedInputs::Both),
    ),
    (
        "Pairwise",
        MethodKind::Classical(crate::tools::Matcher::Pairwise),
    ),
];

const fn learned(arch: Arch, inputs: LearnedInputs) -> MethodKind {
    MethodKind::Learned {
        arch,
        inputs,
        augmented: false,
    }
}

/// The label in `e` of the method of `kind` (an ablations column).
pub(super) fn label_of(e: &Experiment, kind: MethodKind) -> Option<&str> {
    e.methods
        .iter()
        .find(|m| m.kind == kind)
        .map(|m| m.label.as_str())
}

/// Table VI's paper column: the paper's deployment time of `method` on its
/// 3,577-frame Nordland set, or on its 35,768 frames when `frames` > 10,000.
pub(super) fn paper_deployment_time(method: TimedMethod, frames: usize) -> &'static str {
    use TimedMethod::{Dd, SeqSlam, Spl};
    match (method, frames > 10_000) {
        (Spl, false) => "5.7 s",
        (Spl, true) => "1 min",
        (SeqSlam, false) => "57 s",
        (SeqSlam, true) => "70 min",
        (Dd, false) => "33 s",
        (Dd, true) => "51 min",
        _ => "–",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_report::fixtures;

    #[test]
    fn kinds_decide_ablations_and_robust_spl_is_learned_spl() {
        let e = fixtures::experiment_with_methods();
        assert!(is_ablation(&e, "SPL-descriptors-only"));
        assert!(is_positions_only(&e, "SPL-positions-only"));
        assert!(!is_positions_only(&e, "SPL-descriptors-only"));
        assert!(!is_ablation(&e, "SPL"));
        assert!(!is_ablation(&e, "no such method"));
        assert_eq!(label_of(&e, ABLATION_COLUMNS[3].1), Some("BL-DeepSeqSLAM"));
        let sw = fixtures::sweep(&[
            (
                "SPL-noise-aug",
                MethodKind::Learned {
                    arch: Arch::Spl,
                    inputs: LearnedInputs::Both,
                    augmented: true,
                },
            ),
            (
                "SPL-descriptors-only",
                learned(Arch::Spl, LearnedInputs::Descriptors),
            ),
            (
                "BL-DeepSeqSLAM",
                learned(Arch::DeepSeqSlam, LearnedInputs::Both),
            ),
        ]);
        assert!(is_learned_spl(&sw, "SPL-noise-aug"));
        assert!(!is_learned_spl(&sw, "SPL-descriptors-only"));
        assert!(!is_learned_spl(&sw, "BL-DeepSeqSLAM"));
    }
}
