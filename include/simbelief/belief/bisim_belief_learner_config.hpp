// SPDX-License-Identifier: MIT
/// @file
/// @brief BisimBeliefLearnerConfig: the numbers of a BisimBeliefLearner (its `Config`), with the
/// Configs of its parts nested.
#pragma once
#include <simbelief/belief/bisimulation.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/optim/adam.hpp>

#include <concepts>
#include <type_traits>
#include <vector>

namespace simbelief {

/// What BisimBeliefLearner<EncoderNet, Dynamics, Belief, LatentNet, RewardDecoder>::Config is, for
/// the Configs of those parts (docs/configuration.md lists every field and its reference value).
/// @tparam VaeConfig the VAE's Config (context encoder, reward decoder, ELBO weights)
/// @tparam DynamicsConfig the LatentDynamicsModel's Config
/// @tparam BeliefConfig the MixtureBelief's Config
/// @tparam LatentNetConfig psi_l's Module Config
template <class VaeConfig, class DynamicsConfig, class BeliefConfig, class LatentNetConfig>
struct BisimBeliefLearnerConfig {
  VaeConfig vae{};            ///< context encoder, reward decoder, ELBO weights
  DynamicsConfig dynamics{};  ///< g, T_l, R_l, I_l
  BeliefConfig belief{};      ///< mixture weights and offset mode
  std::vector<Index> latent_belief_hidden{64, 64};  ///< psi_l trunk (reference 64, 64); sets latent_network.hidden where LatentNet has one
  LatentNetConfig latent_network{};  ///< psi_l's other settings (LatentNet's own Config)
  double latent_logvar_min = -10;        ///< psi_l log-variance clamp
  double latent_logvar_max = 4;
  AdamConfig vae_optimizer{.lr = 1e-3};  ///< encoder + p_phi (vae_lr: 1e-3 point/panda, 3e-4 cheetah)
  AdamConfig latent_belief_optimizer{};  ///< psi_l (3e-4)
  AdamConfig state_encoder_optimizer{};  ///< g (3e-4)
  AdamConfig decoder_optimizer{.lr = 1e-3};  ///< T_l and R_l (the reference uses vae_lr)
  AdamConfig inverse_optimizer{.weight_decay = 1e-5};  ///< I_l (3e-4, coupled wd 1e-5)
  AdamConfig offset_optimizer{};         ///< offset network (3e-4)
  double latent_belief_clip_norm = 1.0;  ///< global grad-norm clip of psi_l (0 = off)
  double state_encoder_clip_norm = 1.0;  ///< global grad-norm clip of g (0 = off)
  BisimLossForm bisim_form = BisimLossForm::global_norm;  ///< reference: global norm match
  BisimW2 bisim_w2 = BisimW2::per_dimension;              ///< reference: per-dimension W2
  BisimPairing bisim_pairing = BisimPairing::task_reversal; ///< reference: task-axis reversal
  double dynamics_weight = 1.0;          ///< weight of L_dyn (reference 1)
  double bisim_weight = 1.0;             ///< weight of L_bisim (reference 1)
  double kl_weight = 1.0;                ///< weight of L_KL (reference 1)
  bool latent_belief = true;             ///< false: the latent-off ablation
  bool inverse_dynamics = true;          ///< false: the inverse-off ablation
  bool offset_kl_loss = true;            ///< train the offset net by L_off (the reference does)
  /// With offset mode `none` the offset net reaches nothing (docs/algorithm.md §3.5), yet the reference still
  /// trains it by L_off. true repeats that work (and so the offset net's weights in checkpoints);
  /// false (default) skips it, which changes no other number and saves about 6% of an RL update.
  bool train_unused_offset = false;
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp). In
  /// latent_network, a `hidden` list is replaced by latent_belief_hidden when the network is built.
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, BisimBeliefLearnerConfig>
  friend void describe(V& v, Self& c) {
    v("vae", c.vae);
    v("dynamics", c.dynamics);
    v("belief", c.belief);
    v("latent_belief_hidden", c.latent_belief_hidden);
    v("latent_network", c.latent_network);
    v("latent_logvar_min", c.latent_logvar_min);
    v("latent_logvar_max", c.latent_logvar_max);
    v("vae_optimizer", c.vae_optimizer);
    v("latent_belief_optimizer", c.latent_belief_optimizer);
    v("state_encoder_optimizer", c.state_encoder_optimizer);
    v("decoder_optimizer", c.decoder_optimizer);
    v("inverse_optimizer", c.inverse_optimizer);
    v("offset_optimizer", c.offset_optimizer);
    v("latent_belief_clip_norm", c.latent_belief_clip_norm);
    v("state_encoder_clip_norm", c.state_encoder_clip_norm);
    v("bisim_form", c.bisim_form);
    v("bisim_w2", c.bisim_w2);
    v("bisim_pairing", c.bisim_pairing);
    v("dynamics_weight", c.dynamics_weight);
    v("bisim_weight", c.bisim_weight);
    v("kl_weight", c.kl_weight);
    v("latent_belief", c.latent_belief);
    v("inverse_dynamics", c.inverse_dynamics);
    v("offset_kl_loss", c.offset_kl_loss);
    v("train_unused_offset", c.train_unused_offset);
  }
};

}  // namespace simbelief
