//! `crl security`: keystores and enclaves for DDS Security, SROS2's layout
//! (`transport::security`: what a secured node reads, and the graph's policy).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use transport::security;

#[derive(Debug, Subcommand)]
pub enum SecurityCommand {
    /// Make a keystore: a CA (identities and permissions), the signed
    /// governance; with --graph also an enclave for every node of the graph.
    CreateKeystore {
        /// The keystore folder (what ROS_SECURITY_KEYSTORE names).
        dir: PathBuf,
        /// Also every graph node's enclave (/crl/sim, /crl/learner, ...).
        #[arg(long)]
        graph: bool,
    },
    /// Make an enclave (key, certificate, signed permissions) in a keystore.
    CreateEnclave {
        dir: PathBuf,
        /// Its name, e.g. /crl/learner (a node's default enclave is its full name).
        name: String,
        /// DDS topics it may not publish (default: the graph's protected topics
        /// it does not own, e.g. rt/crl/sim/action for all but the learner and
        /// the policy node).
        #[arg(long)]
        deny: Vec<String>,
    },
}

pub fn run(c: SecurityCommand) -> Result<()> {
    match c {
        SecurityCommand::CreateKeystore { dir, graph } => {
            security::create_keystore(&dir).with_context(|| format!("keystore {}", dir.display()))?;
            println!("keystore {}", dir.display());
            if graph {
                for e in security::GRAPH_ENCLAVES {
                    let d = security::create_enclave(&dir, e, &security::denied_topics(e))?;
                    println!("enclave {e}: {}", d.display());
                }
            }
            println!("use it: ROS_SECURITY_ENABLE=true ROS_SECURITY_KEYSTORE={} crl launch ...", dir.display());
        }
        SecurityCommand::CreateEnclave { dir, name, deny } => {
            let deny = if deny.is_empty() { security::denied_topics(&name) } else { deny };
            let d = security::create_enclave(&dir, &name, &deny)?;
            println!("enclave {name}: {} (may not publish: {})", d.display(), deny.join(", "));
        }
    }
    Ok(())
}
