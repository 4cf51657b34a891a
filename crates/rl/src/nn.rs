//! A multi-layer perceptron with a hand-written, fused forward and backward
//! pass over flat f32 parameter vectors.
//!
//! Why not candle's autograd: on this CPU most of candle's time goes to
//! allocation, broadcasting and elementwise kernels outside matmul (FACTS.md
//! section 5). Here every parameter of a network lives in one `Vec<f32>`
//! (so Adam, Polyak averaging and safetensors export are single loops), the
//! spec ([`Mlp`]) is separate from the values (so a target network is just a
//! second vector), and activations live in a reusable [`Tape`].
//! The backward pass is checked against finite differences and against
//! candle's autograd in the tests.

use serde::{Deserialize, Serialize};

use crate::linalg::{add_bias, add_col_sums, matmul, resize};

/// Hidden-layer nonlinearity.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// max(x, 0).
    Relu,
    /// tanh(x).
    Tanh,
    /// max(x, 0.01 x).
    LeakyRelu,
    /// Concatenated ReLU: `[relu(x), relu(-x)]`. The linear layer in front is
    /// half as wide so the layer's output width is the configured width.
    CRelu,
}

/// Where hidden layers get a (learned-affine) layer norm, applied between the
/// linear map and the activation.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LayerNormMode {
    /// No layer norm.
    None,
    /// After the first hidden layer only (Continual World's SAC).
    First,
    /// After every hidden layer.
    All,
}

/// Shape of an MLP trunk (everything between input and output head).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MlpConfig {
    /// Output width of each hidden layer.
    pub hidden: Vec<usize>,
    /// Hidden nonlinearity.
    pub activation: Activation,
    /// Layer norm placement.
    pub layer_norm: LayerNormMode,
    /// Number of InFeR auxiliary linear heads on the last hidden layer (0 = off).
    pub infer_heads: usize,
}

impl MlpConfig {
    /// `hidden` widths with ReLU, no layer norm, no InFeR.
    pub fn relu(hidden: &[usize]) -> Self {
        Self { hidden: hidden.to_vec(), activation: Activation::Relu, layer_norm: LayerNormMode::None, infer_heads: 0 }
    }
    /// `hidden` widths with tanh, no layer norm, no InFeR.
    pub fn tanh(hidden: &[usize]) -> Self {
        Self { activation: Activation::Tanh, ..Self::relu(hidden) }
    }
}

/// How [`Mlp::init_with`] draws the initial weights (biases are zero except
/// for `TorchDefault`).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum InitScheme {
    /// PyTorch `nn.Linear`'s default: weights and biases U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
    TorchDefault,
    /// Xavier (Glorot) uniform, U(-b, b) with b = sqrt(6 / (fan_in + fan_out)); zero biases
    /// (garage's policies and value functions).
    XavierUniform,
    /// Xavier normal, N(0, 2 / (fan_in + fan_out)); zero biases (garage's MLPModule default:
    /// the paper's SAC critics).
    XavierNormal,
}

/// One named parameter tensor inside a flat parameter vector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamSpec {
    /// Tensor name (e.g. `l0.w`).
    pub name: String,
    /// Shape (row-major).
    pub shape: Vec<usize>,
    /// Offset into the flat vector.
    pub offset: usize,
}

impl ParamSpec {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    /// True for a zero-sized tensor.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[derive(Clone, Debug)]
struct Layer {
    in_dim: usize,
    /// Width of the linear map (half the output width for CReLU).
    lin: usize,
    /// Output width after the activation.
    out: usize,
    w: usize,
    b: usize,
    /// (gain, bias) offsets when this layer has layer norm.
    ln: Option<(usize, usize)>,
}

/// An MLP spec: input -> hidden layers -> `n_heads` linear output heads of
/// `out_dim` each (one is used per forward), plus optional InFeR heads.
/// Weights are stored `[in, out]` so the forward is `x · W`.
#[derive(Clone, Debug)]
pub struct Mlp {
    cfg: MlpConfig,
    in_dim: usize,
    out_dim: usize,
    n_heads: usize,
    layers: Vec<Layer>,
    head_w: usize,
    head_b: usize,
    aux: Option<(usize, usize)>,
    specs: Vec<ParamSpec>,
    n_params: usize,
}

/// Activations of one forward pass, kept for the backward pass. Reused across
/// calls so the steady state allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    batch: usize,
    head: usize,
    /// xs[l]: input of layer l; xs[L]: last hidden features.
    xs: Vec<Vec<f32>>,
    /// Pre-activation (after layer norm) of each hidden layer.
    us: Vec<Vec<f32>>,
    xhat: Vec<Vec<f32>>,
    rstd: Vec<Vec<f32>>,
    /// Head output, `[batch × out_dim]`.
    pub out: Vec<f32>,
    /// InFeR head output, `[batch × infer_heads]`.
    pub aux: Vec<f32>,
    g1: Vec<f32>,
    g2: Vec<f32>,
}

