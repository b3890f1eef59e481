// SPDX-License-Identifier: MIT
/// @file
/// @brief HyperXLearner: the HyperX baseline in its off-policy (SAC) form (docs/baselines.md,
/// "HyperX"): a belief learner (VariBAD's, by the presets) whose SAC rewards carry two exploration
/// bonuses, the hyper-state novelty of random network distillation and the VAE's reward error.
#pragma once
#include <simbelief/belief/bisim_belief_learner.hpp>
#include <simbelief/core/training_progress.hpp>
#include <simbelief/distributions/diagonal_gaussian.hpp>
#include <simbelief/exploration/discounted_return.hpp>
#include <simbelief/exploration/linear_anneal.hpp>
#include <simbelief/exploration/random_network_distillation.hpp>
#include <simbelief/exploration/running_mean_std.hpp>
#include <simbelief/rl/task_replay.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace simbelief {

/// The exploration bonuses of HyperX (Zintgraf et al., 2021) and their schedule. Defaults: HyperX's
/// sparse point-robot config (args_pointrobot_sparse_hyperx.py).
struct HyperXBonusConfig {
  double hyper_state_weight = 0.01;  ///< w_hs, the RND bonus on the hyper-state (o', b') (0: off, no RND update)
  double vae_error_weight = 0.1;     ///< w_vae, the reward decoder's square error under b' (0: off)
  /// Each bonus is divided by the running standard deviation of its discounted return along the
  /// collected meta-episodes, R <- gamma R + bonus (HyperX: the policy's gamma, 0.99 on the point robot).
  double normaliser_gamma = 0.99;
  double clip = 0;                   ///< |normalised bonus| capped at this; 0: no cap (HyperX: none on the point robot)
  bool anneal = true;                ///< w(t) = 1 - env_steps / anneal_env_steps, from 1 to 0; false: w = 1
  Index anneal_env_steps = 0;        ///< the anneal's length; 0: the run's total env steps
  /// HyperX's code pretrains the RND with the anneal at its end, so its first policy update has no
  /// bonus; true copies that (w = 0 during iteration 0).
  bool zero_first_iteration_weight = false;
  Index rnd_updates_per_iteration = 1;  ///< predictor steps at the start of every iteration (rnd_update_frequency 1)
  Index rnd_episodes = 11;              ///< meta-episodes per predictor step, from this iteration's tasks (HyperX: 11)
  Index rnd_steps_per_episode = 11;     ///< hyper-states per meta-episode, uniform with replacement
  std::vector<Index> state_indices{};   ///< the observation rows the RND sees (state_expl_idx); empty: all
  BasicRandomNetworkDistillation<float>::Config rnd{};  ///< prior 64-embedders, [256, 256] -> 128, scale 10, lr 1e-4

  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, HyperXBonusConfig>
  friend void describe(V& v, Self& c) {
    v("hyper_state_weight", c.hyper_state_weight);
    v("vae_error_weight", c.vae_error_weight);
    v("normaliser_gamma", c.normaliser_gamma);
    v("clip", c.clip);
    v("anneal", c.anneal);
    v("anneal_env_steps", c.anneal_env_steps);
    v("zero_first_iteration_weight", c.zero_first_iteration_weight);
    v("rnd_updates_per_iteration", c.rnd_updates_per_iteration);
    v("rnd_episodes", c.rnd_episodes);
    v("rnd_steps_per_episode", c.rnd_steps_per_episode);
    v("state_indices", c.state_indices);
    v("rnd", c.rnd);
  }
};

/// What one RL update of a HyperXLearner reports: the base learner's statistics and the bonuses of
/// its batch.
struct HyperXStats : LatentStats {
  double hyper_state_bonus = 0;  ///< mean raw RND bonus of the batch's rows
  double vae_error_bonus = 0;    ///< mean raw VAE reward error of the batch's rows
  double bonus_weight = 0;       ///< the anneal's w(t) during this update
  double intrinsic_reward = 0;   ///< mean of what was added to the rewards
  double rnd_loss = 0;           ///< the predictor's loss at this iteration's last RND step
};

