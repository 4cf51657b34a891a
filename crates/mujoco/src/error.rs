use std::path::PathBuf;

/// Errors of the MuJoCo wrapper.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The shared library is not the version these bindings were generated for.
    #[error(
        "MuJoCo version mismatch: the library reports {found} but these bindings were generated \
         for {expected} (install Debian's libmujoco-dev 2.2.2, or regenerate crates/mujoco/src/ffi.rs \
         with crates/mujoco/regen-bindings.sh)"
    )]
    VersionMismatch { expected: i32, found: i32 },
    /// The model file does not exist.
    #[error("model file {0} does not exist")]
    MissingFile(PathBuf),
    /// MuJoCo refused the model; `message` is MuJoCo's own error text.
    #[error("MuJoCo could not load {path}: {message}")]
    Load { path: PathBuf, message: String },
    /// A path or name holds an interior NUL byte.
    #[error("name {0:?} contains a NUL byte")]
    Nul(String),
    /// A named object does not exist in the model.
    #[error("no {kind} named {name:?} in the model")]
    UnknownName { kind: &'static str, name: String },
    /// mj_makeData returned NULL (out of memory).
    #[error("mj_makeData failed (out of memory?)")]
    MakeData,
    /// mj_copyModel returned NULL (out of memory).
    #[error("mj_copyModel failed (out of memory?)")]
    CopyModel,
    /// A slice handed to the wrapper has the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    Length { what: &'static str, expected: usize, got: usize },
}

pub type Result<T> = std::result::Result<T, Error>;
