//! No command writes over one of its inputs: an output path that is (or lies inside) an input
//! is refused before anything is written.
use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

/// The absolute form of `p`, symbolic links resolved for the part that exists (the nearest
/// existing ancestor, resolved, joined with the rest).
fn resolved(p: &Path) -> PathBuf {
    let absolute = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(p)
    };
    let mut rest = Vec::new();
    let mut at = absolute.as_path();
    loop {
        if let Ok(c) = at.canonicalize() {
            return rest.iter().rev().fold(c, |acc: PathBuf, n| acc.join(n));
        }
        match (at.parent(), at.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                at = parent;
            }
            _ => return absolute,
        }
    }
}

/// Whether `a` and `b` are the same existing file (hard links and symbolic links included).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    resolved(a) == resolved(b)
}

/// Refuses `output` when it is one of `inputs`.
pub fn refuse_overwrite(output: &Path, inputs: &[&Path]) -> Result<()> {
    for input in inputs {
        if same_file(output, input) {
            bail!(
                "-o {}: that is the input {}; refusing to write over an input (name another output)",
                output.display(),
                input.display()
            );
        }
    }
    Ok(())
}

/// Refuses an output folder that is the input folder `input` or lies inside it (outputs
/// written there would mix with, or replace, the sequence's own files).
pub fn refuse_output_in(output: &Path, input: &Path) -> Result<()> {
    let (out, inp) = (resolved(output), resolved(input));
    if out.starts_with(&inp) {
        bail!(
            "-o {}: inside the input sequence {}; refusing to write into an input (name a folder outside it)",
            output.display(),
            input.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_are_refused_as_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("ev.raw");
        std::fs::write(&input, b"x").unwrap();
        let link = dir.path().join("link.raw");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        assert!(refuse_overwrite(&input, &[&input]).is_err());
        assert!(refuse_overwrite(&link, &[&input]).is_err());
        assert!(refuse_overwrite(&dir.path().join("out.png"), &[&input]).is_ok());
        assert!(refuse_output_in(&dir.path().join("sub/x"), dir.path()).is_err());
        assert!(refuse_output_in(dir.path(), dir.path()).is_err());
        let other = tempfile::tempdir().unwrap();
        assert!(refuse_output_in(other.path(), dir.path()).is_ok());
    }
}
