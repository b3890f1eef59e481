// SPDX-License-Identifier: MIT
/// @file
/// @brief The one door: includes every public simbelief header (adapters excluded).
#pragma once

#include <simbelief/version.hpp>

#include <simbelief/core/batch.hpp>
#include <simbelief/core/checkpoint.hpp>
#include <simbelief/core/compute.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/execution_context.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/core/step_result.hpp>
#include <simbelief/core/training_progress.hpp>
#include <simbelief/core/types.hpp>

#include <simbelief/io/file.hpp>
#include <simbelief/io/json_value.hpp>
#include <simbelief/io/process.hpp>

#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/batch_norm.hpp>
#include <simbelief/nn/batch_norm_mlp.hpp>
#include <simbelief/nn/causal_attention.hpp>
#include <simbelief/nn/dense_block.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/init.hpp>
#include <simbelief/nn/layer_norm.hpp>
#include <simbelief/nn/linear.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/nn/parameters.hpp>

#include <simbelief/optim/adam.hpp>
#include <simbelief/optim/block_adam.hpp>

#include <simbelief/distributions/diagonal_gaussian.hpp>
#include <simbelief/distributions/gaussian_mixture.hpp>
#include <simbelief/distributions/product_of_gaussians.hpp>
#include <simbelief/distributions/tanh_gaussian.hpp>

#include <simbelief/rl/recurrent_actor.hpp>
#include <simbelief/rl/recurrent_critic.hpp>
#include <simbelief/rl/recurrent_sac.hpp>
#include <simbelief/rl/recurrent_trunk.hpp>
#include <simbelief/rl/replay_buffer.hpp>
#include <simbelief/rl/sequence_replay.hpp>
#include <simbelief/rl/task_replay.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>
#include <simbelief/rl/twin_critic.hpp>

#include <simbelief/belief/bisim_belief_learner.hpp>
#include <simbelief/belief/bisim_belief_learner_config.hpp>
#include <simbelief/belief/bisimulation.hpp>
#include <simbelief/belief/context_encoder.hpp>
#include <simbelief/belief/gaussian_mixture_belief.hpp>
#include <simbelief/belief/hyperx_learner.hpp>
#include <simbelief/belief/permutation_invariant_encoder.hpp>
#include <simbelief/belief/recurrent_belief_encoder.hpp>
#include <simbelief/belief/snail_belief_encoder.hpp>
#include <simbelief/belief/reward_decoder.hpp>
#include <simbelief/belief/vae.hpp>

#include <simbelief/model/latent_dynamics.hpp>

#include <simbelief/exploration/discounted_return.hpp>
#include <simbelief/exploration/linear_anneal.hpp>
#include <simbelief/exploration/information_gain_reward.hpp>
#include <simbelief/exploration/random_network_distillation.hpp>
#include <simbelief/exploration/task_aware_predictor.hpp>
#include <simbelief/exploration/running_mean_std.hpp>

#include <simbelief/training/iteration_stats.hpp>
#include <simbelief/training/meta_run.hpp>
#include <simbelief/training/meta_run_export.hpp>
#include <simbelief/training/meta_trainer.hpp>
#include <simbelief/training/metacure_trainer.hpp>
#include <simbelief/training/pearl_trainer.hpp>
#include <simbelief/training/rl2_trainer.hpp>
#include <simbelief/training/run_outputs.hpp>

#include <simbelief/export/policy_export.hpp>

#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/env/environment.hpp>
#include <simbelief/env/panda/kinematic_reach.hpp>
#include <simbelief/env/panda/panda_env.hpp>
#include <simbelief/env/panda/scripted_policies.hpp>
#include <simbelief/env/point_robot.hpp>
#include <simbelief/env/task_split.hpp>

#include <simbelief/presets/presets.hpp>
