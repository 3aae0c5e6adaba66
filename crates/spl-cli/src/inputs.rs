//! A traversal's inputs as the tools read them: its images in frame order,
//! a folder holding exactly those images, descriptors given in a file (a
//! route of `spl run`), and its positions file.

use crate::stage::{Output, StageCache};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// A loaded traversal's inputs on disk.
pub(crate) struct TraversalInputs {
    /// Image files in frame order (none for a route side given as
    /// descriptors alone).
    pub images: Vec<PathBuf>,
    /// A folder holding exactly these images in frame order (for the tools
    /// that read an image folder): their own folder when it holds nothing
    /// else, else a folder of links under the cache's `inputs/`; `None`
    /// without images.
    pub image_dir: Option<PathBuf>,
    /// The images' digest (empty without images).
    pub images_sha: String,
    /// The traversal's frames: its images, or its given descriptors' rows.
    pub frames: usize,
    /// Descriptors given in a file (`spl run --reference-descriptors`).
    pub given: Option<GivenDescriptors>,
    /// The positions file the tools read; `None` for a route without positions.
    pub positions: Option<PositionsFile>,
    /// The positions written, `[frames × 2]` (`[0 × 2]` without positions).
    pub xy: ndarray::Array2<f64>,
}

/// A positions file the tools read (`x,y` rows, no header) and its sha256.
#[derive(Clone, Debug)]
pub(crate) struct PositionsFile {
    pub path: PathBuf,
    pub sha: String,
}

impl PositionsFile {
    /// The file as a stage input (named in keys by its sha256).
    pub fn input(&self) -> Output {
        Output::outside(self.path.clone(), &self.sha)
    }
}

/// A `[frames × D]` `.npy` file of descriptors given to `spl run`, checked.
#[derive(Clone, Debug)]
pub(crate) struct GivenDescriptors {
    pub path: PathBuf,
    pub sha: String,
    pub rows: usize,
    pub dim: usize,
    /// The file's dtype as numpy names it (`float32`, `float64`).
    pub dtype: &'static str,
}

impl GivenDescriptors {
    /// The file as a stage input (named in keys by its sha256). The tools
    /// read float64 as float32, as they read every descriptor file.
    pub fn input(&self) -> Output {
        Output::outside(self.path.clone(), &self.sha)
    }

    /// `FILE (sha256 0123456789ab…, 4096-d float32)`, for the report.
    pub fn line(&self) -> String {
        format!(
            "{} (sha256 {}…, {}-d {})",
            self.path.display(),
            &self.sha[..12],
            self.dim,
            self.dtype
        )
    }
}

/// Reads the descriptors `flag` names and checks them: a float `.npy` of
/// two dimensions whose every row is finite and not all zeros (a zero row
/// has no direction, so cosine distances of it are undefined).
pub(crate) fn read_given(cache: &StageCache, flag: &str, path: &Path) -> Result<GivenDescriptors> {
    let name = || format!("{flag} {}", path.display());
    let bytes = std::fs::read(path).with_context(name)?;
    let header = spl_core::npy::raw_header(path, &bytes).with_context(name)?;
    let dtype = match header.descr.trim_start_matches(['<', '=']) {
        "f4" => "float32",
        "f8" => "float64",
        other => bail!(
            "{}: dtype {other}; descriptors are float32 or float64 [frames × D]",
            name()
        ),
    };
    let a = spl_core::npy::parse_f64(path, &bytes).with_context(name)?;
    if a.ndim() != 2 {
        bail!(
            "{}: shape {:?}; descriptors are one row per frame, [frames × D]",
            name(),
            a.shape()
        );
    }
    let (rows, dim) = (a.shape()[0], a.shape()[1]);
    if dim == 0 {
        bail!("{}: rows of 0 values", name());
    }
    for (i, row) in a.outer_iter().enumerate() {
        if let Some((k, v)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            bail!(
                "{}: row {i} (frame {i}) is not finite: {v} at column {k}",
                name()
            );
        }
        if row.iter().all(|v| *v == 0.0) {
            bail!(
                "{}: row {i} (frame {i}) is all zeros; a descriptor needs a direction (cosine distances of a zero row are undefined)",
                name()
            );
        }
    }
    Ok(GivenDescriptors {
        sha: cache.file_sha(path).with_context(name)?,
        path: path.to_path_buf(),
        rows,
        dim,
        dtype,
    })
}

