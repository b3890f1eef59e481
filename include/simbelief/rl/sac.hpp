// SPDX-License-Identifier: MIT
/// @file
/// @brief SAC<Policy, Critic>: soft actor-critic with twin critics, Polyak targets and optional
/// automatic entropy tuning.
#pragma once
#include <simbelief/core/batch.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/nn/parameters.hpp>
#include <simbelief/optim/adam.hpp>

#include <cmath>
#include <limits>

namespace simbelief {

/// What one SAC update reports. Numerical trouble is reported here (finite = false), never thrown.
struct SACStats {
  double q_loss = 0;          ///< MSE(Q1, y) + MSE(Q2, y)
  double policy_loss = 0;     ///< mean(alpha log pi - min Q)
  double alpha = 0;           ///< alpha used in this update
  double alpha_loss = 0;      ///< -mean(log_alpha (log pi + target_entropy)); 0 when alpha is fixed
  double q_mean = 0;          ///< mean of Q1 on the batch
  double log_prob_mean = 0;   ///< mean log pi of the actor-step sample
  double critic_grad_norm = 0;  ///< L2 norm of both critics' gradients before clipping
  double policy_grad_norm = 0;  ///< L2 norm of the policy gradient before clipping
  bool finite = true;         ///< every loss and gradient norm above is finite
};

/// sum += weight * x, fieldwise (UpdateStatistics).
inline void accumulate_stats(SACStats& sum, const SACStats& x, double weight) {
  sum.q_loss += weight * x.q_loss, sum.policy_loss += weight * x.policy_loss, sum.alpha += weight * x.alpha;
  sum.alpha_loss += weight * x.alpha_loss, sum.q_mean += weight * x.q_mean;
  sum.log_prob_mean += weight * x.log_prob_mean;
  sum.critic_grad_norm += weight * x.critic_grad_norm, sum.policy_grad_norm += weight * x.policy_grad_norm;
  sum.finite = sum.finite && x.finite;
}
/// Fieldwise maximum that keeps a NaN (UpdateStatistics).
inline void keep_maxima(SACStats& max, const SACStats& x) {
  using detail::max_keeping_nan;
  max.q_loss = max_keeping_nan(max.q_loss, x.q_loss), max.policy_loss = max_keeping_nan(max.policy_loss, x.policy_loss);
  max.alpha = max_keeping_nan(max.alpha, x.alpha), max.alpha_loss = max_keeping_nan(max.alpha_loss, x.alpha_loss);
  max.q_mean = max_keeping_nan(max.q_mean, x.q_mean);
  max.log_prob_mean = max_keeping_nan(max.log_prob_mean, x.log_prob_mean);
  max.critic_grad_norm = max_keeping_nan(max.critic_grad_norm, x.critic_grad_norm);
  max.policy_grad_norm = max_keeping_nan(max.policy_grad_norm, x.policy_grad_norm);
  max.finite = max.finite && x.finite;
}

namespace detail {
/// The checks every soft actor-critic Config shares (SAC, RecurrentSAC): gamma, tau, alpha, the
/// target entropy and the clipping value.
template <class C>
void require_soft_actor_critic_fields(const C& c, const char* where) {
  require(c.gamma >= 0 && c.gamma <= 1, where, "gamma", "must be in [0, 1]", c.gamma);
  require(c.tau > 0 && c.tau <= 1, where, "tau", "must be in (0, 1]", c.tau);
  require(finite_positive(c.alpha), where, "alpha", "must be finite and > 0", c.alpha);
  require(!std::isinf(c.target_entropy), where, "target_entropy", "must be finite or NaN (= -|A|)", c.target_entropy);
  require(c.grad_clip_value >= 0 && std::isfinite(c.grad_clip_value), where, "grad_clip_value",
          "must be finite and >= 0 (0 = off)", c.grad_clip_value);
}
}  // namespace detail

/// Soft Actor-Critic (Haarnoja et al. 2018) as SimBelief uses it (docs/algorithm.md §1.9-1.10, §3.6, §4):
///   y = r + (1 - d) gamma (min_i Q'_i(x', a') - alpha log pi(a'|x')),  a' ~ pi(.|x')
///   L_Q = mean (Q1(x,a) - y)^2 + mean (Q2(x,a) - y)^2
///   L_pi = mean (alpha log pi(a~|x) - min_i Q_i(x, a~)),  a~ ~ pi(.|x) reparameterised
///   (auto entropy) L_alpha = -mean log_alpha (log pi + H_target), H_target = -|A| by default.
/// One update = critic step (optional elementwise gradient clamp), Polyak update of both targets,
/// actor step (critics frozen: only dQ/da is computed), then the alpha step.
/// @code{.bib} @article{haarnoja2018sac, title={Soft Actor-Critic Algorithms and Applications}, journal={arXiv:1812.05905}, year={2018}} @endcode
/// @tparam Policy models StochasticPolicy, e.g. TanhGaussianPolicy<MLP>
/// @tparam Critic models TwinQFunction, e.g. TwinCritic<MLP>
/// @throws ConfigError on an invalid Config
template <StochasticPolicy Policy, TwinQFunction Critic>
  requires std::same_as<typename Policy::Scalar, typename Critic::Scalar>
class SAC {
 public:
  using Scalar = typename Policy::Scalar;
  using S = Scalar;
  using Stats = SACStats;
  struct Config {
    typename Policy::Config policy{};   ///< actor network
    typename Critic::Config critic{};   ///< twin critic networks
    AdamConfig policy_optimizer{};      ///< reference: lr 7e-5 (point, panda) / 3e-4 (cheetah)
    AdamConfig critic_optimizer{};      ///< one Adam over both critics (elementwise, so per-critic is identical)
    AdamConfig alpha_optimizer{};       ///< for log_alpha when auto_entropy
    double gamma = 0.99;                ///< discount, in [0, 1]
    double tau = 0.005;                 ///< Polyak factor of the target critics, in (0, 1]
    double alpha = 0.2;                 ///< entropy temperature (initial value if auto_entropy), > 0
    bool auto_entropy = false;          ///< learn alpha (the reference keeps it fixed)
    double target_entropy = std::numeric_limits<double>::quiet_NaN();  ///< NaN means -|A|
    double grad_clip_value = 0.0;       ///< > 0: clamp actor and critic gradient elements (reference 18)
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("policy", c.policy);
      v("critic", c.critic);
      v("policy_optimizer", c.policy_optimizer);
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

