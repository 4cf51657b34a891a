//! Comparing two learners' state files, for the candle parity tests
//! (`mod states;`; apart from `support`, which continual's tests include too
//! and which therefore needs nothing but rl).

/// How [`assert_states_close`] compares one tensor of a state file.
pub enum Tol {
    /// Equal bit for bit.
    Exact,
    /// Largest absolute difference at most this.
    Abs(f32),
    /// Largest absolute difference at most this fraction of the tensor's largest |value|.
    Rel(f32),
}

/// Two learners' safetensors state files hold the same tensor names, each
/// tensor within `tol(name)`; `what` names the comparison in a failure.
pub fn assert_states_close(sa: &[u8], sb: &[u8], tol: impl Fn(&str) -> Tol, what: &str) {
    let (la, lb) =
        (safetensors::SafeTensors::deserialize(sa).unwrap(), safetensors::SafeTensors::deserialize(sb).unwrap());
    let f32s =
        |b: &[u8]| -> Vec<f32> { b.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect() };
    let (mut na, mut nb) = (la.names(), lb.names());
    na.sort();
    nb.sort();
    assert_eq!(na, nb, "{what}: tensor names");
    assert!(na.iter().any(|n| n.contains("opt")), "{what}: the state holds the optimiser moments: {na:?}");
    for name in na {
        let (x, y) = (f32s(la.tensor(name).unwrap().data()), f32s(lb.tensor(name).unwrap().data()));
        let d = x.iter().zip(&y).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
        match tol(name) {
            Tol::Exact => assert!(x == y, "{what}: {name} differs by {d}"),
            Tol::Abs(t) => assert!(d <= t, "{what}: {name} differs by {d} (> {t})"),
            Tol::Rel(r) => {
                let scale = x.iter().map(|v| v.abs()).fold(0.0, f32::max).max(1e-12);
                assert!(d <= r * scale, "{what}: {name} differs by {d} (scale {scale})");
            }
        }
    }
}
