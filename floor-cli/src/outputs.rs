//! Output paths checked before any work: a file where a file is wanted (its folder must
//! exist), a folder where a folder is wanted, and never one of the command's inputs.
//!
//! Every command that writes calls [`check`] first, with its inputs and its outputs, so a
//! mistake in a path costs nothing: no build or localization runs only to fail at the end,
//! and no input (a map, a model, a dataset's files) is ever overwritten by an output.

use std::path::{Component, Path, PathBuf};

use crate::CliError;

/// What a command reads.
#[derive(Clone, Copy, Debug)]
pub enum Input<'a> {
    /// A file (a map, a model, a TUM file), by its flag.
    File(&'static str, &'a Path),
    /// A dataset folder (or another folder of inputs): nothing in it may be an output
    /// folder, and its index and image files may not be output files.
    Folder(&'static str, &'a Path),
}

/// What a command writes.
#[derive(Clone, Copy, Debug)]
pub enum Output<'a> {
    /// A file written whole (atomically); its folder must exist.
    File(&'static str, &'a Path),
    /// A folder files are written into (created with its parents if missing).
    Folder(&'static str, &'a Path),
    /// A folder replaced whole at the end (a run folder): an existing one may hold only
    /// these names, so that a mistyped path never deletes someone's files.
    Replaced(&'static str, &'a Path, &'static [&'static str]),
}

/// The files of a dataset folder that an output file must never replace.
const DATASET_FILES: [&str; 4] = [
    "dataset.toml",
    "images.csv",
    "groundtruth.tum",
    "odometry.tum",
];

/// Checks every output against its kind and against every input.
///
/// # Errors
/// The first mistake, naming the flag, the path and what to do.
pub fn check(inputs: &[Input<'_>], outputs: &[Output<'_>]) -> Result<(), CliError> {
    for output in outputs {
        let (flag, path) = match *output {
            Output::File(f, p) | Output::Folder(f, p) | Output::Replaced(f, p, _) => (f, p),
        };
        let out = resolve(path);
        for input in inputs {
            match *input {
                Input::File(in_flag, in_path) => {
                    let inp = resolve(in_path);
                    let clash = match output {
                        Output::File(..) | Output::Folder(..) => out == inp,
                        Output::Replaced(..) => inp.starts_with(&out),
                    };
                    if clash {
                        return Err(format!(
                            "{flag} {}: is the input {in_flag} {}; an output must not replace \
                             an input, choose another path",
                            path.display(),
                            in_path.display()
                        )
                        .into());
                    }
                }
                Input::Folder(in_flag, in_path) => {
                    let inp = resolve(in_path);
                    let clash = match output {
                        Output::File(..) => {
                            out.parent() == Some(inp.as_path()) && {
                                let name = out
                                    .file_name()
                                    .map(|n| n.to_string_lossy().to_lowercase())
                                    .unwrap_or_default();
                                DATASET_FILES.contains(&name.as_str())
                                    || floor_io::source::IMAGE_EXTENSIONS
                                        .iter()
                                        .any(|ext| name.ends_with(&format!(".{ext}")))
                            }
                        }
                        Output::Folder(..) => out == inp,
                        Output::Replaced(..) => inp.starts_with(&out) || out.starts_with(&inp),
                    };
                    if clash {
                        return Err(format!(
                            "{flag} {}: lies in the input {in_flag} {} (its index or images); \
                             an output must not replace an input, choose a path outside it",
                            path.display(),
                            in_path.display()
                        )
                        .into());
                    }
                }
            }
        }
        check_kind(output)?;
    }
    Ok(())
}

