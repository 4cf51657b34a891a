//! KL divergence between diagonal Gaussians given as (mean, log std), with
//! gradients, summed over action dimensions and averaged over the batch.
//!
//! Which Gaussians ([`KlSpace`]): the paper's code feeds its KL the
//! distribution garage's tanh-Gaussian policy reports, whose mean is
//! `tanh(mu)` while its std is the PRE-squash std (tanh_gaussian_mlp_policy.py,
//! distributions/tanh_normal.py, algos/rnd.py): [`KlSpace::SquashedMean`],
//! the default. The exact KL of the pre-tanh Gaussians is
//! [`KlSpace::PreTanh`]. Policies without a tanh (PPO) are the same in both.
//!
//! `KL(p || q) = sum_j [ log s_q - log s_p + (s_p^2 + (m_p - m_q)^2) / (2 s_q^2) - 1/2 ]`

/// KL(p || q) for one action dimension.
pub fn kl_1d(m_p: f32, ls_p: f32, m_q: f32, ls_q: f32) -> f32 {
    let var_p = rl::math::exp(2.0 * ls_p);
    let inv_var_q = rl::math::exp(-2.0 * ls_q);
    let d = m_p - m_q;
    ls_q - ls_p + 0.5 * (var_p + d * d) * inv_var_q - 0.5
}

/// Which Gaussians a policy KL compares (see the module doc).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum KlSpace {
    /// Mean `tanh(mu)`, std the pre-squash std (the paper's code).
    #[default]
    SquashedMean,
    /// The pre-tanh Gaussians `N(mu, sigma^2)` (the exact KL before the squash).
    PreTanh,
}

/// [`kl_loss_grad`] for a policy that forms actions with `squash`: under
/// [`KlSpace::SquashedMean`] a tanh policy's means (trained and target) go
/// through tanh first and the gradient is taken back through it.
#[allow(clippy::too_many_arguments)]
pub fn policy_kl_loss_grad(
    space: KlSpace,
    squash: rl::Squash,
    dir: Direction,
    m: &[f32],
    ls: &[f32],
    mt: &[f32],
    lst: &[f32],
    batch: usize,
    scale: f32,
    dm: &mut [f32],
    dls: &mut [f32],
) -> f32 {
    if space == KlSpace::PreTanh || squash != rl::Squash::Tanh {
        return kl_loss_grad(dir, m, ls, mt, lst, batch, scale, dm, dls);
    }
    let tm: Vec<f32> = m.iter().map(|&x| rl::math::tanh(x)).collect();
    let tt: Vec<f32> = mt.iter().map(|&x| rl::math::tanh(x)).collect();
    let loss = kl_loss_grad(dir, &tm, ls, &tt, lst, batch, scale, dm, dls);
    for (d, t) in dm.iter_mut().zip(&tm) {
        *d *= 1.0 - t * t;
    }
    loss
}

/// Which argument of the KL is being trained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// `KL(target || trained)`: forward KL, mass-covering (R&D's distillation
    /// of the online actor into the offline actor).
    Forward,
    /// `KL(trained || target)`: reverse KL, mode-seeking (the behavioural
    /// cloning term on the expert buffer; ClonEx; P&C's compression).
    Reverse,
}

