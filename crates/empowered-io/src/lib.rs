//! The one atomic write path of the workspace: the figures (`empowered-plot`) and every
//! data file of the experiment layer go through [`write_atomic`], so a kill or a full disk
//! leaves each file whole or absent. A crate of its own so that the store does not write
//! its data through the plotting crate.

use std::fs;
use std::io::Write;
use std::path::Path;

/// The marker in the names of temporary files: `.<name>.tmp-<pid>`.
pub const TEMP_MARKER: &str = ".tmp-";

/// Writes `bytes` to `path` atomically: to a temporary file in the same folder, flushed
/// to disk, then renamed over `path`. On any failure the temporary file is removed and
/// `path` is left as it was.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let p = dir.path().join("a.txt");
/// empowered_io::write_atomic(&p, b"hello").unwrap();
/// assert_eq!(std::fs::read(&p).unwrap(), b"hello");
/// assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
/// ```
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}{TEMP_MARKER}{}", std::process::id()));
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        // Make the rename itself durable; not every platform can open a folder.
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Whether `name` is a temporary file of [`write_atomic`] (of any process).
///
/// ```
/// assert!(empowered_io::is_temporary(".fig.png.tmp-1234"));
/// assert!(!empowered_io::is_temporary("fig.png"));
/// ```
pub fn is_temporary(name: &str) -> bool {
    name.starts_with('.')
        && name
            .rsplit_once(TEMP_MARKER)
            .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_write_leaves_the_folder_as_it_was() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no/such/folder/x.json");
        assert!(write_atomic(&missing, b"{}").is_err());
        // A folder where the file should go: the rename fails after the temporary exists.
        let target = dir.path().join("x.json");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("inside"), b"x").unwrap();
        assert!(write_atomic(&target, b"{}").is_err());
        assert_eq!(names(dir.path()), ["x.json"]);
    }

    #[test]
    fn temporary_names_need_a_pid() {
        assert!(is_temporary(".a.json.tmp-1"));
        assert!(!is_temporary(".a.json.tmp-"));
        assert!(!is_temporary(".a.json.tmp-12x"));
        assert!(!is_temporary("a.json.tmp-12"));
    }
}