  SAC(Dims dims, Config config, Rng& rng)
      : config_(validated(std::move(config), dims)), dims_(dims), policy_(dims, config_.policy, rng),
        critic_(dims, config_.critic, rng),
        policy_optim_(policy_.parameters().size(), config_.policy_optimizer),
        critic_optim1_(critic_.parameters(0).size(), config_.critic_optimizer),
        critic_optim2_(critic_.parameters(1).size(), config_.critic_optimizer),
        alpha_optim_(1, config_.alpha_optimizer) {
    log_alpha_ = Vector<S>::Constant(1, S(std::log(config_.alpha)));
    alpha_grad_ = Vector<S>::Zero(1);
    target_entropy_ = std::isnan(config_.target_entropy) ? -double(dims.act) : config_.target_entropy;
  }

  /// Multiplies the actor's and both critics' learning rates by `scale` (finite, > 0) from the next
  /// step on (alpha's stays): MetaTrainer's late decay. Not stored in checkpoints; the schedule
  /// sets it again from the iteration on resume.
  void set_learning_rate_scale(double scale) {
    policy_optim_.set_lr_scale(scale);
    critic_optim1_.set_lr_scale(scale);
    critic_optim2_.set_lr_scale(scale);
  }
  double learning_rate_scale() const noexcept { return policy_optim_.lr_scale(); }

  /// Critic step, target update, actor step (and alpha step). No allocation after the first call.
  /// `compute` (e.g. an ExecutionContext's) says where the products run and at which precision.
  SACStats update(const Batch<S>& batch, Rng& rng, const Compute& compute = Compute{}) {
    SACStats stats;
    update_critic(batch, rng, stats, false, compute);
    update_actor(batch.obs, rng, stats, false, compute);
    return stats;
  }

  /// Critic step and Polyak update only (SimBelief interleaves its representation step here).
  /// With `obs_gradient`, also keeps dL_Q/dobs in critic_obs_gradient() (offset modes train a
  /// network through the observation).
  void update_critic(const Batch<S>& batch, Rng& rng, SACStats& stats, bool obs_gradient = false,
                     const Compute& compute = Compute{}) {
    critic_gradients(batch, rng, stats, obs_gradient, compute);
    if (config_.grad_clip_value > 0) {
      clip_by_value(critic_.gradients(0), S(config_.grad_clip_value));
      clip_by_value(critic_.gradients(1), S(config_.grad_clip_value));
    }
    critic_optim1_.step(critic_.parameters(0), critic_.gradients(0));
    critic_optim2_.step(critic_.parameters(1), critic_.gradients(1));
    critic_.soft_update(S(config_.tau));
  }

  /// Actor step (critics frozen) and, with auto_entropy, the alpha step. With `obs_gradient`,
  /// also computes dL_pi/dobs, available from `actor_obs_gradient()` (for beliefs trained by L_pi).
  void update_actor(ConstMatrixRef<S> obs, Rng& rng, SACStats& stats, bool obs_gradient = false,
                    const Compute& compute = Compute{}) {
    begin_actor_update(obs, rng, compute);
    finish_actor_update(obs, stats, obs_gradient, compute);
  }

