//! `crl experiment --emit slurm` on a real, single-node Slurm cluster started
//! inside the test (Debian's slurmctld, slurmd and munge, installed by
//! `scripts/setup.sh all`; own key, socket, ports, state and spool folders in
//! a temporary directory). Checks that every run completes, that the
//! aggregate equals a local `crl experiment` of the same spec, that a second
//! submission ends every finished run at once, and that a run cancelled
//! mid-way (`scancel`) resumes from its checkpoint to the bits of an
//! uninterrupted run.
mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

use common::{json, text};

fn toy_spec() -> PathBuf {
    common::spec("toy.yaml")
}

/// The programs the cluster needs, each on PATH or in /usr/sbin.
fn program(name: &str) -> PathBuf {
    for dir in std::env::var("PATH").unwrap_or_default().split(':').chain(["/usr/sbin", "/sbin"]) {
        let p = Path::new(dir).join(name);
        if p.is_file() {
            return p;
        }
    }
    panic!("{name} not found: this test needs Slurm and munge (Debian's slurmctld, slurmd, slurm-client, munge; `scripts/setup.sh all` installs them)");
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn stdout_of(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(o.status.success(), "{cmd:?}: {}", text(&o));
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

/// munged + slurmctld + slurmd on this host, stopped on drop.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
    daemons: Vec<Child>,
}

impl Cluster {
    fn start() -> Cluster {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let key: Vec<u8> = (0..1024).map(|_| rand::random::<u8>()).collect();
        std::fs::write(d.join("munge.key"), key).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(d.join("munge.key"), std::fs::Permissions::from_mode(0o600)).unwrap();
        let socket = d.join("munge.sock");
        let mut daemons = Vec::new();
        let log = |name: &str| std::fs::File::create(d.join(name)).unwrap();
        daemons.push(
            Command::new(program("munged"))
                .args(["-F", "-f"])
                .arg(format!("--socket={}", socket.display()))
                .arg(format!("--key-file={}", d.join("munge.key").display()))
                .arg(format!("--log-file={}", d.join("munged.log").display()))
                .arg(format!("--pid-file={}", d.join("munged.pid").display()))
                .arg(format!("--seed-file={}", d.join("munged.seed").display()))
                .stdout(log("munged.out"))
                .stderr(log("munged.err"))
                .spawn()
                .expect("munged"),
        );
        let t0 = Instant::now();
        while !socket.exists() {
            assert!(t0.elapsed() < Duration::from_secs(20), "munged did not start: {}", dump(d, "munged.err"));
            std::thread::sleep(Duration::from_millis(50));
        }
        let host = stdout_of(Command::new("hostname").arg("-s"));
        let user = stdout_of(Command::new("id").arg("-un"));
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        for sub in ["state", "spool"] {
            std::fs::create_dir_all(d.join(sub)).unwrap();
        }
        let p = |x: &str| d.join(x).display().to_string();
        let conf = d.join("slurm.conf");
        std::fs::write(
            &conf,
            format!(
                "ClusterName=crltest\nSlurmctldHost={host}(127.0.0.1)\nSlurmUser={user}\nSlurmdUser={user}\n\
                 AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={sock}\n\
                 SlurmctldPort={p1}\nSlurmdPort={p2}\nStateSaveLocation={state}\nSlurmdSpoolDir={spool}\n\
                 SlurmctldPidFile={cpid}\nSlurmdPidFile={dpid}\nSlurmctldLogFile={clog}\nSlurmdLogFile={dlog}\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nSelectType=select/cons_tres\n\
                 SelectTypeParameters=CR_CPU\nSchedulerType=sched/backfill\nReturnToService=2\nMpiDefault=none\n\
                 JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
                 NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory=1000 State=UNKNOWN\n\
                 PartitionName=crl Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
                sock = socket.display(),
                p1 = free_port(),
                p2 = free_port(),
                state = p("state"),
                spool = p("spool"),
                cpid = p("slurmctld.pid"),
                dpid = p("slurmd.pid"),
                clog = p("slurmctld.log"),
                dlog = p("slurmd.log"),
            ),
        )
        .unwrap();
        for (prog, extra) in [("slurmctld", &["-i"][..]), ("slurmd", &[][..])] {
            daemons.push(
                Command::new(program(prog))
                    .arg("-D")
                    .args(extra)
                    .arg("-f")
                    .arg(&conf)
                    .env("SLURM_CONF", &conf)
                    .stdout(log(&format!("{prog}.out")))
                    .stderr(log(&format!("{prog}.err")))
                    .spawn()
                    .unwrap_or_else(|e| panic!("{prog}: {e}")),
            );
            std::thread::sleep(Duration::from_millis(500));
        }
        let c = Cluster { dir, conf, daemons };
        let t0 = Instant::now();
        loop {
            let o = c.client("sinfo").args(["-h", "-o", "%T"]).output().unwrap();
            if String::from_utf8_lossy(&o.stdout).trim() == "idle" {
                break;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "the Slurm node did not come up: {}\n{}\n{}",
                text(&o),
                dump(c.dir.path(), "slurmctld.log"),
                dump(c.dir.path(), "slurmd.log")
            );
            std::thread::sleep(Duration::from_millis(300));
        }
        c
    }

    fn client(&self, prog: &str) -> Command {
        let mut c = Command::new(program(prog));
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// Runs `submit.sh`; returns the array job ids and the aggregation's.
    fn submit(&self, script: &Path) -> (Vec<String>, String) {
        let mut c = Command::new("bash");
        c.arg(script).env("SLURM_CONF", &self.conf);
        // sbatch and friends from /usr/bin; the daemons' folder too, for good measure.
        c.env("PATH", format!("{}:/usr/sbin", std::env::var("PATH").unwrap_or_default()));
        let out = stdout_of(&mut c);
        let arrays = out
            .lines()
            .filter(|l| l.starts_with("stage "))
            .map(|l| l.split("array job ").nth(1).unwrap().split(' ').next().unwrap().to_string())
            .collect();
        let agg = out.lines().find_map(|l| l.strip_prefix("aggregate: job ")).expect(&out).trim().to_string();
        (arrays, agg)
    }

    fn wait_idle(&self, what: &str) {
        let t0 = Instant::now();
        loop {
            let q = stdout_of(self.client("squeue").args(["-h", "-o", "%i %T %r"]));
            if q.is_empty() {
                return;
            }
            assert!(t0.elapsed() < Duration::from_secs(300), "{what}: jobs still queued after 300 s:\n{q}");
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    /// `JobState` of every task of a job (finished jobs stay known for MinJobAge, 300 s).
    fn states(&self, job: &str) -> Vec<String> {
        let o = stdout_of(self.client("scontrol").args(["show", "job", "-o", job]));
        o.lines()
            .filter_map(|l| l.split_whitespace().find_map(|w| w.strip_prefix("JobState=")).map(str::to_string))
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for d in self.daemons.iter_mut().rev() {
            let _ = d.kill();
            let _ = d.wait();
        }
    }
}

fn dump(d: &Path, f: &str) -> String {
    format!("--- {f}:\n{}", std::fs::read_to_string(d.join(f)).unwrap_or_default())
}

/// `crl experiment SPEC ...`, which must succeed.
fn experiment(spec: &Path, runs: &Path, results: &Path, extra: &[&str]) -> Output {
    let o = common::experiment(spec, runs, results, extra);
    assert!(o.status.success(), "{}", text(&o));
    o
}

/// The Slurm job scripts of SPEC; returns `submit.sh`.
fn emit(spec: &Path, runs: &Path, results: &Path) -> PathBuf {
    let o = experiment(spec, runs, results, &["--emit", "slurm", "--jobs", "2"]);
    assert!(text(&o).contains("submit with:"), "{}", text(&o));
    runs.join("slurm/submit.sh")
}

/// SPEC run here, 2 at a time.
fn local(spec: &Path, runs: &Path, results: &Path) {
    experiment(spec, runs, results, &["--jobs", "2"]);
}

fn logs(runs: &Path) -> String {
    let mut all = String::new();
    for e in std::fs::read_dir(runs.join("slurm/logs")).unwrap() {
        let p = e.unwrap().path();
        all.push_str(&format!("--- {}\n{}", p.display(), std::fs::read_to_string(&p).unwrap_or_default()));
    }
    all
}

#[test]
fn experiment_on_a_slurm_cluster_equals_a_local_one_and_resumes() {
    let cluster = Cluster::start();
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();

    // 1. The toy experiment (4 runs) as one array job + the aggregation.
    let submit = emit(&toy_spec(), &t.join("runs"), &t.join("results"));
    assert_eq!(std::fs::read_to_string(t.join("runs/slurm/stage-0.runs")).unwrap().lines().count(), 4);
    let (arrays, agg) = cluster.submit(&submit);
    assert_eq!(arrays.len(), 1);
    cluster.wait_idle("toy experiment");
    let states = cluster.states(&arrays[0]);
    assert!(states.len() == 4 && states.iter().all(|s| s == "COMPLETED"), "{states:?}\n{}", logs(&t.join("runs")));
    assert_eq!(cluster.states(&agg), vec!["COMPLETED"], "{}", logs(&t.join("runs")));
    local(&toy_spec(), &t.join("local_runs"), &t.join("local_results"));
    let agg_slurm = json(&t.join("results/aggregate.json"));
    assert_eq!(agg_slurm, json(&t.join("local_results/aggregate.json")), "Slurm and local aggregates differ");
    for id in ["rnd_s1", "rnd_s2", "finetune_s1", "finetune_s2"] {
        let read = |root: &str| std::fs::read_to_string(t.join(root).join(id).join("eval.jsonl")).unwrap();
        assert_eq!(read("runs"), read("local_runs"), "{id}: evaluations differ");
    }

    // 2. Submitting again: every run is already finished, the results stay.
    let (arrays, _) = cluster.submit(&submit);
    cluster.wait_idle("second submission");
    assert!(cluster.states(&arrays[0]).iter().all(|s| s == "COMPLETED"));
    let l = logs(&t.join("runs"));
    assert_eq!(l.matches("already finished").count(), 4, "{l}");
    assert_eq!(json(&t.join("results/aggregate.json")), agg_slurm);

    // 3. A run cancelled mid-way resumes from its checkpoint on resubmission.
    let spec = t.join("long.yaml");
    let toy = std::fs::read_to_string(toy_spec()).unwrap();
    let long = toy
        .replace("name: toy-exp", "name: toy-long")
        .replace("seeds: [1, 2]", "seeds: [1]")
        .replace("steps_per_task: 3000", "steps_per_task: 20000")
        .replace("eval_every_steps: 500", "eval_every_steps: 2000");
    assert_ne!(long, toy);
    std::fs::write(&spec, long).unwrap();
    let submit = emit(&spec, &t.join("long_runs"), &t.join("long_results"));
    let (arrays, _) = cluster.submit(&submit);
    let evals = t.join("long_runs/rnd_s1/eval.jsonl");
    let t0 = Instant::now();
    while std::fs::read_to_string(&evals).map_or(0, |s| s.lines().count()) < 3 {
        assert!(t0.elapsed() < Duration::from_secs(120), "rnd_s1 made no progress: {}", logs(&t.join("long_runs")));
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = Command::new(program("scancel")).arg(&arrays[0]).env("SLURM_CONF", &cluster.conf).status().unwrap();
    assert!(status.success());
    cluster.wait_idle("cancelled experiment");
    let done_before = std::fs::read_to_string(&evals).unwrap().lines().count();
    assert!(
        !t.join("long_runs/rnd_s1/R.json").exists(),
        "rnd_s1 finished before it was cancelled ({done_before} evaluations): make the run longer"
    );
    let (arrays, _) = cluster.submit(&submit);
    cluster.wait_idle("resubmitted experiment");
    assert!(cluster.states(&arrays[0]).iter().all(|s| s == "COMPLETED"), "{}", logs(&t.join("long_runs")));
    local(&spec, &t.join("long_local_runs"), &t.join("long_local_results"));
    for id in ["rnd_s1", "finetune_s1"] {
        let read = |root: &str| std::fs::read_to_string(t.join(root).join(id).join("eval.jsonl")).unwrap();
        assert_eq!(read("long_runs"), read("long_local_runs"), "{id}: resumed run differs from an uninterrupted one");
    }
    assert_eq!(json(&t.join("long_results/aggregate.json")), json(&t.join("long_local_results/aggregate.json")));
    drop(cluster);
}

/// The two-task study's plan: its pairs wait for their from-scratch runs, so
/// they go in a second array job that depends on the first (no cluster needed).
#[test]
fn study_pairs_are_a_second_stage() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let spec = t.join("s.yaml");
    std::fs::write(&spec, "name: s\nseeds: [0, 1]\nstudy:\n  algo: ppo\n").unwrap();
    let submit = emit(&spec, &t.join("r"), &t.join("o"));
    let stage = |k: usize| std::fs::read_to_string(t.join(format!("r/slurm/stage-{k}.runs"))).unwrap();
    let (s0, s1) = (stage(0), stage(1));
    // 24 tasks from scratch + 64 pairs, per seed.
    assert_eq!((s0.lines().count(), s1.lines().count()), (48, 128));
    assert!(s0.lines().all(|l| l.starts_with("scratch/")) && s1.lines().all(|l| l.starts_with("pair/")));
    assert!(!t.join("r/slurm/stage-2.runs").exists());
    let script = std::fs::read_to_string(submit).unwrap();
    assert!(script.contains("--array=0-47%2") && script.contains("--array=0-127%2"), "{script}");
    assert!(script.contains("--dependency=afterok:$j") && script.contains("--dependency=afterany:$j"), "{script}");
    // The job scripts are valid shell.
    for f in ["submit.sh", "run.sbatch", "aggregate.sbatch"] {
        let o = Command::new("bash").arg("-n").arg(t.join("r/slurm").join(f)).output().unwrap();
        assert!(o.status.success(), "{f}: {}", text(&o));
    }
}