impl Tape {
    /// The last hidden features, `[batch × last_width]`.
    pub fn features(&self) -> &[f32] {
        self.xs.last().map(|v| v.as_slice()).unwrap_or(&[])
    }
    /// Output of hidden layer `l` (after its activation), `[batch × width_l]`.
    pub fn hidden(&self, l: usize) -> &[f32] {
        &self.xs[l + 1]
    }
    /// Batch size of the last forward.
    pub fn batch(&self) -> usize {
        self.batch
    }
}

const LN_EPS: f32 = 1e-5;

impl Mlp {
    /// Builds the spec. CReLU needs even hidden widths.
    pub fn new(in_dim: usize, out_dim: usize, n_heads: usize, cfg: &MlpConfig) -> crate::Result<Self> {
        if n_heads == 0 || in_dim == 0 || out_dim == 0 {
            return Err(crate::RlError::Config("mlp: in_dim, out_dim and n_heads must be > 0".into()));
        }
        let mut specs = Vec::new();
        let mut off = 0usize;
        let mut push = |name: String, shape: Vec<usize>, specs: &mut Vec<ParamSpec>| {
            let o = off;
            off += shape.iter().product::<usize>();
            specs.push(ParamSpec { name, shape, offset: o });
            o
        };
        let mut layers = Vec::new();
        let mut d = in_dim;
        for (i, &h) in cfg.hidden.iter().enumerate() {
            if h == 0 || (cfg.activation == Activation::CRelu && h % 2 != 0) {
                return Err(crate::RlError::Config(format!("mlp: hidden width {h} invalid for {:?}", cfg.activation)));
            }
            let lin = if cfg.activation == Activation::CRelu { h / 2 } else { h };
            let w = push(format!("l{i}.w"), vec![d, lin], &mut specs);
            let b = push(format!("l{i}.b"), vec![lin], &mut specs);
            let has_ln = match cfg.layer_norm {
                LayerNormMode::None => false,
                LayerNormMode::First => i == 0,
                LayerNormMode::All => true,
            };
            let ln = has_ln.then(|| {
                let g = push(format!("l{i}.ln_g"), vec![lin], &mut specs);
                let bb = push(format!("l{i}.ln_b"), vec![lin], &mut specs);
                (g, bb)
            });
            layers.push(Layer { in_dim: d, lin, out: h, w, b, ln });
            d = h;
        }
        let head_w = push("head.w".into(), vec![n_heads, d, out_dim], &mut specs);
        let head_b = push("head.b".into(), vec![n_heads, out_dim], &mut specs);
        let aux = (cfg.infer_heads > 0).then(|| {
            let w = push("infer.w".into(), vec![d, cfg.infer_heads], &mut specs);
            let b = push("infer.b".into(), vec![cfg.infer_heads], &mut specs);
            (w, b)
        });
        Ok(Self { cfg: cfg.clone(), in_dim, out_dim, n_heads, layers, head_w, head_b, aux, specs, n_params: off })
    }

