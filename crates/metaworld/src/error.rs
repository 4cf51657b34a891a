use std::path::PathBuf;

/// Errors of the Meta-World environments.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("unknown task {name:?}; known tasks: {}", known.join(", "))]
    UnknownTask { name: String, known: Vec<&'static str> },
    #[error("unknown task set {name:?}; known sets: {}", known.join(", "))]
    UnknownSet { name: String, known: Vec<&'static str> },
    #[error(
        "Meta-World assets not found at {path} ({why}). Fetch them with `scripts/setup.sh assets` \
         (it unpacks metaworld/assets/ from the metaworld==3.1.1 wheel on PyPI), or point \
         CRL_METAWORLD_ASSETS at an existing copy of that folder"
    )]
    MissingAssets { path: PathBuf, why: String },
    #[error("MuJoCo: {0}")]
    Mujoco(#[from] mujoco::Error),
    #[error("action must have 4 values (dx, dy, dz, gripper), got {0}")]
    ActionLength(usize),
    #[error("action {index} is {value}: NaN/inf actions are rejected, the state is unchanged")]
    NonFiniteAction { index: usize, value: f64 },
    #[error("episode is over after {0} steps: call reset() first")]
    EpisodeOver(usize),
    #[error("step() before the first reset()")]
    NotReset,
    #[error("task {task}: goal vector must have {expected} values, got {got}")]
    GoalLength { task: &'static str, expected: usize, got: usize },
    #[error("task {task}: goal vector {rand_vec:?} is outside the task's reset space or rejected by it ({why})")]
    BadGoal { task: &'static str, rand_vec: Vec<f64>, why: String },
    #[error(
        "no MT50 goal for task {task:?} with seed {seed}: the shipped table (crates/metaworld/data/mt50_goals.json) \
         covers seeds {lo}-{hi}; regenerate it for more with `tests/python/mw_oracle.py mt50-goals --seeds LO-HI`"
    )]
    NoGoal { task: String, seed: u64, lo: u64, hi: u64 },
    #[error("the MT50 goal table does not parse: {0}")]
    GoalTable(String),
    #[error("task {task}: unknown state field {field:?}")]
    UnknownStateField { task: &'static str, field: String },
    #[error("state field {field}: expected {expected} values, got {got}")]
    StateLength { field: String, expected: usize, got: usize },
}

pub type Result<T> = std::result::Result<T, Error>;
