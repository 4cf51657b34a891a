//! RL core of the project: SAC and PPO with the paper's code defaults on
//! hand-written fused CPU networks (candle stays as the reference/GPU path),
//! a columnar replay buffer, evaluation, safetensors weights and resumable
//! checkpoints. Environment-agnostic: anything implementing [`Env`] trains.

pub mod actor;
pub mod agent;
pub mod buffer;
pub mod candle_ppo;
pub mod candle_ref;
pub mod candle_sac;
pub mod checkpoint;
pub mod env;
pub mod error;
pub mod eval;
pub mod linalg;
pub mod math;
pub mod nn;
pub mod optim;
pub mod policy;
pub mod ppo;
pub mod rollout;
pub mod sac;
pub mod train;
pub mod weights;

pub use actor::{Actor, ActorSpec, Sampled};
pub use agent::{Agent, Metrics, RngState, Transition};
pub use buffer::{Batch, ReplayBuffer, Rollout};
pub use env::{Env, EnvError, Envs, PointMass, PointMassConfig, Step, VecEnv};
pub use error::{Result, RlError};
pub use eval::{evaluate, evaluate_all, evaluate_vec, EvalResult};
pub use nn::{Activation, InitScheme, LayerNormMode, Mlp, MlpConfig, ParamSpec, Tape};
pub use optim::{Adam, AdamConfig, Group, Heads};
pub use policy::{
    indep_gaussian_head_ranges, policy_from_safetensors, ActorLateral, GaussianPolicy, IndepGaussian,
    PolicyRegularizer, Squash,
};
pub use ppo::{AdvNorm, LogStdMode, Ppo, PpoConfig, SurrogateStats, ValueLoss, ValueTarget};
pub use sac::{Sac, SacConfig, SacStats};
pub use train::{
    build_agent, train, train_agent, train_agent_with, train_with, AlgoConfig, TrainHooks, TrainOptions, TrainSummary,
    POLICY_FILE,
};
pub use weights::NetPart;