  /// update_actor in two parts, for callers that run other work beside the second one:
  /// begin_actor_update draws a ~ pi(.|obs), which is all of the step's use of rng;
  /// finish_actor_update (same obs, unchanged in between) does the rest and never touches rng.
  void begin_actor_update(ConstMatrixRef<S> obs, Rng& rng, const Compute& compute = Compute{}) {
    actor_sample_ = &policy_.sample(obs, rng, compute);
  }
  void finish_actor_update(ConstMatrixRef<S> obs, SACStats& stats, bool obs_gradient = false,
                           const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(actor_sample_ != nullptr, "SAC::finish_actor_update: call begin_actor_update first");
    actor_gradients_from_sample(obs, stats, obs_gradient, compute);
    if (config_.grad_clip_value > 0) clip_by_value(policy_.gradients(), S(config_.grad_clip_value));
    policy_optim_.step(policy_.parameters(), policy_.gradients());
    if (config_.auto_entropy) {
      // dL_alpha/dlog_alpha = -mean(log pi + H_target); the log-prob is a constant here.
      const double g = -(stats.log_prob_mean + target_entropy_);
      alpha_grad_[0] = S(g);
      stats.alpha_loss = double(log_alpha_[0]) * g;
      alpha_optim_.step(log_alpha_, alpha_grad_);
      stats.finite = stats.finite && std::isfinite(double(log_alpha_[0]));
    }
  }

  /// Sets the critics' gradients to dL_Q/dtheta on `batch` (no optimizer step). Draws a' from rng.
  void critic_gradients(const Batch<S>& batch, Rng& rng, SACStats& stats, bool obs_gradient = false,
                        const Compute& compute = Compute{}) {
    const Index n = batch.size();
    const Matrix<S>& q = critic_forward_with_target(batch, rng, compute);
    dq_.resize(2, n);
    dq_.row(0) = q.row(0) - target_;
    dq_.row(1) = q.row(1) - target_;
    stats.alpha = double(current_alpha());
    stats.q_loss = double(dq_.row(0).squaredNorm() + dq_.row(1).squaredNorm()) / double(n);
    stats.q_mean = double(q.row(0).mean());
    dq_ *= S(2) / S(n);  // d/dQ of a mean squared error
    critic_.zero_grad();
    if (obs_gradient) {
      if constexpr (requires { critic_.backward_with_input(dq_, compute); }) {
        critic_obs_gradient_ = critic_.backward_with_input(dq_, compute).topRows(dims_.obs);
      } else {
        critic_.backward(dq_, compute);
        critic_obs_gradient_ = critic_.backward_input(dq_, compute).topRows(dims_.obs);
      }
    } else {
      critic_.backward(dq_, compute);
    }
    stats.critic_grad_norm = std::sqrt(double(critic_.gradients(0).squaredNorm() + critic_.gradients(1).squaredNorm()));
    stats.finite = stats.finite && std::isfinite(stats.q_loss) && std::isfinite(stats.critic_grad_norm);
  }

  /// Sets the policy's gradients to dL_pi/dtheta (critics frozen; no optimizer step), and with
  /// `obs_gradient` also dL_pi/dobs (see actor_obs_gradient()).
  void actor_gradients(ConstMatrixRef<S> obs, Rng& rng, SACStats& stats, bool obs_gradient = false,
                       const Compute& compute = Compute{}) {
    begin_actor_update(obs, rng, compute);
    actor_gradients_from_sample(obs, stats, obs_gradient, compute);
  }

  /// dL_Q/dobs from the last critic step run with obs_gradient = true.
  const Matrix<S>& critic_obs_gradient() const noexcept { return critic_obs_gradient_; }

  /// dL_pi/dobs from the last actor step run with obs_gradient = true.
  const Matrix<S>& actor_obs_gradient() const noexcept { return actor_obs_gradient_; }

  /// L_Q on `batch` without gradients (tests, diagnostics). Uses rng exactly as critic_gradients.
  double critic_loss(const Batch<S>& batch, Rng& rng, const Compute& compute = Compute{}) {
    const Matrix<S>& q = critic_forward_with_target(batch, rng, compute);
    return double((q.row(0) - target_).squaredNorm() + (q.row(1) - target_).squaredNorm()) / double(batch.size());
  }

  /// L_pi on `obs` without gradients. Uses rng exactly as actor_gradients.
  double actor_loss(ConstMatrixRef<S> obs, Rng& rng, const Compute& compute = Compute{}) {
    const PolicySample<S>& sample = policy_.sample(obs, rng, compute);
    const Matrix<S>& q = critic_.forward(obs, sample.action, compute);
    return double(current_alpha()) * double(sample.log_prob.mean()) - double(q.colwise().minCoeff().mean());
  }