    /// Input width.
    pub fn in_dim(&self) -> usize {
        self.in_dim
    }
    /// Output width of one head.
    pub fn out_dim(&self) -> usize {
        self.out_dim
    }
    /// Number of output heads.
    pub fn n_heads(&self) -> usize {
        self.n_heads
    }
    /// The trunk config.
    pub fn config(&self) -> &MlpConfig {
        &self.cfg
    }
    /// Number of InFeR heads.
    pub fn infer_heads(&self) -> usize {
        self.cfg.infer_heads
    }
    /// Total parameter count.
    pub fn n_params(&self) -> usize {
        self.n_params
    }
    /// Named tensors in the flat vector, in storage order.
    pub fn specs(&self) -> &[ParamSpec] {
        &self.specs
    }
    fn last_width(&self) -> usize {
        self.layers.last().map(|l| l.out).unwrap_or(self.in_dim)
    }

    /// The ranges of the parameter vector only output head `head` uses (its
    /// weights and its biases); one entry per head for [`crate::Adam::with_heads`].
    pub fn head_ranges(&self) -> Vec<Vec<std::ops::Range<usize>>> {
        let (d, o) = (self.last_width(), self.out_dim);
        (0..self.n_heads)
            .map(|k| {
                vec![
                    self.head_w + k * d * o..self.head_w + (k + 1) * d * o,
                    self.head_b + k * o..self.head_b + (k + 1) * o,
                ]
            })
            .collect()
    }

    /// Copies output head `from` onto head `to` inside the parameter vector `p`.
    pub fn copy_head(&self, p: &mut [f32], from: usize, to: usize) {
        assert!(from < self.n_heads && to < self.n_heads, "mlp: head out of range");
        let (d, o) = (self.last_width(), self.out_dim);
        p.copy_within(self.head_w + from * d * o..self.head_w + (from + 1) * d * o, self.head_w + to * d * o);
        p.copy_within(self.head_b + from * o..self.head_b + (from + 1) * o, self.head_b + to * o);
    }

    /// Copies the trunk (hidden layers and InFeR heads) and head `src_head` of
    /// another network with the same trunk (`src`, parameters `sp`) into this
    /// network's parameters `p`, head `dst_head`. Errors if the trunks differ.
    pub fn copy_from(
        &self,
        p: &mut [f32],
        src: &Mlp,
        sp: &[f32],
        src_head: usize,
        dst_head: usize,
    ) -> crate::Result<()> {
        if src.cfg != self.cfg || src.in_dim != self.in_dim || src.out_dim != self.out_dim || src_head >= src.n_heads {
            return Err(crate::RlError::Config(format!(
                "mlp copy: trunks differ ({}->{:?}->{} vs {}->{:?}->{}) or head {src_head} out of range",
                src.in_dim, src.cfg.hidden, src.out_dim, self.in_dim, self.cfg.hidden, self.out_dim
            )));
        }
        for (a, b) in self.layers.iter().zip(&src.layers) {
            p[a.w..a.w + a.in_dim * a.lin].copy_from_slice(&sp[b.w..b.w + b.in_dim * b.lin]);
            p[a.b..a.b + a.lin].copy_from_slice(&sp[b.b..b.b + b.lin]);
            if let (Some((ag, ab)), Some((bg, bb))) = (a.ln, b.ln) {
                p[ag..ag + a.lin].copy_from_slice(&sp[bg..bg + b.lin]);
                p[ab..ab + a.lin].copy_from_slice(&sp[bb..bb + b.lin]);
            }
        }
        if let (Some((aw, ab)), Some((bw, bb))) = (self.aux, src.aux) {
            let n = self.last_width() * self.cfg.infer_heads;
            p[aw..aw + n].copy_from_slice(&sp[bw..bw + n]);
            p[ab..ab + self.cfg.infer_heads].copy_from_slice(&sp[bb..bb + self.cfg.infer_heads]);
        }
        let (d, o) = (self.last_width(), self.out_dim);
        p[self.head_w + dst_head * d * o..self.head_w + (dst_head + 1) * d * o]
            .copy_from_slice(&sp[src.head_w + src_head * d * o..src.head_w + (src_head + 1) * d * o]);
        p[self.head_b + dst_head * o..self.head_b + (dst_head + 1) * o]
            .copy_from_slice(&sp[src.head_b + src_head * o..src.head_b + (src_head + 1) * o]);
        Ok(())
    }

