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
        }
    }
}
