//! Colour grade files (`*.grade.toml`): what the daemon fits and serves for a project (issue 19).
//!
//! # Format
//!
//! ```toml
//! # looks/warm.grade.toml: one LUT fitted to every pair below.
//! size = 33             # LUT entries per axis, 2..=65 (default 33)
//! storage = "rgba8"     # how the game stores it: rgba8 | rgb10a2 | rgba16f (default rgba8)
//! smoothness = 0.001    # weight of the smoothness term, finite and >= 0 (default: the fit's)
//! strip = [0, 0]        # optional: the identity strip's corner in the first pair's target,
//!                       # for the report's comparison with straight extraction
//!
//! [[pair]]              # one or more
//! source = "shots/hall.png"          # the game's screenshot (8-bit PNG)
//! target = "shots/hall.graded.png"   # the same screenshot graded in the editor
//! ```
//!
//! These are `kiln grade fit`'s flags (`--size`, `--storage`, `--smoothness`, `--strip`,
//! `--pair`) with the same rules and defaults, and the fit is the same cached `grade` job
//! ([`crate::grade::run_fit`]): the same pixels and settings fitted by the CLI are a cache hit
//! in the daemon and the other way round.
//!
//! # Paths
//!
//! Image paths are relative to the grade file's folder and are confined exactly as a level's
//! files are ([`scene::FileAccess`]: no `..` past the project folder, no absolute path
//! elsewhere, no symbolic link out of it, size-checked on the open handle): a path that leaves
//! the project is refused before the file system is asked about it.
//!
//! # Errors
//!
//! Every error names the grade file and the key as written (`size = 70`, `pair[1].target =
//! "../x.png"`, `strip = [900, 0]`), and unknown keys are errors (a misspelt `smothness` would
//! otherwise be ignored silently).

use std::path::{Path, PathBuf};

use anyhow::{Context as _, anyhow, bail};
use grade::{FitSettings, Pairs, Rgb8Image, Storage};
use scene::FileAccess;
use toml::Value;

/// Largest grade file read (its images have their own limits).
pub const MAX_GRADE_FILE_BYTES: u64 = 1 << 20;

/// A parsed grade file, its image paths resolved (not yet opened).
#[derive(Debug, Clone, PartialEq)]
pub struct GradeFile {
    /// The grade file.
    pub path: PathBuf,
    /// `size`.
    pub size: usize,
    /// `storage`.
    pub storage: Storage,
    /// `smoothness`.
    pub smoothness: f64,
    /// `strip`.
    pub strip: Option<[u32; 2]>,
    /// `[[pair]]`, in order.
    pub pairs: Vec<GradeFilePair>,
}

/// One `[[pair]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct GradeFilePair {
    /// `source`, resolved.
    pub source: PathBuf,
    /// `target`, resolved.
    pub target: PathBuf,
    /// How `source` is named in messages: `pair[0].source = "shots/hall.png"`.
    pub source_key: String,
    /// How `target` is named in messages.
    pub target_key: String,
}

