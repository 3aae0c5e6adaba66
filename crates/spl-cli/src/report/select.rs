//! Which experiment, method or timing row goes where in the report.
//!
//! Every check of an id, dataset key, front-end or method label against a
//! string lives here, one named function each, so that the report can later
//! ask the plan's typed fields instead in one place.

use crate::plan::Experiment;
use serde_json::Value;

/// Table III's columns: Gardens Point D-L→N-R and D-R→D-L (the paper's
/// Table III pairs), every Nordland and every Oxford RobotCar experiment.
pub(super) fn in_table_iii(e: &Experiment) -> bool {
    e.id == "gp-dl-nr" || e.id == "gp-dr-dl" || e.dataset == "nordland" || is_oxford(e)
}

/// Table IV's columns: every Gardens Point experiment.
pub(super) fn is_gardens_point(e: &Experiment) -> bool {
    e.dataset == "gardens_point"
}

/// An Oxford RobotCar experiment (its own note under Table III and in the
/// differences).
pub(super) fn is_oxford(e: &Experiment) -> bool {
    e.dataset == "oxford_robotcar"
}

/// A Nordland full-frame experiment (summer→fall, trained for
/// `--large-epochs`).
pub(super) fn is_nordland_full(e: &Experiment) -> bool {
    e.id.starts_with("nordland-full")
}

/// The experiment whose evaluation the deployment-latency figure pairs with
/// Table VI's Nordland 3,576-frame timings.
pub(super) fn is_latency_experiment(e: &Experiment) -> bool {
    e.id == "nordland-summer-winter"
}

/// An experiment judged by position (St Lucia), which the frame-tolerance
/// tables leave out.
pub(super) fn by_position(e: &Experiment) -> bool {
    e.metres.is_some()
}

/// An experiment whose descriptors come from the VGG16-NetVLAD front-end
/// (the experiments the weights line speaks for).
pub(super) fn is_netvlad(e: &Experiment) -> bool {
    e.front_end.starts_with("VGG16-NetVLAD")
}

/// The dataset's name in the report, from its key.
pub(super) fn dataset_name(key: &str) -> &str {
    match key {
        "gardens_point" => "Gardens Point",
        "nordland" => "Nordland",
        "oxford_robotcar" => "Oxford RobotCar",
        "st_lucia" => "St Lucia",
        other => other,
    }
}

/// Table IV's column heading: the title without its `Gardens Point ` prefix.
pub(super) fn table_iv_column(e: &Experiment) -> &str {
    e.title.trim_start_matches("Gardens Point ")
}

/// An ablation (`SPL-descriptors-only`, `SPL-positions-only`): the paper has
/// no number for it.
pub(super) fn is_ablation(label: &str) -> bool {
    label.contains("only")
}

/// The positions-only ablation, which the main tables leave out (it stands
/// beside the paper's protocol, issue 7).
pub(super) fn is_positions_only(label: &str) -> bool {
    label.contains("positions-only")
}

/// SPL or one of its robust variants (`SPL-noise-aug`, …), not an ablation:
/// the methods the sweeps ask "does it still beat the classical methods".
pub(super) fn is_learned_spl(label: &str) -> bool {
    label.starts_with("SPL") && !is_ablation(label)
}

/// The ablations table's columns, in order.
pub(super) const ABLATION_COLUMNS: [&str; 5] = [
    "SPL",
    "SPL-descriptors-only",
    "SPL-positions-only",
    "BL-DeepSeqSLAM",
    "Pairwise",
];

/// Table VI's paper column: the paper's deployment time of `method` on its
/// 3,577-frame Nordland set, or on its 35,768 frames when `frames` > 10,000.
pub(super) fn paper_deployment_time(method: &str, frames: u64) -> &'static str {
    match (method, frames > 10_000) {
        ("SPL", false) => "5.7 s",
        ("SPL", true) => "1 min",
        ("SeqSLAM", false) => "57 s",
        ("SeqSLAM", true) => "70 min",
        ("DD", false) => "33 s",
        ("DD", true) => "51 min",
        _ => "–",
    }
}

/// The evaluation's label of a Table VI timing row that belongs in the
/// latency figure: the 3,576-frame Nordland rows on the CPU of SPL, SeqSLAM
/// (the pixel front-end) and DD; `None` for any other row.
pub(super) fn latency_label(row: &Value) -> Option<&'static str> {
    if row["frames"].as_u64() != Some(3576) || row["device"] != "cpu" {
        return None;
    }
    match row["method"].as_str() {
        Some("SPL") => Some("SPL"),
        Some("SeqSLAM") => Some("SeqSLAM-SAD-pixels"),
        Some("DD") => Some("DD"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn latency_rows_are_the_nordland_cpu_rows_of_three_methods() {
        let row = |m: &str, frames: u64, device: &str| json!({ "method": m, "frames": frames, "device": device });
        assert_eq!(
            latency_label(&row("SeqSLAM", 3576, "cpu")),
            Some("SeqSLAM-SAD-pixels")
        );
        assert_eq!(latency_label(&row("SPL", 3576, "cuda")), None);
        assert_eq!(latency_label(&row("SPL", 35768, "cpu")), None);
        assert_eq!(latency_label(&row("HMM", 3576, "cpu")), None);
    }

    #[test]
    fn robust_spl_variants_are_learned_but_ablations_are_not() {
        assert!(is_learned_spl("SPL-noise-aug"));
        assert!(!is_learned_spl("SPL-descriptors-only"));
        assert!(!is_learned_spl("BL-DeepSeqSLAM"));
        assert!(is_positions_only("SPL-positions-only"));
        assert!(!is_positions_only("SPL-descriptors-only"));
    }
}