  /// The bootstrap target y of the last critic step (1 x B).
  const Matrix<S>& last_target() const noexcept { return target_; }

  S current_alpha() const { return std::exp(log_alpha_[0]); }
  double target_entropy() const noexcept { return target_entropy_; }
  Policy& policy() noexcept { return policy_; }
  const Policy& policy() const noexcept { return policy_; }
  Critic& critic() noexcept { return critic_; }
  const Config& config() const noexcept { return config_; }
  Dims dims() const noexcept { return dims_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("policy", policy_);
    ar("critic", critic_);
    ar("policy_optimizer", policy_optim_);
    ar("critic_optimizer1", critic_optim1_);
    ar("critic_optimizer2", critic_optim2_);
    ar("alpha_optimizer", alpha_optim_);
    ar("log_alpha", log_alpha_);
  }

 private:
  // actor_gradients after the draw: critics frozen, from the sample of begin_actor_update.
  void actor_gradients_from_sample(ConstMatrixRef<S> obs, SACStats& stats, bool obs_gradient,
                                   const Compute& compute) {
    const Index n = obs.cols();
    const S alpha = current_alpha();
    const PolicySample<S>& sample = *actor_sample_;
    const Matrix<S>& q = critic_.forward(obs, sample.action, compute);
    // d/dQ_i of -mean(min(Q1, Q2)): the smaller critic gets -1/n (ties split, as torch.min does).
    dq_.resize(2, n);
    double min_q_sum = 0;
    for (Index j = 0; j < n; ++j) {
      const S a = q(0, j), b = q(1, j);
      min_q_sum += double(std::min(a, b));
      dq_(0, j) = a < b ? S(-1) / S(n) : (a == b ? S(-0.5) / S(n) : S(0));
      dq_(1, j) = b < a ? S(-1) / S(n) : (a == b ? S(-0.5) / S(n) : S(0));
    }
    const Matrix<S>& d_action = critic_.backward_action(dq_, compute);
    d_log_prob_.setConstant(1, n, alpha / S(n));
    stats.log_prob_mean = double(sample.log_prob.mean());
    stats.policy_loss = double(alpha) * stats.log_prob_mean - min_q_sum / double(n);
    policy_.zero_grad();
    if (obs_gradient) {
      actor_obs_gradient_ = policy_.backward(d_action, d_log_prob_, compute);
    } else if constexpr (requires { policy_.backward_parameters(d_action, d_log_prob_, compute); }) {
      policy_.backward_parameters(d_action, d_log_prob_, compute);
    } else {
      policy_.backward(d_action, d_log_prob_, compute);
    }
    stats.policy_grad_norm = double(policy_.gradients().norm());
    stats.finite = stats.finite && std::isfinite(stats.policy_loss) && std::isfinite(stats.policy_grad_norm);
    actor_sample_ = nullptr;  // one finish per draw
  }

  const Matrix<S>& critic_forward_with_target(const Batch<S>& batch, Rng& rng, const Compute& compute) {
    const S alpha = current_alpha();
    // Bootstrap target, no gradient: y = r + (1 - d) gamma (min Q'(x', a') - alpha log pi(a'|x')).
    const PolicySample<S>& next = policy_.sample_detached(batch.next_obs, rng, compute);
    const Matrix<S>& min_next_q = critic_.min_target_q(batch.next_obs, next.action, compute);
    target_.resize(1, batch.size());
    target_.array() = batch.reward.array() + (S(1) - batch.terminal.array()) * S(config_.gamma) *
                                                 (min_next_q.array() - alpha * next.log_prob.array());
    return critic_.forward(batch.obs, batch.action, compute);
  }

  static Config validated(Config c, Dims dims) {
    constexpr const char* where = "SAC::Config";
    detail::require(dims.obs > 0, "SAC", "dims.obs", "must be > 0", dims.obs);
    detail::require(dims.act > 0, "SAC", "dims.act", "must be > 0", dims.act);
    detail::require_soft_actor_critic_fields(c, where);
    return c;
  }

  Config config_;
  Dims dims_;
  Policy policy_;
  Critic critic_;
  BasicAdam<S> policy_optim_, critic_optim1_, critic_optim2_, alpha_optim_;
  Vector<S> log_alpha_, alpha_grad_;
  double target_entropy_ = 0;
  Matrix<S> target_, dq_, d_log_prob_, actor_obs_gradient_, critic_obs_gradient_;
  const PolicySample<S>* actor_sample_ = nullptr;  // the policy's cached sample of the current actor step
};

}  // namespace simbelief