/// sum += weight * x, fieldwise (UpdateStatistics).
inline void accumulate_stats(HyperXStats& sum, const HyperXStats& x, double weight) {
  accumulate_stats(static_cast<LatentStats&>(sum), static_cast<const LatentStats&>(x), weight);
  sum.hyper_state_bonus += weight * x.hyper_state_bonus, sum.vae_error_bonus += weight * x.vae_error_bonus;
  sum.bonus_weight += weight * x.bonus_weight, sum.intrinsic_reward += weight * x.intrinsic_reward;
  sum.rnd_loss += weight * x.rnd_loss;
}
/// Fieldwise maximum that keeps a NaN (UpdateStatistics).
inline void keep_maxima(HyperXStats& max, const HyperXStats& x) {
  using detail::max_keeping_nan;
  keep_maxima(static_cast<LatentStats&>(max), static_cast<const LatentStats&>(x));
  max.hyper_state_bonus = max_keeping_nan(max.hyper_state_bonus, x.hyper_state_bonus);
  max.vae_error_bonus = max_keeping_nan(max.vae_error_bonus, x.vae_error_bonus);
  max.bonus_weight = max_keeping_nan(max.bonus_weight, x.bonus_weight);
  max.intrinsic_reward = max_keeping_nan(max.intrinsic_reward, x.intrinsic_reward);
  max.rnd_loss = max_keeping_nan(max.rnd_loss, x.rnd_loss);
}
/// metrics.jsonl: the base learner's fields, then the bonuses' means over the iteration.
template <class V>
void describe_metrics(V& v, const HyperXStats& mean, const HyperXStats& max) {
  describe_metrics(v, static_cast<const LatentStats&>(mean), static_cast<const LatentStats&>(max));
  v("hyper_state_bonus", mean.hyper_state_bonus), v("vae_error_bonus", mean.vae_error_bonus);
  v("bonus_weight", mean.bonus_weight), v("intrinsic_reward", mean.intrinsic_reward);
  v("rnd_loss", mean.rnd_loss);
}

/// HyperX's VAE-error bonus of one transition: (r_hat - r)^2, the reward decoder's square error under
/// the belief that has already seen the transition.
inline double vae_error_bonus(double predicted_reward, double reward) noexcept {
  return (predicted_reward - reward) * (predicted_reward - reward);
}
/// What HyperX trains SAC on: r + w (w_hs bonus_hs / sigma_hs + w_vae bonus_vae / sigma_vae), each
/// normalised bonus already divided by its running std (and capped where configured).
inline double hyperx_reward(double reward, double weight, double hyper_state_weight, double normalised_hyper_state,
                            double vae_error_weight, double normalised_vae_error) noexcept {
  return reward + weight * (hyper_state_weight * normalised_hyper_state + vae_error_weight * normalised_vae_error);
}

