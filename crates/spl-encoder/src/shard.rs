//! `spl-extract --shard I/N`: one of N contiguous slices of an image list,
//! so that a job runner (a Slurm array, a Kubernetes indexed Job, GNU
//! parallel) encodes a long traversal on many machines.
//!
//! Shards are numbered from 0 (`0/N` … `N−1/N`), as Slurm's
//! `$SLURM_ARRAY_TASK_ID` under `--array=0-(N−1)` and a Kubernetes indexed
//! Job's `$JOB_COMPLETION_INDEX` are. The slices are contiguous (sequences
//! stay whole, and joining them is a concatenation) and end on batch
//! boundaries: shard I gets batches `⌊I·B/N⌋ … ⌊(I+1)·B/N⌋ − 1` of the `B`
//! batches an unsharded run makes, so each of its batches is one of that
//! run's, fed to the network exactly as that run feeds it, and the joined
//! descriptors equal that run's byte for byte (on the same kind of machine).
//!
//! The shard's sidecar records a [`ShardRecord`]: the shard, the slice's
//! first and last frame in the whole list, the list's length and
//! [`list_sha256`]. `spl-data merge` (crate `spl-data`, which reads only the
//! `.npy` and this JSON, so that joining needs no libtorch) checks with it
//! that the shards are of one list and one split, made with the same weights
//! and settings, and cover every frame exactly once.