    /// PyTorch `nn.Linear` default init:
    /// weights and biases U(-1/sqrt(fan_in), 1/sqrt(fan_in)); layer-norm gains 1, biases 0.
    pub fn init(&self, rng: &mut impl rand::Rng) -> Vec<f32> {
        self.init_with(rng, InitScheme::TorchDefault, 1)
    }

    /// Initial parameters under `scheme`. Each output head is `head_groups`
    /// separate linear layers side by side for Xavier's fan-out (the SAC
    /// actor's head is garage's two layers, mean and log std: 2); layer-norm
    /// gains 1, biases 0.
    pub fn init_with(&self, rng: &mut impl rand::Rng, scheme: InitScheme, head_groups: usize) -> Vec<f32> {
        use rand::distr::Distribution;
        let mut p = vec![0.0f32; self.n_params];
        let weights = |p: &mut [f32], fan_in: usize, fan_out: usize, rng: &mut dyn rand::RngCore| match scheme {
            InitScheme::TorchDefault => {
                let bound = 1.0 / (fan_in as f32).sqrt();
                for v in p.iter_mut() {
                    *v = (rand::Rng::random::<f32>(rng) * 2.0 - 1.0) * bound;
                }
            }
            InitScheme::XavierUniform => {
                let bound = (6.0 / (fan_in + fan_out) as f32).sqrt();
                for v in p.iter_mut() {
                    *v = (rand::Rng::random::<f32>(rng) * 2.0 - 1.0) * bound;
                }
            }
            InitScheme::XavierNormal => {
                let sd = (2.0 / (fan_in + fan_out) as f32).sqrt();
                for v in p.iter_mut() {
                    let z: f32 = crate::math::StandardNormal.sample(rng);
                    *v = z * sd;
                }
            }
        };
        let biases = |p: &mut [f32], fan_in: usize, rng: &mut dyn rand::RngCore| {
            if scheme == InitScheme::TorchDefault {
                let bound = 1.0 / (fan_in as f32).sqrt();
                for v in p.iter_mut() {
                    *v = (rand::Rng::random::<f32>(rng) * 2.0 - 1.0) * bound;
                }
            }
        };
        for l in &self.layers {
            weights(&mut p[l.w..l.w + l.in_dim * l.lin], l.in_dim, l.lin, rng);
            biases(&mut p[l.b..l.b + l.lin], l.in_dim, rng);
            if let Some((g, _)) = l.ln {
                p[g..g + l.lin].fill(1.0);
            }
        }
        let d = self.last_width();
        let fan_out = (self.out_dim / head_groups.max(1)).max(1);
        weights(&mut p[self.head_w..self.head_w + self.n_heads * d * self.out_dim], d, fan_out, rng);
        biases(&mut p[self.head_b..self.head_b + self.n_heads * self.out_dim], d, rng);
        if let Some((w, b)) = self.aux {
            // InFeR's head is a plain `nn.Linear` in the official code (sac.py,
            // vpg.py): PyTorch's default init whatever the trunk's scheme.
            let k = self.cfg.infer_heads;
            let bound = 1.0 / (d as f32).sqrt();
            for range in [w..w + d * k, b..b + k] {
                for v in p[range].iter_mut() {
                    *v = (rand::Rng::random::<f32>(rng) * 2.0 - 1.0) * bound;
                }
            }
        }
        p
    }

    /// Forward pass of `x[batch × in_dim]` through head `head`; results in `tape.out`
    /// (and `tape.aux` when InFeR heads exist).
    pub fn forward(&self, p: &[f32], x: &[f32], batch: usize, head: usize, tape: &mut Tape) {
        self.forward_lateral(p, x, batch, head, None, tape);
    }

