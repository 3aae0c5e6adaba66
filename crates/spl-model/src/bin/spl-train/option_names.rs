//! `spl-train`'s names for the fields of a resume fingerprint: a refused
//! `--resume` names each differing setting by the option that sets it
//! (the library names them by their dotted paths).

use spl_model::train::FieldDifference;
use spl_model::Error;

/// [`Error::OtherSettings`] with each differing field named by its
/// `spl-train` option; any other error as it is.
pub fn name_options(e: Error) -> Error {
    match e {
        Error::OtherSettings { path, differences } => Error::OtherSettings {
            path,
            differences: differences.into_iter().map(named).collect(),
        },
        e => e,
    }
}

/// `d` with its field named by its option.
fn named(d: FieldDifference) -> FieldDifference {
    FieldDifference {
        field: fingerprint_label(&d.field),
        ..d
    }
}

/// The `spl-train` option behind a fingerprint path (the path itself where
/// no option sets it).
fn fingerprint_label(path: &str) -> String {
    let flag = match path {
        "config.arch" => "--arch",
        "config.inputs" => "--inputs",
        "config.hidden" => "--hidden",
        "config.descriptor_dim" => "descriptor dimension of --reference",
        "config.n_places" => "places (--reference frames − TW + 1)",
        "preprocess.l2_normalize" => "L2 normalisation (--no-l2-normalize)",
        "preprocess.positions" | "preprocess.positions.kind" => "--position-mode",
        "preprocess.positions.weight" => "--position-weight",
        "preprocess.positions.mean" => "mean of the --positions (standardisation)",
        "preprocess.positions.std" => "std of the --positions (standardisation)",
        "params.tw" => "--tw",
        "params.adam.lr" => "--lr",
        "params.adam.weight_decay" => "--weight-decay",
        "params.plateau.factor" => "--lr-factor",
        "params.plateau.patience" => "--lr-patience",
        "params.plateau.min_lr" => "--min-lr",
        "params.plateau.maximize" => "--monitor (true: top1, false: loss)",
        "params.batch_size" => "--batch-size",
        "params.batch_block" => "--batch-block",
        "params.seed" => "--seed",
        "params.engine" => "--engine",
        "params.stop_at_top1" => "--stop-at-top1",
        "params.augment" => "augmentation (--augment-*)",
        "params.augment.speed" => "--augment-speed",
        "params.augment.noise" => "--augment-noise",
        "params.augment.drift" => "--augment-drift",
        "params.augment.unit" => "--augment-unit",
        "inputs.reference" => "--reference",
        "inputs.reference_sha256" => "sha256 of the --reference file",
        "inputs.positions" => "--positions",
        "inputs.positions_sha256" => "sha256 of the --positions file",
        "reference_row_frames" => "reference frame indices (the --reference sidecar)",
        _ => return path.to_string(),
    };
    flag.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use spl_model::train::fingerprint_differences;

    #[test]
    fn fingerprint_differences_name_each_field_with_both_values() {
        let named_lines = |old: &serde_json::Value, new: &serde_json::Value| {
            fingerprint_differences(old, new)
                .into_iter()
                .map(|d| named(d).to_string())
                .collect::<Vec<String>>()
        };
        let old = json!({
            "params": {"adam": {"lr": 0.001, "eps": 1e-8}, "seed": 0, "batch_size": null},
            "inputs": {"reference": "a.npy"},
            "config": {"hidden": 512}
        });
        let new = json!({
            "params": {"adam": {"lr": 0.01, "eps": 1e-8}, "seed": 0, "batch_size": 64,
                       "augment": {"noise": 1.0}},
            "inputs": {"reference": "b.npy"},
            "config": {"hidden": 512}
        });
        assert_eq!(
            named_lines(&old, &new),
            [
                "--reference differs: a.npy in the checkpoint, b.npy now",
                "--lr differs: 0.001 in the checkpoint, 0.01 now",
                "augmentation (--augment-*) differs: none in the checkpoint, {\"noise\":1.0} now",
                "--batch-size differs: none in the checkpoint, 64 now",
            ]
        );
        assert!(named_lines(&old, &old.clone())
            .first()
            .is_some_and(|l| l.starts_with("fingerprint differs")));
    }
}
