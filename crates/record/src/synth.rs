//! Deterministic synthetic messages of every type `crl_msgs` knows, for the
//! reader-oracle tests, the crash test, `crl bag record-demo` and `crl bag bench`.
//!
//! Values come from a seeded ChaCha stream through a serde [`Deserializer`]
//! that fills any generated type field by field (random lengths, strings with
//! non-ASCII characters, full-range integers, finite floats), so a new `.msg`
//! file is covered without writing a generator for it. [`ALL`] lists every
//! type; a test checks it against `crl_msgs::ALL_TYPES`.

use crate::{Error, Result};
use crl_msgs::RosMessage;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::{self, DeserializeSeed, IntoDeserializer, SeqAccess, Visitor};

/// Fills serde types with seeded random values.
#[derive(Debug)]
pub struct RandomDeserializer<'r> {
    rng: &'r mut ChaCha8Rng,
    /// Sequences get 0..=max_seq_len elements.
    pub max_seq_len: usize,
}

/// The error of [`RandomDeserializer`] (only reached by types it cannot fill, e.g. enums).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SynthError(String);

impl de::Error for SynthError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        SynthError(msg.to_string())
    }
}

const CHARS: &[char] = &['a', 'b', 'q', 'z', 'A', 'Z', '0', '7', '_', '/', ' ', '-', 'é', 'ß', '→', '∑'];

impl<'r> RandomDeserializer<'r> {
    pub fn new(rng: &'r mut ChaCha8Rng, max_seq_len: usize) -> Self {
        Self { rng, max_seq_len }
    }
}

struct Elements<'a, 'r> {
    de: &'a mut RandomDeserializer<'r>,
    left: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_, '_> {
    type Error = SynthError;
    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, SynthError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(&mut *self.de).map(Some)
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.left)
    }
}

macro_rules! int {
    ($($m:ident $v:ident $t:ty),*) => {$(
        fn $m<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
            v.$v(self.rng.random::<$t>())
        }
    )*};
}

