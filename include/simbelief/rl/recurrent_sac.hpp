// SPDX-License-Identifier: MIT
/// @file
/// @brief RecurrentSAC<Net, Rnn>: soft actor-critic on whole sequences with a recurrent actor and
/// recurrent twin critics (RL²'s off-policy form), masked means and a sequence-level alpha.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/nn/parameters.hpp>
#include <simbelief/optim/block_adam.hpp>
#include <simbelief/rl/recurrent_actor.hpp>
#include <simbelief/rl/recurrent_critic.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/rl/sequence_replay.hpp>

#include <cmath>
#include <limits>

namespace simbelief {

/// sum_t m_t (q_t - y_t)^2 / sum_t m_t over the columns of one head's row: the masked mean squared
/// TD error of a sequence batch (0 when no step is valid).
template <class S>
double masked_squared_error(ConstMatrixRef<S> q, ConstMatrixRef<S> y, ConstMatrixRef<S> mask) {
  double sum = 0, count = 0;
  for (Index j = 0; j < q.size(); ++j) {
    const double m = double(mask.data()[j]), d = double(q.data()[j]) - double(y.data()[j]);
    sum += m * d * d;
    count += m;
  }
  return count > 0 ? sum / count : 0.0;
}

/// The automatic-temperature loss on a sequence batch, L(log alpha) = -exp(log alpha) (mean log pi
/// + H_target) with the masked mean log pi; its derivative in log alpha is the same expression.
struct AlphaLoss {
  double value = 0;
  double gradient = 0;  ///< dL/dlog alpha
};
inline AlphaLoss sequence_alpha_loss(double log_alpha, double masked_mean_log_prob, double target_entropy) {
  const double v = -std::exp(log_alpha) * (masked_mean_log_prob + target_entropy);
  return {v, v};
}

/// Soft actor-critic over whole meta-episodes (pomdp-baselines' recurrent SAC with separate actor
/// and critic RNNs; docs/baselines.md, "RL²"). On a MaskedSequenceBatch of B sequences, T steps,
/// inputs (a_{t-1}, r_{t-1}, o_t) for t = 0..T with a_{-1} = 0, r_{-1} = 0:
///   y_t = r_t + (1 - d_t) gamma (min_i Qbar_i(h_{t+1}, o_{t+1}, a~_{t+1}) - alpha log pi(a~_{t+1})),
///         a~ ~ pi over the whole sequence (no gradient), Qbar the target critic (trunk included);
///   L_Q = sum_t m_t [(Q1_t - y_t)^2 + (Q2_t - y_t)^2] / sum_t m_t   (BPTT through the critic's RNN);
///   L_pi = sum_t m_t [alpha log pi(a~_t) - min_i Q_i(h^Q_t, o_t, a~_t)] / sum_t m_t, a~_t
///         reparameterised (BPTT through the actor's RNN; the critic is not stepped by it);
///   with auto_entropy, L(log alpha) = -alpha (masked mean log pi + H_target), H_target = -|A|.
/// One update = critic step, actor step (on the stepped critic), alpha step, Polyak update of the
/// target critic. Numerical trouble is reported in the returned SACStats.
/// @tparam Net models Module (the policy and Q heads, e.g. MLP)
/// @tparam Rnn models RecurrentModule (e.g. GRU)
/// @throws ConfigError on an invalid Config
template <Module Net, RecurrentModule Rnn>
  requires std::same_as<typename Net::Scalar, typename Rnn::Scalar>
class RecurrentSAC {
 public:
  using Scalar = typename Net::Scalar;
  using S = Scalar;
  using Stats = SACStats;
  using Actor = RecurrentActor<Net, Rnn>;
  using Critic = RecurrentCritic<Net, Rnn>;
  using Batch = MaskedSequenceBatch<S>;