impl TraversalInputs {
    /// The image folder, or an error saying that `what` needs one.
    pub fn image_folder(&self, what: &str) -> Result<&PathBuf> {
        self.image_dir
            .as_ref()
            .with_context(|| format!("{what} needs images, and this traversal has none"))
    }

    /// The positions as a stage input, when the traversal has them.
    pub fn positions_input(&self) -> Option<Output> {
        self.positions.as_ref().map(PositionsFile::input)
    }

    /// The image folder as a stage input (named in keys by the images'
    /// digest), when the traversal has images.
    pub fn images_input(&self) -> Option<Output> {
        let dir = self.image_dir.as_ref()?;
        Some(Output::outside(dir.clone(), &self.images_sha))
    }

    /// The positions file, or an error saying that `what` needs one.
    pub fn positions_file(&self, what: &str) -> Result<&PositionsFile> {
        self.positions
            .as_ref()
            .with_context(|| format!("{what} needs positions, and this traversal has none"))
    }
}

/// Loads `dataset/traversal`.
pub(crate) fn load(
    dataset: &str,
    traversal: &str,
    opts: &spl_data::LoadOptions,
) -> Result<spl_data::Traversal> {
    spl_data::load(dataset, traversal, opts)
        .with_context(|| format!("loading {dataset}/{traversal}"))
}

/// A folder holding exactly `images`, in order: their own folder when it
/// holds no other image (Gardens Point, the Nordland mirror), else
/// `inputs/<dataset>-<traversal>-frames-<sha>/` with one link per frame
/// (`000000.<ext>`, …), made once (a `.complete` marker says it is whole).
/// A 1-fps Nordland folder read at 0.1 fps, an Oxford query synchronised to
/// the reference and the first 4,000 St Lucia frames need the links.
fn image_folder(
    cache: &StageCache,
    name: &str,
    images: &[PathBuf],
    images_sha: &str,
) -> Result<PathBuf> {
    let own = images
        .first()
        .and_then(|p| p.parent())
        .context("empty traversal")?
        .to_path_buf();
    let names = |ps: &[PathBuf]| -> Vec<String> {
        ps.iter().map(|p| spl_data::frames::file_name(p)).collect()
    };
    let same = images.iter().all(|p| p.parent() == Some(own.as_path()))
        && spl_core::images::list_images(&own).is_ok_and(|l| names(&l) == names(images));
    if same {
        return Ok(own);
    }
    let dir = cache
        .root
        .join("inputs")
        .join(format!("{name}-frames-{}", &images_sha[..12]));
    let marker = dir.join(".complete");
    if marker.is_file() {
        return Ok(dir);
    }
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    for (i, p) in images.iter().enumerate() {
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("png");
        let target =
            std::path::absolute(p).with_context(|| format!("making {} absolute", p.display()))?;
        let link = dir.join(format!("{i:06}.{ext}"));
        std::os::unix::fs::symlink(&target, &link)
            .with_context(|| format!("linking {} to {}", link.display(), target.display()))?;
    }
    spl_core::write_atomic(&marker, |w| {
        w.write_all(format!("{}\n", images.len()).as_bytes())
    })?;
    Ok(dir)
}

/// Writes a loaded traversal's positions for the tools; with a projection,
/// GPS degrees become local metres (`-positions-m.csv`). A traversal
/// without positions (a route given to `spl run` without them) has none.
pub(crate) fn prepare(
    cache: &StageCache,
    dataset: &str,
    traversal: &str,
    t: spl_data::Traversal,
    projection: Option<&spl_data::LocalProjection>,
) -> Result<TraversalInputs> {
    let frames = Frames {
        images: t.images,
        given: None,
        positions: t.positions,
    };
    prepare_frames(cache, (dataset, traversal), frames, projection)
}

