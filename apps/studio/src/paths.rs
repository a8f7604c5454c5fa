//! Where sessions go by default: the platform's per-user data folder, so that
//! a studio started from anywhere (a checkout, a desktop launcher) writes
//! neither into the working directory nor somewhere the user cannot find.
//!
//! Linux and the other Unixes: `$XDG_DATA_HOME/phalanx/sessions`, else
//! `~/.local/share/phalanx/sessions` (the XDG base directory specification);
//! macOS: `~/Library/Application Support/phalanx/sessions`; Windows:
//! `%APPDATA%\phalanx\sessions`. Only environment variables are read: the
//! three rules are a few lines, not worth a dependency.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// The operating systems whose rule differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Platform {
    /// Linux and the other Unixes (XDG).
    Xdg,
    /// macOS.
    MacOs,
    /// Windows.
    Windows,
}

impl Platform {
    /// The platform this program was built for.
    pub fn this() -> Self {
        if cfg!(target_os = "macos") {
            Self::MacOs
        } else if cfg!(windows) {
            Self::Windows
        } else {
            Self::Xdg
        }
    }
}

/// The per-user folder sessions go to on `platform`, looking variables up with
/// `env`; `None` when the variables that name it are unset or not absolute
/// (a relative `XDG_DATA_HOME` is ignored, as the specification says).
pub fn sessions_dir_from(
    platform: Platform,
    env: impl Fn(&str) -> Option<OsString>,
) -> Option<PathBuf> {
    let absolute = |name: &str| {
        env(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .filter(|p| p.is_absolute())
    };
    let base = match platform {
        Platform::Xdg => absolute("XDG_DATA_HOME")
            .or_else(|| absolute("HOME").map(|h| h.join(".local").join("share")))?,
        Platform::MacOs => absolute("HOME")?
            .join("Library")
            .join("Application Support"),
        Platform::Windows => absolute("APPDATA")?,
    };
    Some(base.join("phalanx").join("sessions"))
}

/// The per-user sessions folder here; `sessions` in the working directory when
/// the environment names no home.
pub fn sessions_dir() -> PathBuf {
    sessions_dir_from(Platform::this(), |name| std::env::var_os(name))
        .unwrap_or_else(|| PathBuf::from("sessions"))
}

/// `path` made absolute against the working directory (nothing is resolved on
/// disk: the folder may not exist yet), so that the setup step and the status
/// bar show where the files are whatever directory the studio was started in.
pub fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<OsString> + 'a {
        move |name| {
            vars.iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| OsString::from(v))
        }
    }

    #[cfg(unix)]
    #[test]
    fn each_platform_has_its_folder() {
        let home = [("HOME", "/home/ada")];
        assert_eq!(
            sessions_dir_from(Platform::Xdg, env(&home)),
            Some(PathBuf::from("/home/ada/.local/share/phalanx/sessions"))
        );
        let xdg = [("HOME", "/home/ada"), ("XDG_DATA_HOME", "/data/ada")];
        assert_eq!(
            sessions_dir_from(Platform::Xdg, env(&xdg)),
            Some(PathBuf::from("/data/ada/phalanx/sessions"))
        );
        // A relative XDG_DATA_HOME is invalid: the default under HOME is used.
        let relative = [("HOME", "/home/ada"), ("XDG_DATA_HOME", "data")];
        assert_eq!(
            sessions_dir_from(Platform::Xdg, env(&relative)),
            Some(PathBuf::from("/home/ada/.local/share/phalanx/sessions"))
        );
        assert_eq!(
            sessions_dir_from(Platform::MacOs, env(&[("HOME", "/Users/ada")])),
            Some(PathBuf::from(
                "/Users/ada/Library/Application Support/phalanx/sessions"
            ))
        );
        assert_eq!(sessions_dir_from(Platform::Xdg, env(&[])), None);
        assert_eq!(sessions_dir_from(Platform::Windows, env(&home)), None);
    }

    #[test]
    fn a_relative_path_is_made_absolute_without_touching_the_disk() {
        let p = absolute(Path::new("no-such-folder/s1"));
        assert!(p.is_absolute());
        assert!(p.ends_with("no-such-folder/s1"));
    }
}