fn check_kind(output: &Output<'_>) -> Result<(), CliError> {
    match *output {
        Output::File(flag, path) => {
            if path.is_dir() {
                return Err(format!(
                    "{flag} {}: is a folder; a file is wanted here (e.g. {})",
                    path.display(),
                    path.join("out").display()
                )
                .into());
            }
            if path.file_name().is_none() {
                return Err(format!("{flag} {}: needs a file name", path.display()).into());
            }
            let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
            if let Some(dir) = parent
                && !dir.is_dir()
            {
                let what = if dir.exists() {
                    "is not a folder"
                } else {
                    "does not exist"
                };
                return Err(format!(
                    "{flag} {}: folder {} {what}; create it first or choose another path",
                    path.display(),
                    dir.display()
                )
                .into());
            }
        }
        Output::Folder(flag, path) | Output::Replaced(flag, path, _) => {
            if path.exists() && !path.is_dir() {
                return Err(format!(
                    "{flag} {}: is a file; an output folder is wanted here: choose another \
                     path or remove the file",
                    path.display()
                )
                .into());
            }
            if path.file_name().is_none()
                || path.components().next_back() == Some(Component::ParentDir)
            {
                return Err(format!(
                    "{flag} {}: the output folder needs a name (not `.`, `..` or `/`)",
                    path.display()
                )
                .into());
            }
            if let Output::Replaced(_, _, allowed) = *output
                && path.is_dir()
            {
                let entries = std::fs::read_dir(path)
                    .map_err(|e| format!("{flag} {}: {e}", path.display()))?;
                for entry in entries {
                    let entry = entry.map_err(|e| format!("{flag} {}: {e}", path.display()))?;
                    let name = entry.file_name().to_string_lossy().into_owned();
                    if !allowed.contains(&name.as_str()) {
                        return Err(format!(
                            "{flag} {}: exists and holds {name}, which this command did not \
                             write (it replaces the folder whole); choose a new folder",
                            path.display()
                        )
                        .into());
                    }
                }
            }
        }
    }
    Ok(())
}

/// `path` made absolute with its symbolic links resolved as far as it exists, the missing
/// rest appended (an output often does not exist yet).
pub fn resolve(path: &Path) -> PathBuf {
    let absolute = if path.is_absolute() {
        path.to_owned()
    } else {
        std::env::current_dir().map_or_else(|_| path.to_owned(), |d| d.join(path))
    };
    let mut existing = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(c) = existing.canonicalize() {
            let mut out = c;
            for part in rest.iter().rev() {
                out.push(part);
            }
            return out;
        }
        match (existing.parent(), existing.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_owned());
                existing = parent;
            }
            _ => return absolute,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_outputs_that_are_inputs_or_of_the_wrong_kind() {
        let dir = std::env::temp_dir().join(format!("floor-outputs-{}", std::process::id()));
        let data = dir.join("data");
        std::fs::create_dir_all(&data).unwrap();
        let model = dir.join("m.fgcn");
        std::fs::write(&model, b"x").unwrap();
        let inputs = [
            Input::File("--model", &model),
            Input::Folder("--dataset", &data),
        ];
        let same = dir.join("./m.fgcn");
        let e = check(&inputs, &[Output::File("--out", &same)]).unwrap_err();
        assert!(e.to_string().contains("is the input --model"), "{e}");
        let index = data.join("images.csv");
        let e = check(&inputs, &[Output::File("--out", &index)]).unwrap_err();
        assert!(e.to_string().contains("lies in the input --dataset"), "{e}");
        let e = check(&inputs, &[Output::Replaced("--out", &dir, &[])]).unwrap_err();
        assert!(e.to_string().contains("is the input"), "{e}");
        let other = dir.join("other.txt");
        std::fs::write(&other, b"x").unwrap();
        let e = check(&inputs, &[Output::Folder("--out", &other)]).unwrap_err();
        assert!(e.to_string().contains("is a file"), "{e}");
        let missing = dir.join("missing/x.fmap");
        let e = check(&inputs, &[Output::File("--out", &missing)]).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        assert!(check(&inputs, &[Output::File("--out", &dir.join("floor.fmap"))]).is_ok());
        assert!(check(&inputs, &[Output::File("--out", &data.join("floor.fmap"))]).is_ok());
        let e = check(&[], &[Output::Replaced("--out", &dir, &["frames.csv"])]).unwrap_err();
        assert!(e.to_string().contains("did not write"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
