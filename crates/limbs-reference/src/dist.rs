//! The action distribution on tensors: a diagonal Gaussian over the 3 torques with a
//! state-independent log-std, and independent Bernoullis for `link` and `unlink`
//! (`limbs_policy::dist` samples from it on slices).

use burn::prelude::*;
use limbs_policy::config::{LINK, UNLINK};
use limbs_policy::dist::HALF_LN_2PI;

/// softplus(x) = ln(1 + eˣ), computed stably (the arithmetic of
/// `limbs_policy::dist::softplus_f32`, element by element).
pub fn softplus(x: Tensor<2>) -> Tensor<2> {
    x.clone().clamp_min(0.0) + x.abs().neg().exp().log1p()
}

/// Log-probability (`[rows, 1]`) of the stored actions under the outputs `out` (`[rows, 6]`):
/// `torque` is `[rows, 3]`, `link` and `unlink` are `[rows, 1]` of 0/1.
pub fn log_prob(
    out: Tensor<2>,
    log_std: Tensor<1>,
    torque: Tensor<2>,
    link: Tensor<2>,
    unlink: Tensor<2>,
) -> Tensor<2> {
    let mean = out.clone().narrow(1, 0, 3);
    let ls: Tensor<2> = log_std.unsqueeze();
    let z = (torque - mean) / ls.clone().exp();
    let gauss = (z.powi_scalar(2) * (-0.5) - ls - HALF_LN_2PI).sum_dim(1);
    let bern = |logit: Tensor<2>, a: Tensor<2>| a * logit.clone() - softplus(logit);
    gauss + bern(out.clone().narrow(1, LINK, 1), link) + bern(out.narrow(1, UNLINK, 1), unlink)
}

/// Entropy (`[rows, 1]`) of the action distribution.
pub fn entropy(out: Tensor<2>, log_std: Tensor<1>) -> Tensor<2> {
    let rows = out.dims()[0];
    let gauss = (log_std + (0.5 + HALF_LN_2PI))
        .sum()
        .unsqueeze::<2>()
        .repeat_dim(0, rows);
    let bern = |logit: Tensor<2>| {
        let p = burn::tensor::activation::sigmoid(logit.clone());
        softplus(logit.clone()) - p * logit
    };
    gauss + bern(out.clone().narrow(1, LINK, 1)) + bern(out.narrow(1, UNLINK, 1))
}