/// HyperX (Zintgraf et al., 2021) off policy: a belief learner whose agent batches carry
///   r' = r + w(t) (w_hs beta_hs / sigma_hs + w_vae beta_vae / sigma_vae)
/// in place of r (HyperX's total reward, its Sec. 4), with no gradient into anything.
/// - beta_hs(o', b') = (1/D) ||f_bar(o', b') - f(o', b')||^2, random network distillation on the
///   hyper-state: the next observation before any reset and the belief b' = [mu_r, logvar_r] after
///   the transition, read from the stored row. Its predictor f takes `rnd_updates_per_iteration`
///   steps at the start of every iteration on hyper-states of the iteration's tasks, with beliefs
///   recomputed by the current encoder.
/// - beta_vae = (p_phi(z', o') - r)^2 with one z' ~ b' per row (the learner's own bonus stream).
/// - sigma_*: the running std of each bonus's discounted return along the collected meta-episodes
///   (reset at the BAMDP end), updated once per collected meta-episode with the then-current nets.
/// - w(t) = 1 - env_steps / total_env_steps with the env steps collected before the iteration, set
///   at its start (HyperX: the frames before the update's rollout), so the last iteration's w is
///   one iteration's share, not 0.
/// The bonuses are computed when the trainer prepares an RL batch, with the current RND and the
/// reward decoder as it was at the start of the iteration (a copy: the VAE updates may run beside
/// the RL updates), so they follow the nets as HyperX's "current RND, current decoder" rewards do.
/// Evaluation returns never contain them. Everything else (acting, the VAE, the agent's input) is
/// the base learner's; with the presets (presets/hyperx.hpp) that is VariBAD's.
/// Extra trained state (RND, normalisers, bonus stream) is part of serialize().
/// @code{.bib} @inproceedings{zintgraf2021hyperx, title={Exploration in Approximate Hyper-State Space for Meta Reinforcement Learning}, booktitle={ICML}, year={2021}} @endcode
/// @tparam Base models BeliefLearner with a VAE whose reward decoder predicts r_hat(z, o'), e.g.
///         BisimBeliefLearner (with latent_belief = false: VariBAD's learner)
template <class Base = BisimBeliefLearner<>>
  requires BeliefLearner<Base> &&
           requires(typename Base::Vae::Decoder d, ConstMatrixRef<typename Base::Scalar> m, const Compute& c) {
             { d.predict(m, m, c) } -> std::convertible_to<const Matrix<typename Base::Scalar>&>;
           }
class HyperXLearner : public Base {
 public:
  using Scalar = typename Base::Scalar;
  using S = Scalar;
  using Rnd = BasicRandomNetworkDistillation<S>;
  using UpdateStats = HyperXStats;
  using Decoder = typename Base::Vae::Decoder;