  struct Config {
    typename Actor::Config actor{};
    typename Critic::Config critic{};
    AdamConfig actor_optimizer{.lr = 3e-4};
    AdamConfig critic_optimizer{.lr = 3e-4};
    AdamConfig alpha_optimizer{.lr = 3e-4};
    double gamma = 0.9;            ///< pomdp-baselines' point robot (cheetah: 0.99)
    double tau = 0.005;            ///< Polyak factor of the target critic, in (0, 1]
    double alpha = 1.0;            ///< entropy temperature (initial value with auto_entropy: log alpha = 0)
    bool auto_entropy = true;      ///< learn alpha (pomdp-baselines' default)
    double target_entropy = std::numeric_limits<double>::quiet_NaN();  ///< NaN means -|A|
    double grad_clip_value = 0.0;  ///< > 0: clamp actor and critic gradient elements (SimBelief's matched 18)
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("actor", c.actor);
      v("critic", c.critic);
      v("actor_optimizer", c.actor_optimizer);
      v("critic_optimizer", c.critic_optimizer);
      v("alpha_optimizer", c.alpha_optimizer);
      v("gamma", c.gamma);
      v("tau", c.tau);
      v("alpha", c.alpha);
      v("auto_entropy", c.auto_entropy);
      v("target_entropy", c.target_entropy);
      v("grad_clip_value", c.grad_clip_value);
    }
  };

  /// The actor, then the critic, from rng; the target critic is a copy of the critic.
  RecurrentSAC(Dims dims, Config config, Rng& rng)
      : config_(validated(std::move(config))), dims_(dims), actor_(dims, config_.actor, rng),
        critic_(dims, config_.critic, rng), target_critic_(critic_),
        actor_optim_(actor_, config_.actor_optimizer), critic_optim_(critic_, config_.critic_optimizer),
        alpha_optim_(1, config_.alpha_optimizer) {
    log_alpha_ = Vector<S>::Constant(1, S(std::log(config_.alpha)));
    alpha_grad_ = Vector<S>::Zero(1);
    target_entropy_ = std::isnan(config_.target_entropy) ? -double(dims.act) : config_.target_entropy;
  }

  /// Critic step, actor step, alpha step, target update. Draws the target's and the actor's noise from rng.
  SACStats update(const Batch& batch, Rng& rng, const Compute& compute = Compute{}) {
    SACStats stats;
    critic_gradients(batch, rng, stats, compute);
    clip_and_step(critic_, critic_optim_);
    // The actor is unchanged since the target pass, so its trunk pass serves the actor step too.
    actor_gradients(batch, rng, stats, compute, ActorPass::reuse_target_pass);
    clip_and_step(actor_, actor_optim_);
    if (config_.auto_entropy) {
      const AlphaLoss a = sequence_alpha_loss(double(log_alpha_[0]), stats.log_prob_mean, target_entropy_);
      stats.alpha_loss = a.value;
      alpha_grad_[0] = S(a.gradient);
      alpha_optim_.step(log_alpha_, alpha_grad_);
      stats.finite = stats.finite && std::isfinite(double(log_alpha_[0]));
    }
    target_critic_.soft_update_from(critic_, S(config_.tau));
    return stats;
  }

  /// Sets the critic's gradients to dL_Q/dtheta (no step); y from the target critic and a
  /// detached actor pass over all T+1 inputs.
  void critic_gradients(const Batch& batch, Rng& rng, SACStats& stats, const Compute& compute = Compute{}) {
    const Matrix<S>& q = critic_forward_with_target(batch, rng, compute);
    const Index TB = batch.steps * batch.sequences;
    const double count = std::max(double(batch.mask.sum()), 1.0);
    dq_.setZero(2, q.cols());  // the padded step T carries no loss
    dq_.row(0).head(TB) = (q.row(0).head(TB) - target_).cwiseProduct(batch.mask);
    dq_.row(1).head(TB) = (q.row(1).head(TB) - target_).cwiseProduct(batch.mask);
    stats.alpha = double(current_alpha());
    stats.q_loss = double(dq_.row(0).squaredNorm() + dq_.row(1).squaredNorm()) / count;
    stats.q_mean = double(q.row(0).head(TB).cwiseProduct(batch.mask).sum()) / count;
    dq_ *= S(2 / count);
    critic_.zero_grad();
    critic_.backward(dq_, compute);
    stats.critic_grad_norm = gradient_norm(critic_);
    stats.finite = stats.finite && std::isfinite(stats.q_loss) && std::isfinite(stats.critic_grad_norm);
  }

  /// Sets the actor's gradients to dL_pi/dtheta (no step; the critic's gradients are untouched).
  void actor_gradients(const Batch& batch, Rng& rng, SACStats& stats, const Compute& compute = Compute{}) {
    actor_gradients(batch, rng, stats, compute, ActorPass::fresh);
  }