    /// [`Mlp::forward`] with `lateral[l]` (`[batch × width_l]`, when given)
    /// added to hidden layer l's pre-activation, after the linear map (and
    /// layer norm), before the activation: P&C's adaptor inputs.
    pub fn forward_lateral(
        &self,
        p: &[f32],
        x: &[f32],
        batch: usize,
        head: usize,
        lateral: Option<&[Option<Vec<f32>>]>,
        tape: &mut Tape,
    ) {
        assert_eq!(p.len(), self.n_params, "mlp: parameter vector length");
        assert_eq!(x.len(), batch * self.in_dim, "mlp: input length");
        assert!(head < self.n_heads, "mlp: head {head} out of range");
        let nl = self.layers.len();
        tape.batch = batch;
        tape.head = head;
        tape.xs.resize_with(nl + 1, Vec::new);
        tape.us.resize_with(nl, Vec::new);
        tape.xhat.resize_with(nl, Vec::new);
        tape.rstd.resize_with(nl, Vec::new);
        resize(&mut tape.xs[0], x.len());
        tape.xs[0].copy_from_slice(x);
        for (i, l) in self.layers.iter().enumerate() {
            let (before, after) = tape.xs.split_at_mut(i + 1);
            let xin = &before[i];
            let u = &mut tape.us[i];
            resize(u, batch * l.lin);
            matmul(batch, l.in_dim, l.lin, xin, false, &p[l.w..l.w + l.in_dim * l.lin], false, u, false);
            add_bias(u, batch, l.lin, &p[l.b..l.b + l.lin]);
            if let Some((g, bb)) = l.ln {
                let xhat = &mut tape.xhat[i];
                let rstd = &mut tape.rstd[i];
                resize(xhat, batch * l.lin);
                resize(rstd, batch);
                let gain = &p[g..g + l.lin];
                let bias = &p[bb..bb + l.lin];
                for r in 0..batch {
                    let row = &mut u[r * l.lin..(r + 1) * l.lin];
                    let mean = row.iter().sum::<f32>() / l.lin as f32;
                    let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / l.lin as f32;
                    let rs = 1.0 / (var + LN_EPS).sqrt();
                    rstd[r] = rs;
                    let xh = &mut xhat[r * l.lin..(r + 1) * l.lin];
                    for j in 0..l.lin {
                        let n = (row[j] - mean) * rs;
                        xh[j] = n;
                        row[j] = n * gain[j] + bias[j];
                    }
                }
            }
            if let Some(Some(add)) = lateral.and_then(|l| l.get(i)) {
                assert_eq!(add.len(), u.len(), "mlp: lateral input length");
                for (v, a) in u.iter_mut().zip(add) {
                    *v += a;
                }
            }
            let h = &mut after[0];
            resize(h, batch * l.out);
            match self.cfg.activation {
                Activation::Relu => {
                    for (o, v) in h.iter_mut().zip(u.iter()) {
                        *o = v.max(0.0);
                    }
                }
                Activation::LeakyRelu => {
                    for (o, v) in h.iter_mut().zip(u.iter()) {
                        *o = if *v > 0.0 { *v } else { 0.01 * v };
                    }
                }
                Activation::Tanh => {
                    for (o, v) in h.iter_mut().zip(u.iter()) {
                        *o = crate::linalg::fast_tanh(*v);
                    }
                }
                Activation::CRelu => {
                    for r in 0..batch {
                        let ur = &u[r * l.lin..(r + 1) * l.lin];
                        let hr = &mut h[r * l.out..(r + 1) * l.out];
                        for j in 0..l.lin {
                            hr[j] = ur[j].max(0.0);
                            hr[l.lin + j] = (-ur[j]).max(0.0);
                        }
                    }
                }
            }
        }
        let d = self.last_width();
        let feat = &tape.xs[nl];
        let o = self.out_dim;
        let hw = self.head_w + head * d * o;
        let hb = self.head_b + head * o;
        resize(&mut tape.out, batch * o);
        matmul(batch, d, o, feat, false, &p[hw..hw + d * o], false, &mut tape.out, false);
        add_bias(&mut tape.out, batch, o, &p[hb..hb + o]);
        if let Some((w, b)) = self.aux {
            let k = self.cfg.infer_heads;
            resize(&mut tape.aux, batch * k);
            matmul(batch, d, k, feat, false, &p[w..w + d * k], false, &mut tape.aux, false);
            add_bias(&mut tape.aux, batch, k, &p[b..b + k]);
        }
    }

