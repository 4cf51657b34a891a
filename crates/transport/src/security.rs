//! DDS Security as SROS2 sets it up (OMG DDS-Security 1.1 in RustDDS:
//! PKI-DH authentication, access control from signed governance and
//! permissions documents), in builds with the `security` feature.
//!
//! A node is secured when `ROS_SECURITY_ENABLE=true`: its files are the
//! enclave `<ROS_SECURITY_KEYSTORE>/enclaves/<enclave>/` (SROS2's layout and
//! file names: `identity_ca.cert.pem`, `cert.pem`, `key.pem`,
//! `permissions_ca.cert.pem`, `governance.p7s`, `permissions.p7s`), the
//! enclave being `ROS_SECURITY_ENCLAVE_OVERRIDE`, else the node's `--ros-args
//! --enclave NAME`, else its fully qualified name (`/crl/learner`). With
//! `ROS_SECURITY_STRATEGY=Enforce` (the default) a node whose enclave is
//! missing or incomplete does not start; with `Permissive` it starts
//! unsecured and says so.
//!
//! [`create_keystore`] and [`create_enclave`] make a keystore with `openssl`
//! (one CA for identities and permissions, as `ros2 security
//! create_keystore` does). The governance admits no unauthenticated
//! participant and controls every topic's reads and writes; it does not
//! encrypt ([`governance_xml`] says why). Each enclave's permissions
//! let it publish and subscribe everything but the graph's protected topics
//! ([`PROTECTED`]) it does not own: only the learner and the policy node may
//! publish actions to the driver, only the learner its bulk topics, only the
//! distiller the offline actor.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::{Error, Result};
use crate::names;

/// `true` turns security on (SROS2's variable).
pub const ENABLE_ENV: &str = "ROS_SECURITY_ENABLE";
/// The keystore folder.
pub const KEYSTORE_ENV: &str = "ROS_SECURITY_KEYSTORE";
/// `Enforce` (default) or `Permissive`.
pub const STRATEGY_ENV: &str = "ROS_SECURITY_STRATEGY";
/// An enclave for every node of the process, over `--enclave`.
pub const ENCLAVE_OVERRIDE_ENV: &str = "ROS_SECURITY_ENCLAVE_OVERRIDE";

/// The files of an enclave (rmw_dds_common's default names).
pub const ENCLAVE_FILES: [&str; 6] =
    ["identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s", "permissions.p7s"];

/// The graph's protected topics (names resolved in [`names::NAMESPACE`]) and
/// the only enclaves that may publish them.
pub const PROTECTED: &[(&str, &[&str])] = &[
    (names::SIM_ACTION, &["/crl/learner", "/crl/policy"]),
    (names::SIM_ACTION_BATCH, &["/crl/learner"]),
    (names::LEARNER_ONLINE_ACTOR, &["/crl/learner"]),
    (names::LEARNER_DISTILL_DATA, &["/crl/learner"]),
    (names::DISTILLER_OFFLINE_ACTOR, &["/crl/distiller"]),
];

/// The enclaves of the default graph (one per node, by its name).
pub const GRAPH_ENCLAVES: &[&str] =
    &["/crl/sim", "/crl/learner", "/crl/distiller", "/crl/policy", "/crl/coordinator", "/crl/recorder", "/crl/launch"];

/// The DDS topic of a graph name (`sim/action` -> `rt/crl/sim/action`).
pub fn dds_topic(name: &str) -> String {
    let full = if name.starts_with('/') { name.to_string() } else { format!("{}/{name}", names::NAMESPACE) };
    format!("rt{full}")
}

fn cfg_err(reason: String) -> Error {
    Error::Create { what: "DDS security".into(), reason }
}

/// The enclave folder of a node from the environment, or `None` when
/// security is off (or Permissive and the enclave is not usable).
pub fn enclave_from_env(args_enclave: Option<&str>, node_fqn: &str) -> Result<Option<PathBuf>> {
    let on = std::env::var(ENABLE_ENV).is_ok_and(|v| v.eq_ignore_ascii_case("true"));
    if !on {
        return Ok(None);
    }
    let permissive = match std::env::var(STRATEGY_ENV).as_deref() {
        Err(_) | Ok("Enforce") => false,
        Ok("Permissive") => true,
        Ok(other) => return Err(cfg_err(format!("{STRATEGY_ENV}={other:?}: expected Enforce or Permissive"))),
    };
    let keystore = std::env::var(KEYSTORE_ENV).map_err(|_| {
        cfg_err(format!("{ENABLE_ENV}=true needs {KEYSTORE_ENV} (a keystore: crl security create-keystore)"))
    })?;
    let enclave = std::env::var(ENCLAVE_OVERRIDE_ENV).ok().or(args_enclave.map(str::to_string));
    let enclave = enclave.as_deref().unwrap_or(node_fqn);
    let dir = enclave_dir(Path::new(&keystore), enclave);
    match check_enclave(&dir) {
        Ok(()) => Ok(Some(dir)),
        Err(e) if permissive => {
            tracing::warn!(node = node_fqn, error = %e, "{STRATEGY_ENV}=Permissive: starting unsecured");
            Ok(None)
        }
        Err(e) => Err(e),
    }
}