  /// L_Q without gradients; uses rng exactly as critic_gradients (tests).
  double critic_loss(const Batch& batch, Rng& rng, const Compute& compute = Compute{}) {
    const Matrix<S>& q = critic_forward_with_target(batch, rng, compute);
    const Index TB = batch.steps * batch.sequences;
    return masked_squared_error<S>(q.row(0).head(TB), target_, batch.mask) +
           masked_squared_error<S>(q.row(1).head(TB), target_, batch.mask);
  }
  /// L_pi without gradients; uses rng exactly as actor_gradients (tests).
  double actor_loss(const Batch& batch, Rng& rng, const Compute& compute = Compute{}) {
    const PolicySample<S>& sample = actor_pass(batch, rng, compute, ActorPass::fresh);
    const Matrix<S>& q = critic_.forward(prev_action_, prev_reward_, batch.obs, sample.action, batch.sequences, compute);
    return policy_loss_terms(batch, sample, q, false).loss(double(current_alpha()));
  }

  /// The bootstrap targets y of the last critic pass (1 x TB).
  const Matrix<S>& last_target() const noexcept { return target_; }
  /// The inputs of the last pass: a_{t-1} (A x (T+1)B) and r_{t-1} (1 x (T+1)B), zero at t = 0.
  const Matrix<S>& previous_actions() const noexcept { return prev_action_; }
  const Matrix<S>& previous_rewards() const noexcept { return prev_reward_; }

  S current_alpha() const { return std::exp(log_alpha_[0]); }
  double target_entropy() const noexcept { return target_entropy_; }
  Actor& actor() noexcept { return actor_; }
  const Actor& actor() const noexcept { return actor_; }
  Critic& critic() noexcept { return critic_; }
  Critic& target_critic() noexcept { return target_critic_; }
  const Config& config() const noexcept { return config_; }
  Dims dims() const noexcept { return dims_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("actor", actor_);
    ar("critic", critic_);
    ar("target_critic", target_critic_);
    ar("actor_optimizer", actor_optim_);
    ar("critic_optimizer", critic_optim_);
    ar("alpha_optimizer", alpha_optim_);
    ar("log_alpha", log_alpha_);
  }

 private:
  static Config validated(Config c) {
    constexpr const char* where = "RecurrentSAC::Config";
    detail::require_soft_actor_critic_fields(c, where);
    return c;
  }

  // Every pass runs all T+1 inputs (t = 0..T), so that the networks' buffers keep one shape (no
  // allocation after the first update); step T is what the targets need and weighs 0 in the losses.
  // a_{t-1}, r_{t-1}: zero first, then the batch's; the critic's current action at T is a zero pad.
  void prepare_inputs(const Batch& batch) {
    const Index B = batch.sequences, TB = batch.steps * B;
    SIMBELIEF_ASSERT(batch.obs.cols() == TB + B && batch.action.cols() == TB && batch.mask.cols() == TB,
                     "RecurrentSAC: inconsistent MaskedSequenceBatch");
    prev_action_.resize(dims_.act, TB + B);
    prev_reward_.resize(1, TB + B);
    prev_action_.leftCols(B).setZero();
    prev_reward_.leftCols(B).setZero();
    prev_action_.rightCols(TB) = batch.action;
    prev_reward_.rightCols(TB) = batch.reward;
    action_.resize(dims_.act, TB + B);
    action_.leftCols(TB) = batch.action;
    action_.rightCols(B).setZero();
  }

  enum class ActorPass { fresh, reuse_target_pass };

  // a~_t ~ pi over the whole sequence, reparameterised and cached for backward; reuse_target_pass
  // resamples on the trunk pass of the last critic_forward_with_target (same batch, actor unchanged).
  const PolicySample<S>& actor_pass(const Batch& batch, Rng& rng, const Compute& compute, ActorPass pass) {
    if (pass == ActorPass::reuse_target_pass) return actor_.resample_sequence(rng, compute);
    prepare_inputs(batch);
    return actor_.sample_sequence(prev_action_, prev_reward_, batch.obs, batch.sequences, rng, compute);
  }