    /// Backward pass for the forward recorded in `tape`.
    ///
    /// `d_out` is dL/d(out) `[batch × out_dim]`; `d_aux` is dL/d(aux) for the
    /// InFeR heads. Parameter gradients are ADDED into `grads` when given;
    /// dL/dx is written to `d_input` when given. Passing `grads = None` skips
    /// the weight-gradient matmuls (used for dQ/da in the actor loss).
    pub fn backward(
        &self,
        p: &[f32],
        tape: &mut Tape,
        d_out: &[f32],
        d_aux: Option<&[f32]>,
        grads: Option<&mut [f32]>,
        d_input: Option<&mut [f32]>,
    ) {
        self.backward_lateral(p, tape, d_out, d_aux, grads, d_input, None);
    }

    /// [`Mlp::backward`] that also writes dL/d(pre-activation) of every hidden
    /// layer (what a lateral input of [`Mlp::forward_lateral`] receives) into
    /// `d_pre[l]` when given.
    #[allow(clippy::too_many_arguments)]
    pub fn backward_lateral(
        &self,
        p: &[f32],
        tape: &mut Tape,
        d_out: &[f32],
        d_aux: Option<&[f32]>,
        mut grads: Option<&mut [f32]>,
        d_input: Option<&mut [f32]>,
        mut d_pre: Option<&mut Vec<Vec<f32>>>,
    ) {
        let batch = tape.batch;
        let nl = self.layers.len();
        let d = self.last_width();
        let o = self.out_dim;
        assert_eq!(d_out.len(), batch * o, "mlp backward: d_out length");
        if let Some(g) = grads.as_deref() {
            assert_eq!(g.len(), self.n_params, "mlp backward: grads length");
        }
        let hw = self.head_w + tape.head * d * o;
        let hb = self.head_b + tape.head * o;
        let mut g1 = std::mem::take(&mut tape.g1);
        let mut g2 = std::mem::take(&mut tape.g2);
        resize(&mut g1, batch * d);
        // dL/d(features)
        matmul(batch, o, d, d_out, false, &p[hw..hw + d * o], true, &mut g1, false);
        if let Some(g) = grads.as_deref_mut() {
            matmul(d, batch, o, &tape.xs[nl], true, d_out, false, &mut g[hw..hw + d * o], true);
            add_col_sums(d_out, batch, o, &mut g[hb..hb + o]);
        }
        if let (Some((w, b)), Some(da)) = (self.aux, d_aux) {
            let k = self.cfg.infer_heads;
            assert_eq!(da.len(), batch * k, "mlp backward: d_aux length");
            matmul(batch, k, d, da, false, &p[w..w + d * k], true, &mut g1, true);
            if let Some(g) = grads.as_deref_mut() {
                matmul(d, batch, k, &tape.xs[nl], true, da, false, &mut g[w..w + d * k], true);
                add_col_sums(da, batch, k, &mut g[b..b + k]);
            }
        }
        let mut d_input = d_input;
        for i in (0..nl).rev() {
            let l = &self.layers[i];
            // g1: dL/d(layer output) [batch × l.out] -> g2: dL/d(pre-activation) [batch × l.lin]
            resize(&mut g2, batch * l.lin);
            let u = &tape.us[i];
            let h = &tape.xs[i + 1];
            match self.cfg.activation {
                Activation::Relu => {
                    for ((d, &uu), &g) in g2.iter_mut().zip(u.iter()).zip(g1.iter()) {
                        *d = if uu > 0.0 { g } else { 0.0 };
                    }
                }
                Activation::LeakyRelu => {
                    for ((d, &uu), &g) in g2.iter_mut().zip(u.iter()).zip(g1.iter()) {
                        *d = if uu > 0.0 { g } else { 0.01 * g };
                    }
                }
                Activation::Tanh => {
                    for ((d, &hh), &g) in g2.iter_mut().zip(h.iter()).zip(g1.iter()) {
                        *d = g * (1.0 - hh * hh);
                    }
                }
                Activation::CRelu => {
                    for r in 0..batch {
                        let ur = &u[r * l.lin..(r + 1) * l.lin];
                        let gr = &g1[r * l.out..(r + 1) * l.out];
                        let dr = &mut g2[r * l.lin..(r + 1) * l.lin];
                        for j in 0..l.lin {
                            dr[j] = if ur[j] > 0.0 {
                                gr[j]
                            } else if ur[j] < 0.0 {
                                -gr[l.lin + j]
                            } else {
                                0.0
                            };
                        }
                    }
                }
            }
            if let Some(dp) = d_pre.as_deref_mut() {
                dp.resize_with(nl, Vec::new);
                dp[i].clear();
                dp[i].extend_from_slice(&g2);
            }
            if let Some((gi, bi)) = l.ln {
                let xhat = &tape.xhat[i];
                let rstd = &tape.rstd[i];
                let gain = &p[gi..gi + l.lin];
                if let Some(g) = grads.as_deref_mut() {
                    for r in 0..batch {
                        for j in 0..l.lin {
                            let dy = g2[r * l.lin + j];
                            g[gi + j] += dy * xhat[r * l.lin + j];
                            g[bi + j] += dy;
                        }
                    }
                }
                let n = l.lin as f32;
                for r in 0..batch {
                    let dr = &mut g2[r * l.lin..(r + 1) * l.lin];
                    let xr = &xhat[r * l.lin..(r + 1) * l.lin];
                    let mut s1 = 0.0f32;
                    let mut s2 = 0.0f32;
                    for j in 0..l.lin {
                        let dxh = dr[j] * gain[j];
                        s1 += dxh;
                        s2 += dxh * xr[j];
                    }
                    let (m1, m2) = (s1 / n, s2 / n);
                    for j in 0..l.lin {
                        let dxh = dr[j] * gain[j];
                        dr[j] = rstd[r] * (dxh - m1 - xr[j] * m2);
                    }
                }
            }
            if let Some(g) = grads.as_deref_mut() {
                matmul(
                    l.in_dim,
                    batch,
                    l.lin,
                    &tape.xs[i],
                    true,
                    &g2,
                    false,
                    &mut g[l.w..l.w + l.in_dim * l.lin],
                    true,
                );
                add_col_sums(&g2, batch, l.lin, &mut g[l.b..l.b + l.lin]);
            }
            let w = &p[l.w..l.w + l.in_dim * l.lin];
            if i > 0 {
                resize(&mut g1, batch * l.in_dim);
                matmul(batch, l.lin, l.in_dim, &g2, false, w, true, &mut g1, false);
            } else if let Some(dx) = d_input.take() {
                assert_eq!(dx.len(), batch * l.in_dim, "mlp backward: d_input length");
                matmul(batch, l.lin, l.in_dim, &g2, false, w, true, dx, false);
            }
        }
        if nl == 0 {
            if let Some(dx) = d_input.take() {
                dx.copy_from_slice(&g1);
            }
        }
        tape.g1 = g1;
        tape.g2 = g2;
    }
}