/// A traversal's frames before [`prepare_frames`]: its images (possibly
/// none), its given descriptors and its positions, already checked to have
/// one entry per frame.
pub(crate) struct Frames {
    pub images: Vec<PathBuf>,
    pub given: Option<GivenDescriptors>,
    pub positions: Option<spl_data::Positions>,
}

/// [`prepare`] of frames that may have no images (descriptors given).
pub(crate) fn prepare_frames(
    cache: &StageCache,
    (dataset, traversal): (&str, &str),
    f: Frames,
    projection: Option<&spl_data::LocalProjection>,
) -> Result<TraversalInputs> {
    let (positions, xy) = match &f.positions {
        Some(pos) => {
            let file = write_positions(cache, dataset, traversal, pos, projection)?;
            (Some(file.0), file.1)
        }
        None => (None, ndarray::Array2::zeros((0, 2))),
    };
    let (images_sha, image_dir) = if f.images.is_empty() {
        (String::new(), None)
    } else {
        let sha = cache.files_sha(&f.images)?;
        let name = format!("{dataset}-{traversal}");
        let dir = image_folder(cache, &name, &f.images, &sha)?;
        (sha, Some(dir))
    };
    Ok(TraversalInputs {
        images_sha,
        positions,
        image_dir,
        frames: f.given.as_ref().map_or(f.images.len(), |g| g.rows),
        given: f.given,
        images: f.images,
        xy,
    })
}

/// `inputs/<dataset>-<traversal>-positions[-m].csv` and what it holds.
fn write_positions(
    cache: &StageCache,
    dataset: &str,
    traversal: &str,
    pos: &spl_data::Positions,
    projection: Option<&spl_data::LocalProjection>,
) -> Result<(PositionsFile, ndarray::Array2<f64>)> {
    let (pos, suffix) = match projection {
        Some(p) => (
            pos.to_metres(p)
                .with_context(|| format!("{dataset}/{traversal}: positions to metres"))?,
            "-m",
        ),
        None => (pos.clone(), ""),
    };
    let path = cache
        .root
        .join("inputs")
        .join(format!("{dataset}-{traversal}-positions{suffix}.csv"));
    spl_core::positions::write(&path, pos.data.view())
        .with_context(|| format!("{dataset}/{traversal}: writing its positions for the tools"))?;
    let file = PositionsFile {
        sha: cache.file_sha(&path)?,
        path,
    };
    Ok((file, pos.data))
}

#[cfg(test)]
mod tests {
    use super::image_folder;
    use crate::stage::StageCache;
    use std::path::PathBuf;

    #[test]
    fn image_folder_is_the_own_folder_only_when_it_holds_exactly_the_frames() {
        let tmp = tempfile::tempdir().unwrap();
        let ws = StageCache::new(PathBuf::from("/nonexistent"), tmp.path().join("cache"));
        let src = tmp.path().join("frames");
        std::fs::create_dir_all(&src).unwrap();
        let files: Vec<PathBuf> = (1..=5).map(|i| src.join(format!("f{i}.png"))).collect();
        for f in &files {
            std::fs::write(f, f.display().to_string()).unwrap();
        }
        let sha = "0123456789abcdef0123";
        assert_eq!(image_folder(&ws, "d-t", &files, sha).unwrap(), src);
        // Every other frame, and one twice (a synchronised query): links.
        let picked = vec![
            files[4].clone(),
            files[0].clone(),
            files[2].clone(),
            files[2].clone(),
        ];
        let dir = image_folder(&ws, "d-t", &picked, sha).unwrap();
        assert!(
            dir.starts_with(tmp.path().join("cache/inputs")),
            "{}",
            dir.display()
        );
        let listed = spl_core::images::list_images(&dir).unwrap();
        let targets: Vec<String> = listed
            .iter()
            .map(|l| std::fs::read_to_string(l).unwrap())
            .collect();
        let want: Vec<String> = picked.iter().map(|p| p.display().to_string()).collect();
        assert_eq!(targets, want);
        // Made once: a second call keeps the folder as it is.
        let again = image_folder(&ws, "d-t", &picked, sha).unwrap();
        assert_eq!(again, dir);
        assert_eq!(spl_core::images::list_images(&again).unwrap().len(), 4);
    }
}
