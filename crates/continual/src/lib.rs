//! Continual reinforcement learning on top of the RL core: Reset & Distill
//! (R&D) and the paper's baselines (fine-tuning, EWC, P&C, ClonEx / BC, with
//! CReLU and InFeR as network options), the paper's metrics, and the
//! in-process sequence runner and two-task study that the node graph reuses.
//!
//! | module | what it holds |
//! |---|---|
//! | `config` | [`SequenceConfig`]: sequence, method, algorithm, budgets, each method's hyperparameters |
//! | `kl` | KL between diagonal Gaussians (before the tanh), forward and reverse, with gradients |
//! | `expert_buffer` | per-task states with Gaussian targets, sampled uniformly over tasks |
//! | `distill` | R&D's distiller: offline multi-head actor, forward KL + BC reverse KL |
//! | `regularizers` | BC term (ClonEx, BC), EWC penalty, Fisher estimates |
//! | `pandc` | Progress & Compress: knowledge base, lateral input, compression |
//! | `learner` | SAC or PPO behind one type, state collection |
//! | `metrics` | R, negative transfer, forgetting, average success, forward transfer |
//! | `tasks` | [`TaskSet`]: Meta-World, and the built-in toy tasks |
//! | `runner` | [`run_sequence`]: results directory, checkpoints per task, resume |
//! | `study` | the two-task study (the paper's Figure 2) |

pub mod checkpoint;
pub mod config;
pub mod distill;
pub mod error;
pub mod experiment;
pub mod expert_buffer;
pub mod kl;
pub mod learner;
pub mod method;
pub mod metrics;
pub mod pandc;
pub mod regularizers;
pub mod results;
pub mod runner;
pub mod seeds;
pub mod store;
pub mod study;
pub mod tasks;

pub use config::{
    task_index, Algo, ClonexConfig, EwcConfig, InferOutputs, Method, NetworkOption, PandcConfig, PandcLateral,
    PpoFisher, SequenceConfig,
};
pub use distill::{DistillConfig, DistillData, Distiller};
pub use error::{Error, Result};
pub use expert_buffer::ExpertBuffer;
pub use method::MethodState;
pub use metrics::{SuccessMatrix, Summary};
pub use results::RunReport;
pub use runner::{run_sequence, Progress, ProgressFn, RunOptions};
pub use tasks::{MetaWorldEnv, MetaWorldTasks, TaskSet, ToyTasks};