  // The masked sums of L_pi over the valid steps; with `gradient`, also dL_pi/d[Q1; Q2] into dq_.
  struct PolicyLossTerms {
    double min_q_sum = 0, log_prob_sum = 0, count = 1;
    double log_prob_mean() const { return log_prob_sum / count; }
    double loss(double alpha) const { return alpha * log_prob_mean() - min_q_sum / count; }
  };
  PolicyLossTerms policy_loss_terms(const Batch& batch, const PolicySample<S>& sample, const Matrix<S>& q,
                                    bool gradient) {
    const Index TB = batch.steps * batch.sequences;
    PolicyLossTerms terms;
    terms.count = std::max(double(batch.mask.sum()), 1.0);
    if (gradient) dq_.setZero(2, q.cols());
    for (Index j = 0; j < TB; ++j) {
      const S m = batch.mask(0, j), a = q(0, j), b = q(1, j);
      terms.min_q_sum += double(m) * double(std::min(a, b));
      terms.log_prob_sum += double(m) * double(sample.log_prob(0, j));
      if (gradient) {
        // d/dQ_i of -min(Q1, Q2): the smaller critic (ties split, as torch.min does).
        const S w = m / S(terms.count);
        dq_(0, j) = a < b ? -w : (a == b ? S(-0.5) * w : S(0));
        dq_(1, j) = b < a ? -w : (a == b ? S(-0.5) * w : S(0));
      }
    }
    return terms;
  }

  void actor_gradients(const Batch& batch, Rng& rng, SACStats& stats, const Compute& compute, ActorPass pass) {
    const Index TB = batch.steps * batch.sequences;
    const S alpha = current_alpha();
    const PolicySample<S>& sample = actor_pass(batch, rng, compute, pass);
    const Matrix<S>& q = critic_.forward(prev_action_, prev_reward_, batch.obs, sample.action, batch.sequences, compute);
    const PolicyLossTerms terms = policy_loss_terms(batch, sample, q, true);
    const Matrix<S>& d_action = critic_.backward_action(dq_, compute);
    d_log_prob_.setZero(1, q.cols());
    d_log_prob_.leftCols(TB) = batch.mask * (alpha / S(terms.count));
    stats.log_prob_mean = terms.log_prob_mean();
    stats.policy_loss = terms.loss(double(alpha));
    actor_.zero_grad();
    actor_.backward_sequence(d_action, d_log_prob_, compute);
    stats.policy_grad_norm = gradient_norm(actor_);
    stats.finite = stats.finite && std::isfinite(stats.policy_loss) && std::isfinite(stats.policy_grad_norm);
  }

  const Matrix<S>& critic_forward_with_target(const Batch& batch, Rng& rng, const Compute& compute) {
    const Index B = batch.sequences, TB = batch.steps * B;
    prepare_inputs(batch);
    const S alpha = current_alpha();
    const PolicySample<S>& next = actor_.sample_sequence_detached(prev_action_, prev_reward_, batch.obs, B, rng, compute);
    next_action_ = next.action;
    next_log_prob_ = next.log_prob;
    const Matrix<S>& min_next = target_critic_.min_q(prev_action_, prev_reward_, batch.obs, next_action_, B, compute);
    target_.resize(1, TB);
    target_.array() = batch.reward.array() + (S(1) - batch.terminal.array()) * S(config_.gamma) *
                                                 (min_next.rightCols(TB).array() - alpha * next_log_prob_.rightCols(TB).array());
    return critic_.forward(prev_action_, prev_reward_, batch.obs, action_, B, compute);
  }

  template <class C>
  static double gradient_norm(C& c) {
    double n2 = 0;
    for (std::size_t i = 0; i < c.num_parameter_blocks(); ++i) n2 += double(c.gradients(i).squaredNorm());
    return std::sqrt(n2);
  }
  template <class C>
  void clip_and_step(C& c, BlockAdam<S>& optim) {
    if (config_.grad_clip_value > 0)
      for (std::size_t i = 0; i < c.num_parameter_blocks(); ++i) clip_by_value(c.gradients(i), S(config_.grad_clip_value));
    optim.step(c);
  }

  Config config_;
  Dims dims_;
  Actor actor_;
  Critic critic_, target_critic_;
  BlockAdam<S> actor_optim_, critic_optim_;
  BasicAdam<S> alpha_optim_;
  Vector<S> log_alpha_, alpha_grad_;
  double target_entropy_ = 0;
  Matrix<S> prev_action_, prev_reward_, action_, next_action_, next_log_prob_, target_, dq_, d_log_prob_;
};

static_assert(ParameterBlocks<RecurrentTrunk<GRU>>);
static_assert(ParameterBlocks<RecurrentActor<MLP, GRU>>);
static_assert(ParameterBlocks<RecurrentCritic<MLP, GRU>>);
static_assert(HasScalarAndConfig<RecurrentSAC<MLP, GRU>>);

}  // namespace simbelief