impl GradeFile {
    /// Reads and parses the grade file at `path` through `access` (size-checked; a symbolic
    /// link only if `access` follows links).
    pub fn load(path: &Path, access: &FileAccess) -> anyhow::Result<Self> {
        let (_, len) = access.open(path, path, "the grade file", true)?;
        if len > MAX_GRADE_FILE_BYTES {
            bail!(
                "{}: {len} bytes, over the limit of {MAX_GRADE_FILE_BYTES} for a grade file",
                path.display()
            );
        }
        let bytes = access.read(path, path, "the grade file", true)?;
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| anyhow!("{}: not UTF-8 text: {e}", path.display()))?;
        Self::parse(path, text, access)
    }

    /// Parses `text`, the content of the grade file at `path`, resolving its image paths
    /// through `access` (no file is opened).
    pub fn parse(path: &Path, text: &str, access: &FileAccess) -> anyhow::Result<Self> {
        let file = path.display();
        let table: toml::Table = text
            .parse()
            .map_err(|e| anyhow!("{file}: not valid TOML: {e}"))?;
        let at =
            |key: &str, value: &Value, problem: &str| anyhow!("{file}: {key} = {value}: {problem}");
        for key in table.keys() {
            if !matches!(
                key.as_str(),
                "size" | "storage" | "smoothness" | "strip" | "pair"
            ) {
                bail!(
                    "{file}: unknown key `{key}` (the keys are size, storage, smoothness, strip \
                     and [[pair]] tables of source and target)"
                );
            }
        }
        let size = match table.get("size") {
            None => 33,
            Some(v) => match v.as_integer() {
                Some(n) if n >= 0 && grade::SIZE_RANGE.contains(&(n as usize)) => n as usize,
                _ => {
                    return Err(at(
                        "size",
                        v,
                        &format!(
                            "the LUT size must be an integer in {}..={}",
                            grade::SIZE_RANGE.start(),
                            grade::SIZE_RANGE.end()
                        ),
                    ));
                }
            },
        };
        let storage = match table.get("storage") {
            None => Storage::Rgba8,
            Some(v) => v.as_str().and_then(Storage::from_name).ok_or_else(|| {
                at(
                    "storage",
                    v,
                    "storage is \"rgba8\", \"rgb10a2\" or \"rgba16f\"",
                )
            })?,
        };
        let smoothness = match table.get("smoothness") {
            None => FitSettings::new(size, storage).smoothness,
            Some(v) => {
                let s = v
                    .as_float()
                    .or_else(|| v.as_integer().map(|i| i as f64))
                    .filter(|s| s.is_finite() && *s >= 0.0);
                s.ok_or_else(|| at("smoothness", v, "must be a finite number >= 0"))?
            }
        };
        let strip = match table.get("strip") {
            None => None,
            Some(v) => {
                let xy: Option<Vec<u32>> = v.as_array().and_then(|a| {
                    a.iter()
                        .map(|c| c.as_integer().and_then(|i| u32::try_from(i).ok()))
                        .collect()
                });
                match xy.as_deref() {
                    Some(&[x, y]) => Some([x, y]),
                    _ => {
                        return Err(at(
                            "strip",
                            v,
                            "give the corner as [X, Y], two integers >= 0",
                        ));
                    }
                }
            }
        };
        let pairs_value = table
            .get("pair")
            .ok_or_else(|| anyhow!("{file}: no [[pair]]: give at least one source and target"))?;
        let list = pairs_value
            .as_array()
            .filter(|a| !a.is_empty())
            .ok_or_else(|| anyhow!("{file}: pair must be one or more [[pair]] tables"))?;
        let mut pairs = Vec::with_capacity(list.len());
        for (i, entry) in list.iter().enumerate() {
            let entry = entry
                .as_table()
                .ok_or_else(|| anyhow!("{file}: pair[{i}] is not a table: write [[pair]]"))?;
            if let Some(key) = entry
                .keys()
                .find(|k| !matches!(k.as_str(), "source" | "target"))
            {
                bail!("{file}: pair[{i}].{key}: unknown key (a pair has source and target)");
            }
            let side = |name: &str| -> anyhow::Result<(PathBuf, String)> {
                let key = format!("pair[{i}].{name}");
                let value = entry
                    .get(name)
                    .ok_or_else(|| anyhow!("{file}: {key} is missing: name a PNG file"))?;
                let rel = value
                    .as_str()
                    .filter(|s| !s.is_empty())
                    .ok_or_else(|| at(&key, value, "must be a PNG file's path"))?;
                let what = format!("{key} = {rel:?}");
                Ok((access.resolve(path, rel, &what)?, what))
            };
            let (source, source_key) = side("source")?;
            let (target, target_key) = side("target")?;
            pairs.push(GradeFilePair {
                source,
                target,
                source_key,
                target_key,
            });
        }
        Ok(GradeFile {
            path: path.to_path_buf(),
            size,
            storage,
            smoothness,
            strip,
            pairs,
        })
    }

    /// The images the fit reads, in order (sources and targets).
    pub fn images(&self) -> Vec<PathBuf> {
        self.pairs
            .iter()
            .flat_map(|p| [p.source.clone(), p.target.clone()])
            .collect()
    }

    /// Reads and decodes every pair through `access`, checks each pair's sizes and the strip's
    /// place in the first target. Errors name the grade file and the key.
    pub fn read_images(&self, access: &FileAccess) -> anyhow::Result<Vec<(Rgb8Image, Rgb8Image)>> {
        let read = |path: &Path, what: &str| -> anyhow::Result<Rgb8Image> {
            let bytes = access.read(path, &self.path, what, false)?;
            grade::png_from_bytes(&bytes)
                .map_err(|e| anyhow!("{}: {what}: {e}", self.path.display()))
        };
        let mut images = Vec::with_capacity(self.pairs.len());
        for (i, p) in self.pairs.iter().enumerate() {
            let source = read(&p.source, &p.source_key)?;
            let target = read(&p.target, &p.target_key)?;
            Pairs::new()
                .add_pair(&source, &target)
                .with_context(|| format!("{}: pair[{i}]", self.path.display()))?;
            images.push((source, target));
        }
        if let (Some([x, y]), Some((_, target))) = (self.strip, images.first()) {
            grade::extract(target, self.size, x, y).map_err(|e| {
                anyhow!(
                    "{}: strip = [{x}, {y}] in {}: {e}",
                    self.path.display(),
                    self.pairs[0].target_key
                )
            })?;
        }
        Ok(images)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> anyhow::Result<GradeFile> {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().canonicalize().unwrap();
        std::fs::create_dir_all(root.join("looks")).unwrap();
        let access = FileAccess::within(&root).unwrap();
        GradeFile::parse(&root.join("looks/warm.grade.toml"), text, &access)
    }

    const PAIR: &str = "[[pair]]\nsource = \"a.png\"\ntarget = \"../shots/b.png\"\n";

    /// Defaults are `kiln grade fit`'s; paths resolve against the grade file's folder.
    #[test]
    fn defaults_and_paths() {
        let g = parse(PAIR).unwrap();
        assert_eq!((g.size, g.storage, g.strip), (33, Storage::Rgba8, None));
        assert_eq!(
            g.smoothness,
            FitSettings::new(33, Storage::Rgba8).smoothness
        );
        assert!(g.pairs[0].source.ends_with("looks/a.png"));
        assert!(g.pairs[0].target.ends_with("shots/b.png"));
        let g = parse(&format!(
            "size = 17\nstorage = \"rgb10a2\"\nsmoothness = 0\nstrip = [4, 5]\n{PAIR}"
        ))
        .unwrap();
        assert_eq!(
            (g.size, g.storage, g.strip),
            (17, Storage::Rgb10a2, Some([4, 5]))
        );
        assert_eq!(g.smoothness, 0.0);
    }

    /// Each mistake names the file and the key as written.
    #[test]
    fn errors_name_the_file_and_the_key() {
        let cases = [
            (format!("size = 70\n{PAIR}"), "size = 70"),
            (format!("storage = \"bc6h\"\n{PAIR}"), "storage = \"bc6h\""),
            (format!("smoothness = -1\n{PAIR}"), "smoothness = -1"),
            (format!("strip = [1]\n{PAIR}"), "strip = [1]"),
            (format!("smothness = 1\n{PAIR}"), "unknown key `smothness`"),
            ("size = 17\n".to_string(), "no [[pair]]"),
            (
                "[[pair]]\nsource = \"a.png\"\n".to_string(),
                "pair[0].target is missing",
            ),
            (
                "[[pair]]\nsource = \"a.png\"\ntarget = \"../../x.png\"\n".to_string(),
                "pair[0].target = \"../../x.png\" lies outside the project folder",
            ),
            (
                "[[pair]]\nsource = \"/etc/passwd\"\ntarget = \"a.png\"\n".to_string(),
                "pair[0].source = \"/etc/passwd\" lies outside",
            ),
            ("size = [".to_string(), "not valid TOML"),
        ];
        for (text, expected) in cases {
            let e = format!("{:#}", parse(&text).unwrap_err());
            assert!(e.contains("warm.grade.toml"), "{e}");
            assert!(e.contains(expected), "{text:?}: {e}");
        }
    }
}