/// InFeR's loss (the official `F.mse_loss(pred, scale * target)`, mean over
/// every element) times `weight`, with its gradient w.r.t. `aux` written to
/// `d_aux`: `aux` are the network's InFeR outputs, `aux0` the frozen initial
/// network's on the same inputs.
pub fn infer_mse(scale: f32, weight: f32, aux: &[f32], aux0: &[f32], d_aux: &mut Vec<f32>) -> f32 {
    resize(d_aux, aux.len());
    let n = aux.len() as f32;
    let mut loss = 0.0;
    for ((d, a), a0) in d_aux.iter_mut().zip(aux).zip(aux0) {
        let e = a - scale * a0;
        loss += e * e;
        *d = 2.0 * weight * e / n;
    }
    weight * loss / n
}

/// `target = (1 - tau) * target + tau * source`.
pub fn polyak(target: &mut [f32], source: &[f32], tau: f32) {
    for (t, s) in target.iter_mut().zip(source) {
        *t += tau * (*s - *t);
    }
}

/// Scales `grads` so their global L2 norm is at most `max_norm`; returns the norm before.
pub fn clip_grad_norm(grads: &mut [f32], max_norm: f32) -> f32 {
    let norm = grads.iter().map(|g| g * g).sum::<f32>().sqrt();
    if norm > max_norm && norm.is_finite() {
        let s = max_norm / (norm + 1e-6);
        for g in grads.iter_mut() {
            *g *= s;
        }
    }
    norm
}
