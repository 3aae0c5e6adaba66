//! The options every method shares (inputs, outputs, threads, progress) and
//! the difference-matrix options of SeqSLAM and HMM.

use clap::Args;
use spl_baselines::run::{MatchInputs, MatrixKind};
use spl_baselines::{Difference, PixelParams};
use std::path::PathBuf;

/// Difference matrix options of SeqSLAM and HMM.
#[derive(Args, Debug)]
pub(crate) struct DiffArgs {
    /// How D is computed: sad (OpenSeqSLAM's, meant for patch-normalised pixels; the default),
    /// cosine or l2. On CNN descriptors cosine is usually the better choice; spl-match says so
    /// when the default meets a descriptor .npy.
    #[arg(long, value_enum)]
    pub(crate) difference: Option<Difference>,
    /// Skip local contrast enhancement.
    #[arg(long)]
    pub(crate) no_contrast: bool,
    /// Contrast-enhancement window R (even; R + 1 rows).
    #[arg(long, default_value_t = 10)]
    pub(crate) contrast_r: usize,
}

impl DiffArgs {
    /// `--difference`, or `sad` with a note (printed after the run) when the
    /// default meets descriptors (a `.npy` traversal) rather than images
    /// (issue 19).
    pub(crate) fn resolve(
        &self,
        method: &str,
        common: &Common,
        notes: &mut Vec<String>,
    ) -> Difference {
        if let Some(d) = self.difference {
            return d;
        }
        let npy = |p: &Option<PathBuf>| {
            p.as_ref()
                .is_some_and(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("npy")))
        };
        if npy(&common.reference) || npy(&common.query) {
            notes.push(format!(
                "spl-match {method}: note: --difference sad (the default, OpenSeqSLAM's for \
                 patch-normalised pixels) on descriptors; --difference cosine usually suits CNN \
                 descriptors better"
            ));
        }
        Difference::Sad
    }
}

/// The inputs, outputs and run options every method shares.
#[derive(Args, Debug)]
pub(crate) struct Common {
    /// Reference traversal: descriptor .npy [frames × dim] or image folder.
    #[arg(long, requires = "query", required_unless_present = "matrix")]
    pub(crate) reference: Option<PathBuf>,
    /// Query traversal: descriptor .npy [frames × dim] or image folder.
    #[arg(long, requires = "reference")]
    pub(crate) query: Option<PathBuf>,
    /// Precomputed [reference × query] matrix .npy instead of traversals.
    #[arg(long, conflicts_with_all = ["reference", "query"])]
    pub(crate) matrix: Option<PathBuf>,
    /// What --matrix holds.
    #[arg(long, value_enum, default_value_t = MatrixKind::Difference, requires = "matrix")]
    pub(crate) matrix_kind: MatrixKind,
    /// Resize images to WIDTHxHEIGHT before patch normalisation. Default: no resize, images
    /// at their own size, which is not OpenSeqSLAM's setting: it resizes to 64x32 (pass
    /// --resize 64x32), and native-size images can score far lower (about half the AUC on a
    /// 160x120 indoor route).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub(crate) resize: Option<(u32, u32)>,
    /// Side of the patch-normalisation patches.
    #[arg(long, default_value_t = 8)]
    pub(crate) patch: usize,
    /// Skip patch normalisation of images.
    #[arg(long)]
    pub(crate) no_patch_norm: bool,
    /// Output folder.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Overwrite existing outputs.
    #[arg(long)]
    pub(crate) force: bool,
    /// Worker threads (default: all cores; at most 256).
    #[arg(long, value_parser = spl_core::threads::parse)]
    pub(crate) threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub(crate) quiet: bool,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT, got {s:?}"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| format!("bad number {v:?} in {s:?}"))
    };
    Ok((p(w)?, p(h)?))
}

impl Common {
    /// The traversals, or the precomputed matrix.
    pub(crate) fn inputs(&self) -> anyhow::Result<MatchInputs> {
        Ok(match (&self.matrix, &self.reference, &self.query) {
            (Some(path), _, _) => MatchInputs::Matrix {
                path: path.clone(),
                kind: self.matrix_kind,
            },
            (None, Some(reference), Some(query)) => MatchInputs::Traversals {
                reference: reference.clone(),
                query: query.clone(),
            },
            _ => anyhow::bail!("give --reference and --query, or --matrix"),
        })
    }

    /// The pixel front-end's settings for image folders.
    pub(crate) fn pixel(&self) -> PixelParams {
        PixelParams::new()
            .resize(self.resize)
            .patch(self.patch)
            .patch_normalise(!self.no_patch_norm)
    }
}
