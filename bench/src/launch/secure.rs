//! The secure profile of `hilbench run --secure`: a router of the run's own enforces
//! Zenoh user/password authentication and access control (`config/secure/`), with
//! fresh passwords for every run; the roles are its clients and listen on nothing.

use anyhow::Context;
use hil_common::session::NetworkArgs;
use std::path::{Path, PathBuf};

/// Folder of the run folder with the secure profile's files.
pub const DIR: &str = "secure";
/// The router's configuration: authentication and access control.
pub const ROUTER_CONFIG: &str = include_str!("../../../config/secure/router.json5");
/// A role's configuration: a client of the router.
pub const CLIENT_CONFIG: &str = include_str!("../../../config/secure/client.json5");
/// Users of the access-control policy (the router's `subjects`).
pub const USERS: [&str; 5] = ["plant", "controller", "monitor", OPERATOR, OBSERVER];
/// May put stop requests on the control key (the dashboard).
pub const OPERATOR: &str = "operator";
/// May subscribe and nothing else.
pub const OBSERVER: &str = "observer";
/// Random bytes of each fresh password (hex-encoded in the file).
const PASSWORD_BYTES: usize = 16;

/// The secure profile's files of one run.
#[derive(Debug, Clone)]
pub struct SecureFiles {
    pub router_config: PathBuf,
    pub client_config: PathBuf,
    /// `user:password` lines, one per user of [`USERS`]; readable by the owner only.
    pub credentials: PathBuf,
}

/// Writes the router and client configs and fresh credentials into `dir`.
pub fn prepare(dir: &Path) -> anyhow::Result<SecureFiles> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let f = SecureFiles {
        router_config: dir.join("router.json5"),
        client_config: dir.join("client.json5"),
        credentials: dir.join("credentials.txt"),
    };
    std::fs::write(&f.router_config, ROUTER_CONFIG)?;
    std::fs::write(&f.client_config, CLIENT_CONFIG)?;
    let mut random = std::fs::File::open("/dev/urandom").context("opening /dev/urandom")?;
    let mut lines = String::new();
    for user in USERS {
        let mut b = [0u8; PASSWORD_BYTES];
        std::io::Read::read_exact(&mut random, &mut b)?;
        let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
        lines.push_str(&format!("{user}:{hex}\n"));
    }
    write_private(&f.credentials, &lines)?;
    Ok(f)
}

fn write_private(path: &Path, text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("writing {}", path.display()))?;
    file.write_all(text.as_bytes())?;
    Ok(())
}

impl SecureFiles {
    /// Command-line arguments of a role that joins the router at `router` as `user`.
    pub fn client_args(&self, user: &str, router: &str) -> Vec<String> {
        vec![
            "--zenoh-config".into(),
            self.client_config.display().to_string(),
            "--connect".into(),
            router.into(),
            "--zenoh-user".into(),
            user.into(),
            "--zenoh-credentials".into(),
            self.credentials.display().to_string(),
        ]
    }

    /// The same for a session opened in this process.
    pub fn client_net(&self, net: &mut NetworkArgs, user: &str, router: &str) {
        net.zenoh_config = Some(self.client_config.clone());
        net.connect = vec![router.into()];
        net.zenoh_user = Some(user.into());
        net.zenoh_credentials = Some(self.credentials.clone());
    }
}
