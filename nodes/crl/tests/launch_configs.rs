//! Launch configs are validated before anything starts: every shipped config and
//! every `valid-*` case passes; every `invalid-*` case fails naming its field.
use std::path::PathBuf;
use std::process::Command;

fn check(path: &PathBuf) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_crl")).arg("check-config").arg(path).output().expect("run crl");
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

fn yamls(dir: &str) -> Vec<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&root)
        .expect("dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    v.sort();
    v
}

#[test]
fn shipped_configs_are_valid() {
    let files = yamls("../../launch_configs");
    assert!(files.len() >= 16, "expected the paper's sequences x methods, found {}", files.len());
    for f in files {
        let (ok, text) = check(&f);
        assert!(ok, "{}: {text}", f.display());
    }
}

/// Every row of the paper's Table 1 has a config, on every sequence and
/// with every algorithm the paper runs it with: fine-tuning, EWC, P&C (SAC
/// only), ClonEx (PPO: BC), ClonEx + CReLU, ClonEx + InFeR, R&D.
#[test]
fn every_table1_row_has_a_config() {
    let rows: [(&str, &[&str]); 7] = [
        ("finetune", &["sac", "ppo"]),
        ("ewc", &["sac", "ppo"]),
        ("pandc", &["sac"]),
        ("clonex|bc", &["sac", "ppo"]),
        ("clonex|bc_crelu", &["sac", "ppo"]),
        ("clonex|bc_infer", &["sac", "ppo"]),
        ("rnd", &["sac", "ppo"]),
    ];
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../launch_configs");
    for seq in ["easy", "hard", "random"] {
        for (row, algos) in rows {
            for algo in algos {
                // ClonEx's exploration is SAC-only: its PPO row is BC.
                let method =
                    if *algo == "sac" { row.replace("clonex|bc", "clonex") } else { row.replace("clonex|bc", "bc") };
                let f = dir.join(format!("{seq}_{method}_{algo}.yaml"));
                let text = std::fs::read_to_string(&f).unwrap_or_else(|_| panic!("missing {}", f.display()));
                let net = method.split('_').nth(1);
                assert_eq!(
                    net.is_some_and(|n| text.contains(&format!("network: [{n}]"))),
                    net.is_some(),
                    "{}",
                    f.display()
                );
                assert!(
                    text.contains(&format!("set: {seq}\n")) && text.contains(&format!("algo: {algo}\n")),
                    "{}",
                    f.display()
                );
            }
        }
    }
}

#[test]
fn invalid_cases_name_the_bad_field() {
    let expect = [
        ("invalid-unknown-task.yaml", "tasks[0]: unknown task \"push-the-moon\""),
        ("invalid-empty-sequence.yaml", "tasks: the sequence is empty"),
        ("invalid-unknown-method.yaml", "method: unknown value \"magic\""),
        ("invalid-zero-budget.yaml", "steps_per_task: must be positive"),
        ("invalid-unknown-field.yaml", "unknown field `step_per_task`"),
        ("invalid-unknown-set.yaml", "set: unknown task set \"medium\""),
    ];
    let mut seen = Vec::new();
    for f in yamls("tests/configs") {
        let name = f.file_name().expect("name").to_string_lossy().to_string();
        let (ok, text) = check(&f);
        if name.starts_with("valid-") {
            assert!(ok, "{name}: {text}");
        } else {
            assert!(!ok, "{name} was accepted");
            let (_, want) =
                expect.iter().find(|(n, _)| *n == name).unwrap_or_else(|| panic!("no expectation for {name}"));
            assert!(text.contains(want), "{name}: expected {want:?} in {text}");
            seen.push(name);
        }
    }
    // Every expected case has its file (none silently skipped).
    for (n, _) in expect {
        assert!(seen.iter().any(|s| s == n), "invalid case {n} has no file in tests/configs");
    }
}