  struct Config {
    typename Base::Config base{};     ///< the belief learner (its fields sit at the top level of a document)
    HyperXBonusConfig exploration{};  ///< the bonuses
    /// Lists the fields to a config visitor: the base learner's, then "exploration".
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      describe(v, c.base);
      v("exploration", c.exploration);
    }
  };

  /// The base learner from `rng`, then the RND (prior, then predictor), then the seed of the bonus
  /// stream.
  HyperXLearner(Dims dims, Config config, Rng& rng)
      : Base(dims, config.base, rng),
        exploration_(validated(std::move(config.exploration), dims)),
        rnd_(rnd_state_dim(dims), 2 * this->latent_dim(), rnd_config(exploration_), rng),
        bonus_rng_(rng()),
        decoder_(this->vae().decoder()) {}

  // config() stays the base learner's (what acting, export and dumps read).
  const HyperXBonusConfig& exploration() const noexcept { return exploration_; }
  Rnd& rnd() noexcept { return rnd_; }
  const RunningMeanStd& hyper_state_normaliser() const noexcept { return hyper_state_normaliser_; }
  const RunningMeanStd& vae_error_normaliser() const noexcept { return vae_error_normaliser_; }
  /// The anneal's w(t) of the current iteration (1 before the first begin_iteration).
  double bonus_weight() const noexcept { return weight_; }
  /// The stream of the RL batches' z' ~ b' draws (seeded at construction, part of serialize()).
  Rng& bonus_rng() noexcept { return bonus_rng_; }
  const Rng& bonus_rng() const noexcept { return bonus_rng_; }
  /// The reward decoder the bonuses of RL batches use (the VAE's, copied at begin_iteration).
  const Decoder& bonus_decoder() const noexcept { return decoder_; }

  // ---- the trainer's hooks (optional BeliefLearner members, core/concepts.hpp) ----------------

  /// Before the iteration's updates: w(t) from the progress, the decoder copy for the bonuses, and
  /// the RND predictor's steps on hyper-states of meta-episodes of `tasks` from `episodes`.
  void begin_iteration(const TrainingProgress& progress, const MetaEpisodeBuffer<S>& episodes,
                       const std::vector<Index>& tasks, Rng& rng, const Compute& compute = Compute{}) {
    const HyperXBonusConfig& x = exploration_;
    const Index length = x.anneal_env_steps > 0 ? x.anneal_env_steps : progress.total_env_steps;
    weight_ = x.anneal ? LinearAnneal(double(std::max<Index>(length, 1)))(double(progress.env_steps)) : 1.0;
    if (x.zero_first_iteration_weight && progress.iteration == 0) weight_ = 0.0;
    decoder_ = this->vae().decoder();
    if (x.hyper_state_weight > 0 && !tasks.empty())
      for (Index u = 0; u < x.rnd_updates_per_iteration; ++u) rnd_loss_ = rnd_step(episodes, tasks, rng, compute);
  }

  /// After a collected meta-episode: the bonuses of its T steps (stored rows after each step,
  /// stored_dim x T, and rewards 1 x T) with the current nets, their discounted returns, and one
  /// update of each normaliser with those T returns.
  void observe_collected_meta_episode(const Matrix<S>& next_rows, const Matrix<S>& rewards, Rng& rng,
                                      const Compute& compute = Compute{}) {
    const HyperXBonusConfig& x = exploration_;
    const Index T = next_rows.cols();
    returns_.resize(std::size_t(T));
    if (x.hyper_state_weight > 0) {
      const Matrix<S>& b = hyper_state_bonuses(next_rows, compute);
      push_returns(b, hyper_state_normaliser_);
    }
    if (x.vae_error_weight > 0) {
      const Matrix<S>& b = vae_error_bonuses(this->vae().decoder(), next_rows, rewards, rng, compute);
      push_returns(b, vae_error_normaliser_);
    }
  }

  // ---- RL-side training (BeliefLearner) --------------------------------------------------------

  /// The base learner's agent batch, with the bonuses added to its rewards (stored rows untouched).
  void prepare_agent_batch(const Batch<S>& stored, Batch<S>& agent_batch, const Compute& compute = Compute{}) {
    Base::prepare_agent_batch(stored, agent_batch, compute);
    const HyperXBonusConfig& x = exploration_;
    batch_stats_ = HyperXStats{};
    batch_stats_.bonus_weight = weight_;
    if (weight_ == 0 || (x.hyper_state_weight == 0 && x.vae_error_weight == 0)) return;
    added_.setZero(1, stored.size());
    if (x.hyper_state_weight > 0) {
      const Matrix<S>& b = hyper_state_bonuses(stored.next_obs, compute);
      batch_stats_.hyper_state_bonus = double(b.mean());
      add_normalised(b, hyper_state_normaliser_, x.hyper_state_weight);
    }
    if (x.vae_error_weight > 0) {
      const Matrix<S>& b = vae_error_bonuses(decoder_, stored.next_obs, stored.reward, bonus_rng_, compute);
      batch_stats_.vae_error_bonus = double(b.mean());
      add_normalised(b, vae_error_normaliser_, x.vae_error_weight);
    }
    added_ *= S(weight_);
    batch_stats_.intrinsic_reward = double(added_.mean());
    agent_batch.reward += added_;
  }

  /// The base learner's update, reported with the bonuses of the batch it trains on.
  template <class Critic>
    requires CriticStep<Critic, S>
  HyperXStats update(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng, Critic& critic,
                     const Compute& compute = Compute{}) {
    HyperXStats stats = batch_stats_;
    static_cast<LatentStats&>(stats) = Base::update(batch, tasks, per_task, rng, critic, compute);
    stats.rnd_loss = rnd_loss_;
    stats.finite = stats.finite && std::isfinite(stats.intrinsic_reward) && std::isfinite(rnd_loss_) &&
                   hyper_state_normaliser_.finite() && vae_error_normaliser_.finite();
    return stats;
  }

  /// The raw RND bonus of each stored row (stored_dim x N, the row after the transition): 1 x N.
  const Matrix<S>& hyper_state_bonuses(const Matrix<S>& rows, const Compute& compute = Compute{}) {
    const AugmentedLayout& l = this->layout();
    return rnd_.bonus(rnd_state(rows.topRows(l.obs)), rows.middleRows(l.mu_r(), 2 * l.latent), compute);
  }
  /// The raw VAE-error bonus (p(z', o') - r)^2 of each stored row with one z' ~ N(mu_r, exp logvar_r)
  /// from `rng` per row: 1 x N.
  const Matrix<S>& vae_error_bonuses(Decoder& decoder, const Matrix<S>& rows, const Matrix<S>& rewards, Rng& rng,
                                     const Compute& compute = Compute{}) {
    const AugmentedLayout& l = this->layout();
    sample_diagonal_gaussian<S>(rows.middleRows(l.mu_r(), l.latent), rows.middleRows(l.lv_r(), l.latent), rng, eps_,
                                z_);
    const Matrix<S>& predicted = decoder.predict(z_, rows.topRows(l.obs), compute);
    vae_error_.resize(1, rows.cols());
    for (Index i = 0; i < rows.cols(); ++i)
      vae_error_(0, i) = S(vae_error_bonus(double(predicted(0, i)), double(rewards(0, i))));
    return vae_error_;
  }

  /// The base learner's state, then the RND, the normalisers and the bonus stream. w(t) and the
  /// decoder copy are not stored: begin_iteration sets them before they are used.
  template <class Archive>
  void serialize(Archive& ar) {
    Base::serialize(ar);
    ar("rnd", rnd_);
    ar("hyper_state_normaliser", hyper_state_normaliser_);
    ar("vae_error_normaliser", vae_error_normaliser_);
    ar("bonus_rng", bonus_rng_);
  }

 private:
  static HyperXBonusConfig validated(HyperXBonusConfig x, Dims dims) {
    constexpr const char* where = "HyperXLearner::Config";
    auto weight_ok = [](double w) { return std::isfinite(w) && w >= 0; };
    detail::require(weight_ok(x.hyper_state_weight), where, "exploration.hyper_state_weight", "must be finite and >= 0",
                    x.hyper_state_weight);
    detail::require(weight_ok(x.vae_error_weight), where, "exploration.vae_error_weight", "must be finite and >= 0",
                    x.vae_error_weight);
    detail::require(x.normaliser_gamma >= 0 && x.normaliser_gamma <= 1, where, "exploration.normaliser_gamma",
                    "must be in [0, 1]", x.normaliser_gamma);
    detail::require(weight_ok(x.clip), where, "exploration.clip", "must be finite and >= 0 (0: no cap)", x.clip);
    detail::require(x.anneal_env_steps >= 0, where, "exploration.anneal_env_steps", "must be >= 0 (0: the run's total)",
                    x.anneal_env_steps);
    detail::require(x.rnd_updates_per_iteration >= 0, where, "exploration.rnd_updates_per_iteration", "must be >= 0",
                    x.rnd_updates_per_iteration);
    detail::require(x.rnd_episodes >= 1, where, "exploration.rnd_episodes", "must be >= 1", x.rnd_episodes);
    detail::require(x.rnd_steps_per_episode >= 1, where, "exploration.rnd_steps_per_episode", "must be >= 1",
                    x.rnd_steps_per_episode);
    for (std::size_t i = 0; i < x.state_indices.size(); ++i) {
      const Index k = x.state_indices[i];
      detail::require(k >= 0 && k < dims.obs, where, "exploration.state_indices",
                      "must be observation rows in [0, d_o) of the wrapped observation", k);
      for (std::size_t j = 0; j < i; ++j)
        detail::require(x.state_indices[j] != k, where, "exploration.state_indices", "must not repeat a row", k);
    }
    return x;
  }
  Index rnd_state_dim(Dims dims) const noexcept {
    const auto& idx = exploration_.state_indices;
    return idx.empty() ? dims.obs : Index(idx.size());
  }
  // The document's RND settings (float's Config type) for this scalar's RND.
  static typename Rnd::Config rnd_config(const HyperXBonusConfig& x) {
    if constexpr (std::same_as<typename Rnd::Config, decltype(x.rnd)>) {
      return x.rnd;
    } else {
      return {.embedding = x.rnd.embedding, .hidden = x.rnd.hidden, .output_dim = x.rnd.output_dim,
              .prior_weight_scale = x.rnd.prior_weight_scale, .optimizer = x.rnd.optimizer};
    }
  }

  // The RND's state input: the rows of state_indices, or all of `obs`.
  template <class Block>
  ConstMatrixRef<S> rnd_state(const Block& obs) {
    const auto& idx = exploration_.state_indices;
    if (idx.empty()) return obs;
    state_.resize(Index(idx.size()), obs.cols());
    for (std::size_t i = 0; i < idx.size(); ++i) state_.row(Index(i)) = obs.row(idx[i]);
    return state_;
  }

  // One predictor step: rnd_episodes meta-episodes of `tasks` (uniform with replacement), their
  // beliefs from the current encoder, rnd_steps_per_episode hyper-states (o_{t+1}, b_{t+1}) each.
  double rnd_step(const MetaEpisodeBuffer<S>& episodes, const std::vector<Index>& tasks, Rng& rng,
                  const Compute& compute) {
    const HyperXBonusConfig& x = exploration_;
    rnd_tasks_.resize(std::size_t(x.rnd_episodes));
    for (Index& t : rnd_tasks_) t = tasks[std::size_t(uniform_index(rng, tasks.size()))];
    episodes.sample(rnd_tasks_, 1, rng, sequences_);
    auto& encoder = this->encoder();
    encoder.encode_sequence(sequences_.actions, sequences_.next_obs, sequences_.rewards, sequences_.sequences,
                            Matrix<S>(), compute);
    const Index Sq = sequences_.sequences, T = sequences_.steps, K = this->latent_dim();
    const Index n = Sq * x.rnd_steps_per_episode;
    hyper_obs_.resize(sequences_.next_obs.rows(), n);
    hyper_belief_.resize(2 * K, n);
    for (Index s = 0, c = 0; s < Sq; ++s)
      for (Index j = 0; j < x.rnd_steps_per_episode; ++j, ++c) {
        const Index t = Index(uniform_index(rng, std::uint64_t(T)));
        hyper_obs_.col(c) = sequences_.next_obs.col(t * Sq + s);
        hyper_belief_.col(c).head(K) = encoder.mean().col((t + 1) * Sq + s);
        hyper_belief_.col(c).tail(K) = encoder.logvar().col((t + 1) * Sq + s);
      }
    return rnd_.update(rnd_state(hyper_obs_), hyper_belief_, compute);
  }

  // One meta-episode's discounted bonus returns (reset at its end: a fresh stream each time) into
  // the normaliser.
  void push_returns(const Matrix<S>& bonus, RunningMeanStd& normaliser) {
    const Index T = bonus.cols();
    DiscountedReturnTracker tracker(exploration_.normaliser_gamma);
    for (Index t = 0; t < T; ++t) returns_[std::size_t(t)] = tracker.push(double(bonus(0, t)), t + 1 == T);
    if (T > 0) normaliser.update(returns_.data(), T);
  }

  void add_normalised(const Matrix<S>& bonus, const RunningMeanStd& normaliser, double weight) {
    const double clip = exploration_.clip;
    for (Index i = 0; i < bonus.cols(); ++i) {
      double v = normaliser.scale(double(bonus(0, i)));
      if (clip > 0) v = std::clamp(v, -clip, clip);
      added_(0, i) += S(weight * v);
    }
  }

  HyperXBonusConfig exploration_;
  Rnd rnd_;
  Rng bonus_rng_;
  Decoder decoder_;
  RunningMeanStd hyper_state_normaliser_, vae_error_normaliser_;
  double weight_ = 1.0, rnd_loss_ = 0.0;
  HyperXStats batch_stats_{};
  std::vector<double> returns_;
  std::vector<Index> rnd_tasks_;
  SequenceBatch<S> sequences_;
  Matrix<S> added_, state_, eps_, z_, vae_error_, hyper_obs_, hyper_belief_;
};

static_assert(BeliefLearner<HyperXLearner<>>);

}  // namespace simbelief
