//! A traversal's inputs as the tools read them: its images in frame order,
//! a folder holding exactly those images, and its positions file.

use crate::stage::{Output, StageCache};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// A loaded traversal's inputs on disk.
pub(crate) struct TraversalInputs {
    /// Image files in frame order.
    pub images: Vec<PathBuf>,
    /// A folder holding exactly these images in frame order (for the tools
    /// that read an image folder): their own folder when it holds nothing
    /// else, else a folder of links under the cache's `inputs/`.
    pub image_dir: PathBuf,
    pub images_sha: String,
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

impl TraversalInputs {
    /// The positions as a stage input, when the traversal has them.
    pub fn positions_input(&self) -> Option<Output> {
        self.positions.as_ref().map(PositionsFile::input)
    }

    /// The image folder as a stage input (named in keys by the images' digest).
    pub fn images_input(&self) -> Output {
        Output::outside(self.image_dir.clone(), &self.images_sha)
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
    let (positions, xy) = match &t.positions {
        Some(pos) => {
            let file = write_positions(cache, dataset, traversal, pos, projection)?;
            (Some(file.0), file.1)
        }
        None => (None, ndarray::Array2::zeros((0, 2))),
    };
    let images_sha = cache.files_sha(&t.images)?;
    let image_dir = image_folder(
        cache,
        &format!("{dataset}-{traversal}"),
        &t.images,
        &images_sha,
    )?;
    Ok(TraversalInputs {
        images_sha,
        positions,
        image_dir,
        images: t.images,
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