/// `<keystore>/enclaves/<enclave>`.
pub fn enclave_dir(keystore: &Path, enclave: &str) -> PathBuf {
    keystore.join("enclaves").join(enclave.trim_start_matches('/'))
}

/// Every file of an enclave is there.
pub fn check_enclave(dir: &Path) -> Result<()> {
    for f in ENCLAVE_FILES {
        if !dir.join(f).is_file() {
            return Err(cfg_err(format!(
                "enclave {}: {f} is missing (crl security create-enclave makes one)",
                dir.display()
            )));
        }
    }
    Ok(())
}

fn openssl(args: &[&str], cwd: &Path) -> Result<()> {
    let o = Command::new("openssl")
        .args(args)
        .current_dir(cwd)
        .output()
        .map_err(|e| cfg_err(format!("running openssl (apt install openssl): {e}")))?;
    if !o.status.success() {
        return Err(cfg_err(format!("openssl {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr).trim())));
    }
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| cfg_err(format!("{}: {e}", path.display())))
}

fn mkdir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|e| cfg_err(format!("{}: {e}", path.display())))
}

/// Every domain id a participant can take (RTPS port mapping ends before 1000).
const DOMAINS: &str = "<domains><id_range><min>0</min><max>1000</max></id_range></domains>";

/// The governance: no unauthenticated participants, join access control,
/// every topic's reads and writes controlled by the permissions. Protection
/// kinds are NONE: with RustDDS 0.15.1 every SIGN or ENCRYPT setting tried
/// here (RTPS, discovery, liveliness, metadata, data; SROS2's defaults
/// among them) makes every protected submessage fail to decode between two
/// processes of this machine ("ring ... 'Unspecified' error", "Could not find
/// decode key materials"), so nothing arrives; authentication and access
/// control work. So traffic is authenticated and authorised, not encrypted.
pub fn governance_xml() -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      {DOMAINS}
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>NONE</discovery_protection_kind>
      <liveliness_protection_kind>NONE</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>NONE</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    )
}

/// The common name of an enclave's certificate (`/crl/learner` -> `crl.learner`).
fn common_name(enclave: &str) -> String {
    enclave.trim_start_matches('/').replace('/', ".")
}

/// The subject name of an enclave's certificate (`/crl/learner` -> `CN=crl.learner,O=crl`).
pub fn subject(enclave: &str) -> String {
    format!("CN={},O=crl", common_name(enclave))
}

/// `openssl req` arguments for a new EC P-256 key, not password-protected
/// (as SROS2's keys; RustDDS reads no encrypted identity key).
const NEW_EC_KEY: [&str; 5] = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"];

/// The protected topics `enclave` may not publish.
pub fn denied_topics(enclave: &str) -> Vec<String> {
    PROTECTED.iter().filter(|(_, owners)| !owners.contains(&enclave)).map(|(t, _)| dds_topic(t)).collect()
}

/// The permissions of `enclave`: publish and subscribe everything but `denied` (DDS topic names).
pub fn permissions_xml(enclave: &str, denied: &[String]) -> String {
    let deny = if denied.is_empty() {
        String::new()
    } else {
        let topics: String = denied.iter().map(|t| format!("<topic>{t}</topic>")).collect();
        format!("<deny_rule>{DOMAINS}<publish><topics>{topics}</topics></publish></deny_rule>\n      ")
    };
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{enclave}">
      <subject_name>{}</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2100-01-01T00:00:00</not_after></validity>
      {deny}<allow_rule>{DOMAINS}<publish><topics><topic>*</topic></topics></publish><subscribe><topics><topic>*</topic></topics></subscribe></allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#,
        subject(enclave)
    )
}