/// Mean over `batch` rows of the summed KL between the trained Gaussian
/// (`m`, `ls`) and the fixed target (`mt`, `lst`), in `dir`; writes
/// `scale * d loss / d m` and `/ d ls` into `dm`, `dls` (overwriting).
/// Returns the (unscaled) loss.
#[allow(clippy::too_many_arguments)]
pub fn kl_loss_grad(
    dir: Direction,
    m: &[f32],
    ls: &[f32],
    mt: &[f32],
    lst: &[f32],
    batch: usize,
    scale: f32,
    dm: &mut [f32],
    dls: &mut [f32],
) -> f32 {
    assert!(m.len() == ls.len() && m.len() == mt.len() && m.len() == lst.len() && m.len() == dm.len());
    assert_eq!(dls.len(), m.len());
    let inv_b = 1.0 / batch.max(1) as f32;
    let mut loss = 0.0f64;
    for k in 0..m.len() {
        let (mu, l, mu_t, l_t) = (m[k], ls[k], mt[k], lst[k]);
        let d = mu - mu_t;
        match dir {
            Direction::Forward => {
                // KL(t || x) = l - l_t + (s_t^2 + d^2) / (2 s^2) - 1/2
                let inv_var = rl::math::exp(-2.0 * l);
                let num = rl::math::exp(2.0 * l_t) + d * d;
                loss += f64::from(l - l_t + 0.5 * num * inv_var - 0.5);
                dm[k] = scale * inv_b * d * inv_var;
                dls[k] = scale * inv_b * (1.0 - num * inv_var);
            }
            Direction::Reverse => {
                // KL(x || t) = l_t - l + (s^2 + d^2) / (2 s_t^2) - 1/2
                let inv_var_t = rl::math::exp(-2.0 * l_t);
                let var = rl::math::exp(2.0 * l);
                loss += f64::from(l_t - l + 0.5 * (var + d * d) * inv_var_t - 0.5);
                dm[k] = scale * inv_b * d * inv_var_t;
                dls[k] = scale * inv_b * (var * inv_var_t - 1.0);
            }
        }
    }
    (loss * f64::from(inv_b)) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SquashedMean: the loss is the KL of N(tanh m, s) and its mean gradient
    /// matches central differences; PreTanh and non-tanh policies are the plain KL.
    #[test]
    fn squashed_mean_space_and_its_gradient() {
        let (m, ls, mt, lst) = (vec![0.7f32, -1.3], vec![-0.4f32, 0.2], vec![0.1f32, -0.2], vec![-0.1f32, -0.5]);
        let (mut dm, mut dls) = (vec![0.0; 2], vec![0.0; 2]);
        for dir in [Direction::Forward, Direction::Reverse] {
            let l = policy_kl_loss_grad(
                KlSpace::SquashedMean,
                rl::Squash::Tanh,
                dir,
                &m,
                &ls,
                &mt,
                &lst,
                1,
                1.0,
                &mut dm,
                &mut dls,
            );
            let tm: Vec<f32> = m.iter().map(|x| x.tanh()).collect();
            let tt: Vec<f32> = mt.iter().map(|x| x.tanh()).collect();
            let (mut a, mut b) = (vec![0.0; 2], vec![0.0; 2]);
            let want = kl_loss_grad(dir, &tm, &ls, &tt, &lst, 1, 1.0, &mut a, &mut b);
            assert!((l - want).abs() < 1e-6);
            for k in 0..2 {
                let h = 1e-3f32;
                let f = |x: f32| {
                    let mut mm = m.clone();
                    mm[k] = x;
                    let (mut a, mut b) = (vec![0.0; 2], vec![0.0; 2]);
                    policy_kl_loss_grad(
                        KlSpace::SquashedMean,
                        rl::Squash::Tanh,
                        dir,
                        &mm,
                        &ls,
                        &mt,
                        &lst,
                        1,
                        1.0,
                        &mut a,
                        &mut b,
                    )
                };
                let fd = (f(m[k] + h) - f(m[k] - h)) / (2.0 * h);
                assert!((fd - dm[k]).abs() < 2e-3 * (1.0 + fd.abs()), "{dir:?} dim {k}: fd {fd} vs {}", dm[k]);
            }
            let pre = policy_kl_loss_grad(
                KlSpace::PreTanh,
                rl::Squash::Tanh,
                dir,
                &m,
                &ls,
                &mt,
                &lst,
                1,
                1.0,
                &mut dm,
                &mut dls,
            );
            let clip = policy_kl_loss_grad(
                KlSpace::SquashedMean,
                rl::Squash::Clip,
                dir,
                &m,
                &ls,
                &mt,
                &lst,
                1,
                1.0,
                &mut dm,
                &mut dls,
            );
            let plain = kl_loss_grad(dir, &m, &ls, &mt, &lst, 1, 1.0, &mut a, &mut b);
            assert_eq!((pre, clip), (plain, plain));
            assert_ne!(l, plain);
        }
    }

    /// Closed form against a Monte-Carlo estimate of E_p[log p - log q].
    #[test]
    fn kl_matches_monte_carlo() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let (mp, sp, mq, sq) = (0.3f64, 0.5f64, -0.2f64, 1.2f64);
        let closed = kl_1d(mp as f32, sp.ln() as f32, mq as f32, sq.ln() as f32) as f64;
        // Textbook value: ln(sq/sp) + (sp^2 + (mp-mq)^2)/(2 sq^2) - 1/2.
        let textbook = (sq / sp).ln() + (sp * sp + (mp - mq).powi(2)) / (2.0 * sq * sq) - 0.5;
        assert!((closed - textbook).abs() < 1e-6, "{closed} vs {textbook}");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let n = Normal::new(mp, sp).unwrap();
        let logn = |x: f64, m: f64, s: f64| -0.5 * ((x - m) / s).powi(2) - s.ln();
        let k = 400_000;
        let mc: f64 =
            (0..k).map(|_| n.sample(&mut rng)).map(|x| logn(x, mp, sp) - logn(x, mq, sq)).sum::<f64>() / k as f64;
        assert!((mc - closed).abs() < 5e-3, "monte carlo {mc} vs closed {closed}");
        assert_eq!(kl_1d(0.1, -0.3, 0.1, -0.3), 0.0);
    }

    /// KL is asymmetric: the two directions give different losses and the
    /// gradients are those of the intended argument (finite differences).
    #[test]
    fn directions_and_gradients() {
        let (m, ls, mt, lst) = ([0.4f32, -0.7], [-0.5f32, 0.2], [0.1f32, 0.3], [0.3f32, -1.0]);
        let mut dm = [0.0; 2];
        let mut dls = [0.0; 2];
        let f = kl_loss_grad(Direction::Forward, &m, &ls, &mt, &lst, 1, 1.0, &mut dm, &mut dls);
        let expect_f = kl_1d(mt[0], lst[0], m[0], ls[0]) + kl_1d(mt[1], lst[1], m[1], ls[1]);
        assert!((f - expect_f).abs() < 1e-6);
        let (mut dm2, mut dls2) = ([0.0; 2], [0.0; 2]);
        let r = kl_loss_grad(Direction::Reverse, &m, &ls, &mt, &lst, 1, 1.0, &mut dm2, &mut dls2);
        let expect_r = kl_1d(m[0], ls[0], mt[0], lst[0]) + kl_1d(m[1], ls[1], mt[1], lst[1]);
        assert!((r - expect_r).abs() < 1e-6);
        assert!((f - r).abs() > 0.05, "forward {f} and reverse {r} should differ here");
        let h = 1e-3f32;
        for dir in [Direction::Forward, Direction::Reverse] {
            let (mut gm, mut gl) = ([0.0; 2], [0.0; 2]);
            kl_loss_grad(dir, &m, &ls, &mt, &lst, 1, 1.0, &mut gm, &mut gl);
            let loss = |m: [f32; 2], ls: [f32; 2]| {
                let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
                kl_loss_grad(dir, &m, &ls, &mt, &lst, 1, 1.0, &mut a, &mut b)
            };
            for j in 0..2 {
                let (mut mp, mut mm) = (m, m);
                mp[j] += h;
                mm[j] -= h;
                let fd = (loss(mp, ls) - loss(mm, ls)) / (2.0 * h);
                assert!((fd - gm[j]).abs() < 2e-3, "{dir:?} d/dm[{j}]: fd {fd} vs {}", gm[j]);
                let (mut lp, mut lm) = (ls, ls);
                lp[j] += h;
                lm[j] -= h;
                let fd = (loss(m, lp) - loss(m, lm)) / (2.0 * h);
                assert!((fd - gl[j]).abs() < 2e-3, "{dir:?} d/dls[{j}]: fd {fd} vs {}", gl[j]);
            }
        }
        // Batch mean and scale.
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        let half = kl_loss_grad(Direction::Forward, &m, &ls, &mt, &lst, 2, 3.0, &mut a, &mut b);
        assert!((half - f / 2.0).abs() < 1e-6);
        assert!((a[0] - 1.5 * dm[0]).abs() < 1e-6);
    }
}