use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Shard `index` of `count` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N` with `0 ≤ I < N`; the error says what is wrong and what would do.
    fn from_str(s: &str) -> Result<Self, String> {
        let Some((i, n)) = s.trim().split_once('/') else {
            return Err(format!(
                "{s:?} is not I/N: give the shard's number and the number of shards, counted \
                 from 0 (the first of 4 is 0/4, the last 3/4)"
            ));
        };
        let number = |part: &str, what: &str| {
            part.trim().parse::<usize>().map_err(|_| {
                format!("{s:?}: {what} {part:?} is not a whole number (I/N, e.g. 0/4)")
            })
        };
        let (index, count) = (number(i, "the shard")?, number(n, "the number of shards")?);
        if count == 0 {
            return Err(format!("{s:?}: the number of shards must be at least 1"));
        }
        if index >= count {
            return Err(format!(
                "{s:?}: shards are numbered from 0, so the last of {count} is {}/{count} \
                 (a Slurm array --array=0-{} gives $SLURM_ARRAY_TASK_ID in 0..{count})",
                count - 1,
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }
}

/// For clap: [`Shard`]'s `FromStr`.
pub fn parse_shard(s: &str) -> Result<Shard, String> {
    s.parse()
}

impl Shard {
    /// The images (a range of indices into the whole list of `n_images`)
    /// of this shard, in batches of `batch_size`; an error when it would be
    /// empty (more shards than batches).
    pub fn slice(&self, n_images: usize, batch_size: usize) -> Result<Range<usize>, String> {
        let batch_size = batch_size.max(1);
        let batches = n_images.div_ceil(batch_size);
        let (b0, b1) = (
            self.index * batches / self.count,
            (self.index + 1) * batches / self.count,
        );
        if b0 == b1 {
            return Err(format!(
                "shard {self}: the {n_images} images make {batches} batch(es) of {batch_size} \
                 (--batch-size) and shards are whole batches, so with {} shards this one would \
                 be empty; use at most {batches} shards or a smaller --batch-size",
                self.count
            ));
        }
        Ok(b0 * batch_size..(b1 * batch_size).min(n_images))
    }
}

/// A shard as its sidecar records it (under `"shard"`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardRecord {
    /// The shard's number, from 0.
    pub index: usize,
    /// How many shards the list was split into.
    pub count: usize,
    /// The slice's first frame: its index in the whole list.
    pub first_frame: usize,
    /// The slice's last frame (inclusive).
    pub last_frame: usize,
    /// How many images the whole list has.
    pub list_len: usize,
    /// [`list_sha256`] of the whole list.
    pub list_sha256: String,
}

/// What a sharded extraction needs to know of the whole list: the shard and
/// the list's [`list_sha256`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardSpec {
    pub shard: Shard,
    pub list_sha256: String,
}

impl ShardSpec {
    /// The shard's images of `images` (the whole list) and its record (the
    /// slice's frames in the whole list), in batches of `batch_size`.
    pub fn select<'a>(
        &self,
        images: &'a [PathBuf],
        batch_size: usize,
    ) -> Result<(&'a [PathBuf], ShardRecord), String> {
        let r = self.shard.slice(images.len(), batch_size)?;
        let record = ShardRecord {
            index: self.shard.index,
            count: self.shard.count,
            first_frame: r.start,
            last_frame: r.end - 1,
            list_len: images.len(),
            list_sha256: self.list_sha256.clone(),
        };
        Ok((&images[r], record))
    }
}

/// The sha256 of an image list: of its names relative to `base` (the
/// `--images` folder, or the folder of the `--list` file; a path outside it
/// counts whole), each followed by a newline, in list order. It is the same
/// on machines that mount the data in different places.
pub fn list_sha256(images: &[PathBuf], base: &Path) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for p in images {
        let name = p.strip_prefix(base).unwrap_or(p);
        h.update(name.to_string_lossy().as_bytes());
        h.update(b"\n");
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_from_zero_and_bad_ones_say_why() {
        assert_eq!(
            "0/4".parse::<Shard>().unwrap(),
            Shard { index: 0, count: 4 }
        );
        assert_eq!(" 3 / 4 ".parse::<Shard>().unwrap().index, 3);
        for (s, want) in [
            ("4/4", "the last of 4 is 3/4"),
            ("1/0", "at least 1"),
            ("3", "not I/N"),
            ("a/4", "\"a\" is not a whole number"),
            ("-1/4", "not a whole number"),
            ("1/4/2", "not a whole number"),
            ("", "not I/N"),
        ] {
            let e = s.parse::<Shard>().unwrap_err();
            assert!(e.contains(want), "{s}: {e}");
        }
    }

    /// Every split of every list covers it once, contiguously, on batch
    /// boundaries, or says which shard would be empty.
    #[test]
    fn slices_cover_the_list_once_on_batch_boundaries() {
        for n in 1..40usize {
            for bs in 1..6 {
                let batches = n.div_ceil(bs);
                for count in 1..12 {
                    let mut next = 0;
                    for index in 0..count {
                        match (Shard { index, count }).slice(n, bs) {
                            Ok(r) => {
                                assert_eq!(r.start, next, "{n} {bs} {index}/{count}");
                                assert!(r.end > r.start);
                                assert!(r.start % bs == 0);
                                assert!(r.end % bs == 0 || r.end == n);
                                next = r.end;
                            }
                            Err(e) => {
                                assert!(count > batches, "{n} {bs} {index}/{count}: {e}");
                                assert!(e.contains(&format!("at most {batches} shards")), "{e}");
                            }
                        }
                    }
                    if count <= batches {
                        assert_eq!(next, n, "{n} images, {bs} a batch, {count} shards");
                    }
                }
            }
        }
    }

    #[test]
    fn the_list_digest_ignores_where_the_data_is_mounted() {
        let names = ["a/1.png", "a/2.png"];
        let at = |base: &str| -> Vec<PathBuf> {
            names.iter().map(|n| Path::new(base).join(n)).collect()
        };
        let here = list_sha256(&at("/data/city"), Path::new("/data/city"));
        assert_eq!(
            here,
            list_sha256(&at("/scratch/u/city"), Path::new("/scratch/u/city"))
        );
        let mut other = at("/data/city");
        other.swap(0, 1);
        assert_ne!(here, list_sha256(&other, Path::new("/data/city")));
    }
}