/// Makes a keystore: `public/ca.cert.pem` (one CA for identities and
/// permissions, also as `identity_ca.cert.pem` and `permissions_ca.cert.pem`),
/// `private/ca.key.pem`, and the signed governance `enclaves/governance.p7s`.
pub fn create_keystore(keystore: &Path) -> Result<()> {
    let (public, private, enclaves) = (keystore.join("public"), keystore.join("private"), keystore.join("enclaves"));
    if public.join("ca.cert.pem").exists() {
        return Err(cfg_err(format!("{}: a keystore is already there", keystore.display())));
    }
    for d in [&public, &private, &enclaves] {
        mkdir(d)?;
    }
    let ca = ["-keyout", "private/ca.key.pem", "-out", "public/ca.cert.pem", "-days", "36500"];
    openssl(&[&["req", "-x509"][..], &NEW_EC_KEY, &ca, &["-subj", "/O=crl/CN=crl keystore CA"]].concat(), keystore)?;
    for name in ["identity_ca.cert.pem", "permissions_ca.cert.pem"] {
        std::fs::copy(public.join("ca.cert.pem"), public.join(name)).map_err(|e| cfg_err(e.to_string()))?;
    }
    write(&enclaves.join("governance.xml"), &governance_xml())?;
    sign(keystore, "enclaves/governance.xml", "enclaves/governance.p7s")
}

fn sign(keystore: &Path, input: &str, output: &str) -> Result<()> {
    openssl(
        &[
            "smime",
            "-sign",
            "-text",
            "-in",
            input,
            "-out",
            output,
            "-signer",
            "public/ca.cert.pem",
            "-inkey",
            "private/ca.key.pem",
        ],
        keystore,
    )
}

/// Makes enclave `enclave` in `keystore`: a key and a certificate signed by
/// the keystore's CA (subject [`subject`]), the CA certificates, the
/// governance, and its permissions (everything but `denied`), signed.
pub fn create_enclave(keystore: &Path, enclave: &str, denied: &[String]) -> Result<PathBuf> {
    if !enclave.starts_with('/') || enclave.split('/').skip(1).any(|p| p.is_empty() || p == "..") {
        return Err(cfg_err(format!("enclave {enclave:?}: expected an absolute name like /crl/learner")));
    }
    if !keystore.join("public/ca.cert.pem").exists() {
        return Err(cfg_err(format!("{}: no keystore (crl security create-keystore)", keystore.display())));
    }
    let dir = enclave_dir(keystore, enclave);
    mkdir(&dir)?;
    let rel = |f: &str| dir.strip_prefix(keystore).expect("inside the keystore").join(f).display().to_string();
    let subj = format!("/O=crl/CN={}", common_name(enclave));
    let (key, req) = (rel("key.pem"), rel("req.pem"));
    openssl(&[&["req"][..], &NEW_EC_KEY, &["-keyout", &key, "-out", &req, "-subj", &subj]].concat(), keystore)?;
    let serial = format!("{}", rand_serial());
    openssl(
        &[
            "x509",
            "-req",
            "-in",
            &rel("req.pem"),
            "-CA",
            "public/ca.cert.pem",
            "-CAkey",
            "private/ca.key.pem",
            "-out",
            &rel("cert.pem"),
            "-days",
            "36500",
            "-set_serial",
            &serial,
        ],
        keystore,
    )?;
    let _ = std::fs::remove_file(dir.join("req.pem"));
    for (from, to) in [
        ("public/identity_ca.cert.pem", "identity_ca.cert.pem"),
        ("public/permissions_ca.cert.pem", "permissions_ca.cert.pem"),
        ("enclaves/governance.p7s", "governance.p7s"),
    ] {
        std::fs::copy(keystore.join(from), dir.join(to)).map_err(|e| cfg_err(format!("{from}: {e}")))?;
    }
    write(&dir.join("permissions.xml"), &permissions_xml(enclave, denied))?;
    sign(keystore, &rel("permissions.xml"), &rel("permissions.p7s"))?;
    check_enclave(&dir)?;
    Ok(dir)
}

/// A certificate serial number unique enough within one keystore.
fn rand_serial() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos()));
    h.finish() >> 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_owners_may_publish_the_protected_topics() {
        assert!(denied_topics("/crl/learner").iter().all(|t| t == "rt/crl/distiller/offline_actor"));
        let policy = denied_topics("/crl/policy");
        assert!(
            policy.contains(&"rt/crl/sim/action_batch".to_string())
                && !policy.contains(&"rt/crl/sim/action".to_string())
        );
        assert_eq!(denied_topics("/crl/recorder").len(), PROTECTED.len());
        let x = permissions_xml("/crl/recorder", &denied_topics("/crl/recorder"));
        assert!(x.contains("<deny_rule>") && x.contains("CN=crl.recorder,O=crl") && x.contains("rt/crl/sim/action<"));
        assert!(!permissions_xml("/crl/x", &[]).contains("deny_rule"));
    }
}
