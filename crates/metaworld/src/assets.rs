//! Where the Meta-World XML assets live. They come from the `metaworld==3.1.1`
//! wheel on PyPI (its `metaworld/assets/` folder) and are never committed:
//! `scripts/setup.sh assets` fetches them into the cache directory.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Environment variable that overrides the asset directory.
pub const ASSETS_ENV: &str = "CRL_METAWORLD_ASSETS";

/// The default asset directory: `$XDG_CACHE_HOME/crl/metaworld-3.1.1/assets`
/// (or `~/.cache/...`).
pub fn default_assets_dir() -> PathBuf {
    let cache = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(|| PathBuf::from(".cache"));
    cache.join("crl").join("metaworld-3.1.1").join("assets")
}

/// The asset directory in force: `$CRL_METAWORLD_ASSETS`, else the default.
pub fn assets_dir() -> PathBuf {
    std::env::var_os(ASSETS_ENV).map(PathBuf::from).unwrap_or_else(default_assets_dir)
}

/// Checks that `dir` looks like Meta-World's asset folder and returns the full
/// path of `sawyer_xyz/<file>`.
pub fn model_path(dir: &Path, file: &str) -> Result<PathBuf> {
    if !dir.is_dir() {
        return Err(Error::MissingAssets { path: dir.to_path_buf(), why: "no such directory".into() });
    }
    let sawyer = dir.join("sawyer_xyz");
    if !sawyer.is_dir() {
        return Err(Error::MissingAssets {
            path: dir.to_path_buf(),
            why: "it has no sawyer_xyz/ folder, so it is not metaworld/assets".into(),
        });
    }
    let path = sawyer.join(file);
    if !path.is_file() {
        return Err(Error::MissingAssets { path: dir.to_path_buf(), why: format!("sawyer_xyz/{file} is missing") });
    }
    Ok(path)
}