impl<'de> de::Deserializer<'de> for &mut RandomDeserializer<'_> {
    type Error = SynthError;

    fn deserialize_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, SynthError> {
        Err(SynthError("self-describing values are not supported".into()))
    }
    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        v.visit_bool(self.rng.random())
    }
    int!(deserialize_i8 visit_i8 i8, deserialize_i16 visit_i16 i16, deserialize_i32 visit_i32 i32,
         deserialize_i64 visit_i64 i64, deserialize_u8 visit_u8 u8, deserialize_u16 visit_u16 u16,
         deserialize_u32 visit_u32 u32, deserialize_u64 visit_u64 u64);
    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        // Multiples of 1/64: exact in f32, f64 and their shortest decimal forms.
        v.visit_f32(self.rng.random_range(-4096i32..4096) as f32 / 64.0)
    }
    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        v.visit_f64(self.rng.random_range(-1.0e3..1.0e3))
    }
    fn deserialize_char<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        v.visit_char(CHARS[self.rng.random_range(0..CHARS.len())])
    }
    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        self.deserialize_string(v)
    }
    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        let n = self.rng.random_range(0..=12);
        let s: String = (0..n).map(|_| CHARS[self.rng.random_range(0..CHARS.len())]).collect();
        v.visit_string(s)
    }
    fn deserialize_bytes<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        self.deserialize_byte_buf(v)
    }
    fn deserialize_byte_buf<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        let n = self.rng.random_range(0..=self.max_seq_len);
        let mut b = vec![0u8; n];
        self.rng.fill_bytes(&mut b);
        v.visit_byte_buf(b)
    }
    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        v.visit_some(self)
    }
    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        v.visit_unit()
    }
    fn deserialize_unit_struct<V: Visitor<'de>>(self, _n: &'static str, v: V) -> Result<V::Value, SynthError> {
        v.visit_unit()
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _n: &'static str, v: V) -> Result<V::Value, SynthError> {
        v.visit_newtype_struct(self)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        let left = self.rng.random_range(0..=self.max_seq_len);
        v.visit_seq(Elements { de: self, left })
    }
    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, SynthError> {
        v.visit_seq(Elements { de: self, left: len })
    }
    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        len: usize,
        v: V,
    ) -> Result<V::Value, SynthError> {
        self.deserialize_tuple(len, v)
    }
    fn deserialize_map<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, SynthError> {
        Err(SynthError("maps are not ROS types".into()))
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, SynthError> {
        v.visit_seq(Elements { de: self, left: fields.len() })
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _n: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, SynthError> {
        let i = self.rng.random_range(0..variants.len().max(1)) as u32;
        v.visit_enum(i.into_deserializer())
    }
    fn deserialize_identifier<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, SynthError> {
        Err(SynthError("identifiers are not ROS types".into()))
    }
    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, SynthError> {
        v.visit_unit()
    }
}

/// A random value of `T` from `rng`.
pub fn random<T: RosMessage>(rng: &mut ChaCha8Rng, max_seq_len: usize) -> Result<T> {
    T::deserialize(&mut RandomDeserializer::new(rng, max_seq_len))
        .map_err(|e| Error::Synth { type_name: T::TYPE_NAME.into(), what: e.0 })
}

/// One synthetic message: its type, CDR bytes and the value as JSON (the
/// field-by-field expectation the Python readers are compared against).
#[derive(Debug, Clone)]
pub struct Sample {
    pub type_name: &'static str,
    pub cdr: Vec<u8>,
    pub json: serde_json::Value,
}

fn sample<T: RosMessage>(rng: &mut ChaCha8Rng, max_seq_len: usize) -> Result<Sample> {
    let v: T = random(rng, max_seq_len)?;
    let cdr = crl_msgs::to_cdr(&v).map_err(|source| Error::Cdr {
        topic: String::new(),
        type_name: T::TYPE_NAME.into(),
        source,
    })?;
    Ok(Sample { type_name: T::TYPE_NAME, cdr, json: serde_json::to_value(&v)? })
}

/// A generator of one type's samples.
pub type SampleFn = fn(&mut ChaCha8Rng, usize) -> Result<Sample>;

macro_rules! all_types {
    ($($path:path),* $(,)?) => {
        /// Every generated type: (ROS 2 type name, generator).
        pub static ALL: &[(&str, SampleFn)] = &[$((<$path as RosMessage>::TYPE_NAME, sample::<$path>)),*];
    };
}

all_types!(
    crl_msgs::builtin_interfaces::msg::Duration,
    crl_msgs::builtin_interfaces::msg::Time,
    crl_msgs::geometry_msgs::msg::Point,
    crl_msgs::geometry_msgs::msg::Pose,
    crl_msgs::geometry_msgs::msg::PoseStamped,
    crl_msgs::geometry_msgs::msg::Quaternion,
    crl_msgs::geometry_msgs::msg::Vector3,
    crl_msgs::geometry_msgs::msg::Twist,
    crl_msgs::geometry_msgs::msg::TwistStamped,
    crl_msgs::geometry_msgs::msg::Transform,
    crl_msgs::geometry_msgs::msg::TransformStamped,
    crl_msgs::tf2_msgs::msg::TFMessage,
    crl_msgs::control_msgs::msg::GripperCommand,
    crl_msgs::control_msgs::action::GripperCommand_Goal,
    crl_msgs::control_msgs::action::GripperCommand_Result,
    crl_msgs::control_msgs::action::GripperCommand_Feedback,
    crl_msgs::rosgraph_msgs::msg::Clock,
    crl_msgs::sensor_msgs::msg::JointState,
    crl_msgs::sensor_msgs::msg::CompressedImage,
    crl_msgs::std_msgs::msg::Header,
    crl_msgs::crl_msgs::msg::Action,
    crl_msgs::crl_msgs::msg::ActionBatch,
    crl_msgs::crl_msgs::msg::BulkChunk,
    crl_msgs::crl_msgs::msg::BulkRequest,
    crl_msgs::crl_msgs::msg::Observation,
    crl_msgs::crl_msgs::msg::ObservationBatch,
    crl_msgs::crl_msgs::msg::PolicyInfo,
    crl_msgs::crl_msgs::msg::Progress,
    crl_msgs::crl_msgs::msg::Results,
    crl_msgs::crl_msgs::msg::NodeEvent,
    crl_msgs::crl_msgs::srv::Act_Request,
    crl_msgs::crl_msgs::srv::Act_Response,
    crl_msgs::crl_msgs::srv::Distill_Request,
    crl_msgs::crl_msgs::srv::Distill_Response,
    crl_msgs::crl_msgs::srv::Engage_Request,
    crl_msgs::crl_msgs::srv::Engage_Response,
    crl_msgs::crl_msgs::srv::Reset_Request,
    crl_msgs::crl_msgs::srv::Reset_Response,
    crl_msgs::crl_msgs::srv::ResetBatch_Request,
    crl_msgs::crl_msgs::srv::ResetBatch_Response,
    crl_msgs::crl_msgs::srv::SwitchTask_Request,
    crl_msgs::crl_msgs::srv::SwitchTask_Response,
    crl_msgs::crl_msgs::action::TrainTask_Goal,
    crl_msgs::crl_msgs::action::TrainTask_Result,
    crl_msgs::crl_msgs::action::TrainTask_Feedback,
    crl_msgs::lifecycle_msgs::msg::State,
    crl_msgs::lifecycle_msgs::msg::Transition,
    crl_msgs::lifecycle_msgs::msg::TransitionDescription,
    crl_msgs::lifecycle_msgs::msg::TransitionEvent,
    crl_msgs::lifecycle_msgs::srv::ChangeState_Request,
    crl_msgs::lifecycle_msgs::srv::ChangeState_Response,
    crl_msgs::lifecycle_msgs::srv::GetState_Request,
    crl_msgs::lifecycle_msgs::srv::GetState_Response,
    crl_msgs::lifecycle_msgs::srv::GetAvailableStates_Request,
    crl_msgs::lifecycle_msgs::srv::GetAvailableStates_Response,
    crl_msgs::lifecycle_msgs::srv::GetAvailableTransitions_Request,
    crl_msgs::lifecycle_msgs::srv::GetAvailableTransitions_Response,
    crl_msgs::rcl_interfaces::msg::FloatingPointRange,
    crl_msgs::rcl_interfaces::msg::IntegerRange,
    crl_msgs::rcl_interfaces::msg::ListParametersResult,
    crl_msgs::rcl_interfaces::msg::Parameter,
    crl_msgs::rcl_interfaces::msg::ParameterDescriptor,
    crl_msgs::rcl_interfaces::msg::ParameterEvent,
    crl_msgs::rcl_interfaces::msg::ParameterType,
    crl_msgs::rcl_interfaces::msg::ParameterValue,
    crl_msgs::rcl_interfaces::msg::SetParametersResult,
    crl_msgs::rcl_interfaces::srv::DescribeParameters_Request,
    crl_msgs::rcl_interfaces::srv::DescribeParameters_Response,
    crl_msgs::rcl_interfaces::srv::GetParameterTypes_Request,
    crl_msgs::rcl_interfaces::srv::GetParameterTypes_Response,
    crl_msgs::rcl_interfaces::srv::GetParameters_Request,
    crl_msgs::rcl_interfaces::srv::GetParameters_Response,
    crl_msgs::rcl_interfaces::srv::ListParameters_Request,
    crl_msgs::rcl_interfaces::srv::ListParameters_Response,
    crl_msgs::rcl_interfaces::srv::SetParameters_Request,
    crl_msgs::rcl_interfaces::srv::SetParameters_Response,
    crl_msgs::rcl_interfaces::srv::SetParametersAtomically_Request,
    crl_msgs::rcl_interfaces::srv::SetParametersAtomically_Response,
    crl_msgs::rosbag2_interfaces::srv::IsPaused_Request,
    crl_msgs::rosbag2_interfaces::srv::IsPaused_Response,
    crl_msgs::rosbag2_interfaces::srv::Pause_Request,
    crl_msgs::rosbag2_interfaces::srv::Pause_Response,
    crl_msgs::rosbag2_interfaces::srv::Resume_Request,
    crl_msgs::rosbag2_interfaces::srv::Resume_Response,
    crl_msgs::rosbag2_interfaces::srv::Snapshot_Request,
    crl_msgs::rosbag2_interfaces::srv::Snapshot_Response,
    crl_msgs::rosbag2_interfaces::srv::SplitBagfile_Request,
    crl_msgs::rosbag2_interfaces::srv::SplitBagfile_Response,
    crl_msgs::rosbag2_interfaces::srv::TogglePaused_Request,
    crl_msgs::rosbag2_interfaces::srv::TogglePaused_Response,
);

/// The topic the synthetic stream uses for a type: `/crl/synth/<pkg>/<kind>/<Type>`.
pub fn topic_for(type_name: &str) -> String {
    format!("/crl/synth/{type_name}")
}

/// One message of a synthetic stream.
#[derive(Debug, Clone)]
pub struct StreamItem {
    pub topic: String,
    pub sample: Sample,
}

/// An endless, deterministic stream cycling through every type in [`ALL`]:
/// item `i` is a sample of `ALL[i % ALL.len()]`, drawn from one ChaCha stream
/// seeded with `seed`. `max_seq_len` bounds every sequence.
#[derive(Debug)]
pub struct Stream {
    rng: ChaCha8Rng,
    next: usize,
    max_seq_len: usize,
}

impl Stream {
    pub fn new(seed: u64, max_seq_len: usize) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed), next: 0, max_seq_len }
    }
    /// The next item.
    pub fn next_item(&mut self) -> Result<StreamItem> {
        let (name, f) = ALL[self.next % ALL.len()];
        self.next += 1;
        let sample = f(&mut self.rng, self.max_seq_len)?;
        Ok(StreamItem { topic: topic_for(name), sample })
    }
}
