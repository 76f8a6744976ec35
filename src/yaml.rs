//! The one place where YAML is read and written: typed loading with errors that name the file and
//! the field, and atomic writes (temporary file in the same directory, fsync, rename) so that a crash
//! never leaves a half-written file behind.
use serde::{de::DeserializeOwned, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Reading or writing a YAML file failed.
#[derive(Debug, thiserror::Error)]
pub enum YamlError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot serialise: {message}")]
    Serialise { path: PathBuf, message: String },
}

/// Parses `text` as YAML into `T`. `origin` names the source in errors (a path or `builtin:NAME`).
/// serde_yaml's messages already carry the field name and the line and column.
pub fn from_str<T: DeserializeOwned>(text: &str, origin: &Path) -> Result<T, YamlError> {
    serde_yaml::from_str(text).map_err(|e| YamlError::Parse {
        path: origin.to_path_buf(),
        message: e.to_string(),
    })
}

/// Reads and parses a YAML file.
pub fn load<T: DeserializeOwned>(path: &Path) -> Result<T, YamlError> {
    let text = std::fs::read_to_string(path).map_err(|source| YamlError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    from_str(&text, path)
}

/// Serialises `value` to a YAML string.
pub fn to_string<T: Serialize>(value: &T, origin: &Path) -> Result<String, YamlError> {
    serde_yaml::to_string(value).map_err(|e| YamlError::Serialise {
        path: origin.to_path_buf(),
        message: e.to_string(),
    })
}

/// Writes `value` as YAML to `path` atomically.
pub fn save<T: Serialize>(value: &T, path: &Path) -> Result<(), YamlError> {
    let text = to_string(value, path)?;
    write_atomic(path, text.as_bytes()).map_err(|source| YamlError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes bytes to `path` through a temporary sibling file and a rename, so readers see either the
/// old file or the whole new one. Used for every file this project produces, YAML or not.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, serde::Serialize, Debug, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Probe {
        mass_kg: f64,
    }

    #[test]
    fn missing_field_is_named() {
        let e = from_str::<Probe>("{}", Path::new("x.yaml")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("x.yaml") && msg.contains("mass_kg"), "{msg}");
    }

    #[test]
    fn atomic_write_round_trip() {
        let dir = std::env::temp_dir().join(format!("cj-yaml-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("probe.yaml");
        save(&Probe { mass_kg: 2.5 }, &p).unwrap();
        let back: Probe = load(&p).unwrap();
        assert_eq!(back, Probe { mass_kg: 2.5 });
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter(|e| e.as_ref().unwrap().file_name() != "probe.yaml")
            .collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
