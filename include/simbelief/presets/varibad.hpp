// SPDX-License-Identifier: MIT
/// @file
/// @brief The VariBAD baseline in its off-policy (SAC) form (docs/baselines.md, "VariBAD"): the
/// presets that make a MetaTrainer of the default composition train VariBAD instead of SimBelief.
///
/// Off-policy VariBAD (the form of BOReL, the online off-policy VariBAD that SimBelief's code grew
/// from) is SimBelief with every latent-belief piece off: the same GRU context encoder and VAE
/// (ELBO over whole meta-episodes, reward decoder p_phi), the same SAC, buffers, schedule and
/// evaluation, and the agent sees x = [o, mu_r, logvar_r] (d_o + 2K) instead of the mixture of b_r
/// and b_l. No psi_l, latent dynamics, bisimulation, KL tie or offset network is trained.
///
/// Two flavours per suite:
/// - `matched`: a SimBelief preset with the latent belief off (`varibad(simbelief_config)`): the same
///   sizes, rates, gamma, schedule and env-step budget as SimBelief, so the comparison is at equal
///   cost. On Point-Robot-Sparse it is exactly the `latent-off` ablation.
/// - `native`: the VariBAD paper's off-policy values as BOReL ships them for the suite, adapted to
///   our task definitions (H, N): `point_robot::varibad_native()`.
/// @code
/// auto config = simbelief::presets::varibad(simbelief::presets::point_robot::fast());  // matched
/// auto native = simbelief::presets::point_robot::varibad_native();
/// @endcode
#pragma once
#include <simbelief/belief/gaussian_mixture_belief.hpp>
#include <simbelief/presets/point_robot.hpp>

namespace simbelief::presets {

/// `config` (a MetaTrainer Config of the default composition) with every latent-belief piece off:
/// the VariBAD learner. Idempotent. The agent then sees b_r only, and the offset network, if an
/// offset mode was set, is switched off too (VariBAD has none).
/// @tparam Config MetaTrainer<Tasks>::Config of the default composition (BisimBeliefLearner + SAC)
template <class Config>
Config varibad(Config config) {
  config.learner.latent_belief = false;
  config.learner.belief.offset = OffsetMode::none;
  config.learner.train_unused_offset = false;
  return config;
}

namespace point_robot {
/// VariBAD's own off-policy values for Point-Robot-Sparse: BOReL's
/// online_config/args_point_robot_sparse.py (docs/baselines.md, "VariBAD", per-environment values)
/// on our task set. It differs from SimBelief's `reference()` in the latent size (K = 5, SimBelief
/// 10) and in having no gradient clipping (BOReL's `clip_grad_value` is None; SimBelief's code passes
/// 18); everything else (embeddings a0/s32/r8, GRU 128, p_phi [64, 32] on (z, o'), KL weight 0.1,
/// VAE rate 1e-3, SAC [128, 128] at 7e-5, alpha 0.01, gamma 0.9, tau 0.005, 4000 iterations of 1000
/// RL and 25 VAE updates, 16 tasks x 256 rows, buffers 1e6 / 5e4) is the same.
inline Trainer::Config varibad_native() {
  Trainer::Config c = varibad(reference());
  c.learner.vae.encoder.latent_dim = 5;
  c.agent.grad_clip_value = 0;
  return c;
}
}  // namespace point_robot

}  // namespace simbelief::presets
