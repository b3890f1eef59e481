// SPDX-License-Identifier: MIT
/// @file
/// @brief LatentDynamics<Reward, Transition, Inverse>: the state encoder g and the latent transition,
/// reward and inverse-dynamics models with the latent dynamics loss L_dyn (paper eq. 4, docs/algorithm.md §3.2).
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/detail/module_calls.hpp>
#include <simbelief/nn/batch_norm_mlp.hpp>
#include <simbelief/nn/layer_norm.hpp>
#include <simbelief/nn/linear.hpp>
#include <simbelief/nn/mlp.hpp>

#include <cmath>
#include <concepts>
#include <cstddef>
#include <optional>
#include <utility>
#include <vector>

namespace simbelief {

/// Values of one latent-dynamics loss evaluation (means over the rows, as in the reference).
struct DynamicsStats {
  double transition = 0;  ///< L_T, Gaussian NLL of g(o') under T_l (without the log 2 pi constant)
  double reward = 0;      ///< L_R, mean squared reward error of R_l
  double inverse = 0;     ///< L_I, mean absolute action error of I_l
  double total = 0;       ///< L_dyn = L_T + L_R + L_I (unit weights)
  bool finite = true;     ///< false when any part is NaN or infinite (the gradients are then unusable)
};

/// Which model a parameter block belongs to, so that a trainer can give each its own optimizer
/// (reference: g Adam 3e-4 with grad-norm clip 1.0; T_l and R_l one Adam at vae_lr; I_l Adam 3e-4
/// with weight decay 1e-5).
enum class DynamicsPart { state_encoder, transition, reward, inverse };

/// SimBelief's latent dynamics (ICLR 2025, paper eq. 4; released code, docs/algorithm.md §1.4-1.7, §3.2, D8):
///
/// - g: o -> R^F, MLP d_o -> state_encoder_hidden (ELU) -> F, linear output.
/// - T_l([g(o), z], a) = (mu_T, sigma_T): ReLU(Linear(F+K -> aug)) and, if action_embedding > 0,
///   ReLU(Linear(d_a -> ae)), concatenated into `Transition(aug + ae -> transition_width)`, then
///   LayerNorm (optional) and one Linear(transition_width -> 2F) whose first F rows are mu_T and whose
///   last F rows give sigma_T = min_std + (max_std - min_std) sigmoid(raw).
/// - R_l([g(o'), z'], a): the same feature extractors (own weights) into `Reward(aug + ae -> 1)`.
/// - I_l([g(o), z, g(o'), z']) = `Inverse(2(F+K) -> d_a)` (reference: BatchNormMLP, tanh output).
///
/// L_dyn = L_T + L_R + L_I with L_T = mean_{n,f} 0.5((mu_T - g(o'))/sigma_T)^2 + log sigma_T,
/// L_R = mean_n (R_l - r)^2 and L_I = mean_{n,d} |a - I_l|. The target g(o') is NOT detached, so g is
/// trained through both the prediction and the target (D8). The belief samples z, z' come from the
/// caller; dL_dyn/dz and dL_dyn/dz' are returned for it to route into the latent-belief learner.
///
/// Parameter blocks, in this order (absent ones skipped): g; T_l state extractor, T_l action extractor
/// (ae > 0), Transition, LayerNorm (layer_norm), T_l head; R_l state extractor, R_l action extractor
/// (ae > 0), Reward; Inverse. `block_part(i)` names the model of block i.
///
/// The prediction functions (for the bisimulation target, docs/algorithm.md §3.3) use the modules' `predict` where
/// they have one, so the training caches are untouched; a module without `predict` falls back to
/// `forward`, which is still safe because loss_and_gradients runs its forward and backward together.
///
/// @code{.bib} @inproceedings{zhang2025simbelief, title={Learning Task Belief Similarity with Latent Dynamics for Meta-Reinforcement Learning}, booktitle={ICLR}, year={2025}} @endcode
/// @tparam Reward models Module (reference: MLP hidden {64, 32} ReLU, output 1)
/// @tparam Transition models Module, the trunk (reference point robot: MLP hidden {64}, relu output, width 32)
/// @tparam Inverse models Module (reference: BatchNormMLP hidden {64, 64} ELU, tanh output)
/// @throws ConfigError from the constructor on invalid dimensions or Config fields
template <Module Reward, Module Transition, Module Inverse>
  requires std::same_as<typename Reward::Scalar, typename Transition::Scalar> &&
           std::same_as<typename Reward::Scalar, typename Inverse::Scalar>
class LatentDynamics {
 public:
  using Scalar = typename Reward::Scalar;
  using S = Scalar;
  struct Config {
    typename Reward::Config reward{};          ///< R_l trunk (aug + ae -> 1)
    typename Transition::Config transition{};  ///< T_l trunk (aug + ae -> transition_width)
    typename Inverse::Config inverse{};        ///< I_l (2(F + K) -> d_a)
    std::vector<Index> state_encoder_hidden{64, 64};  ///< g hidden widths, ELU (reference: 64, 64)
    Index latent_state_dim = 50;   ///< F, output of g (hard-coded 50 in the reference, B7), > 0
    Index augmented_embedding = 32;  ///< ReLU feature width of [g, z] in T_l and R_l (reference 32), > 0
    Index action_embedding = 16;   ///< ReLU feature width of a; 0 drops the action (point robot), >= 0
    Index transition_width = 32;   ///< output width of the Transition trunk (= last hidden width), > 0
    bool layer_norm = true;        ///< LayerNorm on the trunk output (reference: yes, eps 1e-5)
    double min_std = 1e-4;         ///< lower bound of sigma_T (reference 1e-4), finite and > 0
    double max_std = 10;           ///< upper bound of sigma_T (reference 10), finite and > min_std
    double inverse_weight = 1.0;   ///< weight of L_I in L_dyn (reference 1; 0 = the inverse-off ablation, I_l unused)
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("reward", c.reward);
      v("transition", c.transition);
      v("inverse", c.inverse);
      v("state_encoder_hidden", c.state_encoder_hidden);
      v("latent_state_dim", c.latent_state_dim);
      v("augmented_embedding", c.augmented_embedding);
      v("action_embedding", c.action_embedding);
      v("transition_width", c.transition_width);
      v("layer_norm", c.layer_norm);
      v("min_std", c.min_std);
      v("max_std", c.max_std);
      v("inverse_weight", c.inverse_weight);
    }
  };

  /// dims.obs = d_o, dims.act = d_a, latent_dim = K (belief sample dimension).
  LatentDynamics(Dims dims, Index latent_dim, Config config, Rng& rng)
      : config_(validated(std::move(config), dims, latent_dim)), obs_dim_(dims.obs), act_dim_(dims.act),
        latent_dim_(latent_dim), state_dim_(config_.latent_state_dim),
        g_(dims.obs, state_dim_, {.hidden = config_.state_encoder_hidden, .hidden_activation = Activation::elu}, rng),
        t_state_(state_dim_ + latent_dim, config_.augmented_embedding, {.activation = Activation::relu}, rng),
        t_action_(make_action_extractor(rng)),
        transition_(config_.augmented_embedding + config_.action_embedding, config_.transition_width,
                    config_.transition, rng),
        t_norm_(config_.layer_norm ? std::optional<BasicLayerNorm<S>>(std::in_place, config_.transition_width,
                                                                      config_.transition_width,
                                                                      typename BasicLayerNorm<S>::Config{}, rng)
                                   : std::nullopt),
        t_head_(config_.transition_width, 2 * state_dim_, {}, rng),
        r_state_(state_dim_ + latent_dim, config_.augmented_embedding, {.activation = Activation::relu}, rng),
        r_action_(make_action_extractor(rng)),
        reward_(config_.augmented_embedding + config_.action_embedding, 1, config_.reward, rng),
        inverse_(2 * (state_dim_ + latent_dim), dims.act, config_.inverse, rng) {
    blocks_ = {Slot::g, Slot::t_state};
    if (t_action_) blocks_.push_back(Slot::t_action);
    blocks_.push_back(Slot::transition);
    if (t_norm_) blocks_.push_back(Slot::t_norm);
    blocks_.insert(blocks_.end(), {Slot::t_head, Slot::r_state});
    if (r_action_) blocks_.push_back(Slot::r_action);
    blocks_.insert(blocks_.end(), {Slot::reward, Slot::inverse});
  }

  /// L_dyn on N rows (one per column): o (d_o x N), a (d_a x N), r (1 x N), o' (d_o x N), z and z'
  /// (K x N). Accumulates the parameter gradients of g, T_l, R_l and I_l; dL/dz and dL/dz' are then
  /// in grad_z() and grad_z_next(), g(o) and g(o') in encoded_state() and encoded_next_state().
  /// No allocation after the first call with a given N.
  DynamicsStats loss_and_gradients(ConstMatrixRef<S> o, ConstMatrixRef<S> a, ConstMatrixRef<S> r,
                                   ConstMatrixRef<S> o_next, ConstMatrixRef<S> z, ConstMatrixRef<S> z_next,
                                   const Compute& compute = Compute{}) {
    check_shapes(o, a, r, o_next, z, z_next);
    encode_states(o, o_next, compute);
    return loss_and_gradients_encoded(a, r, z, z_next, compute);
  }

  /// The first part of loss_and_gradients: the training forward of g on [o, o'], after which
  /// encoded_state() and encoded_next_state() hold g(o) and g(o'). Split off so that work which
  /// needs only g(o), g(o') and the current parameters (the bisimulation targets, through the
  /// predict paths, whose buffers are separate) can run on another thread beside the second part.
  void encode_states(ConstMatrixRef<S> o, ConstMatrixRef<S> o_next, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(o.cols() > 0 && o.rows() == obs_dim_ && o_next.rows() == obs_dim_ && o_next.cols() == o.cols(),
                     "LatentDynamics::encode_states: o and o' must be d_o x N");
    encode_pair(o, o_next, obs2_, g_o_, g_next_, true, compute);  // g once on [o, o'] (a module caches one forward)
  }

  /// The rest of loss_and_gradients, on the rows of the last encode_states.
  DynamicsStats loss_and_gradients_encoded(ConstMatrixRef<S> a, ConstMatrixRef<S> r, ConstMatrixRef<S> z,
                                           ConstMatrixRef<S> z_next, const Compute& compute = Compute{});

  /// The loss parts without gradients (predict paths only; training caches and gradients untouched).
  DynamicsStats evaluate(ConstMatrixRef<S> o, ConstMatrixRef<S> a, ConstMatrixRef<S> r, ConstMatrixRef<S> o_next,
                         ConstMatrixRef<S> z, ConstMatrixRef<S> z_next, const Compute& compute = Compute{}) {
    check_shapes(o, a, r, o_next, z, z_next);
    const Index n = o.cols();
    encode_pair(o, o_next, p_obs2_, p_g_o_, p_g_next_, false, compute);
    predict_transition(p_g_o_, z, a, p_mean_, p_std_, compute);
    DynamicsStats stats;
    stats.transition = double((S(0.5) * ((p_mean_ - p_g_next_).array() / p_std_.array()).square() +
                               p_std_.array().log()).sum()) / double(n * state_dim_);
    stats.reward = double((predict_reward(p_g_next_, z_next, a, compute) - r).squaredNorm()) / double(n);
    stats.inverse = double((a - predict_inverse(p_g_o_, z, p_g_next_, z_next, compute)).cwiseAbs().sum()) /
                    double(n * act_dim_);
    stats.total = stats.transition + stats.reward + config_.inverse_weight * stats.inverse;
    stats.finite = std::isfinite(stats.total);
    return stats;
  }

  /// L_dyn value only (for gradient checks); see evaluate().
  double loss(ConstMatrixRef<S> o, ConstMatrixRef<S> a, ConstMatrixRef<S> r, ConstMatrixRef<S> o_next,
              ConstMatrixRef<S> z, ConstMatrixRef<S> z_next, const Compute& compute = Compute{}) {
    return evaluate(o, a, r, o_next, z, z_next, compute).total;
  }

  /// dL_dyn/dz and dL_dyn/dz' (K x N) of the last loss_and_gradients.
  const Matrix<S>& grad_z() const noexcept { return grad_z_; }
  const Matrix<S>& grad_z_next() const noexcept { return grad_z_next_; }
  /// g(o) and g(o') (F x N) of the last loss_and_gradients.
  const Matrix<S>& encoded_state() const noexcept { return g_o_; }
  const Matrix<S>& encoded_next_state() const noexcept { return g_next_; }

  /// T_l([g_o, z], a) without gradients: mean and std_dev (F x N) are written to the caller's matrices.
  void predict_transition(ConstMatrixRef<S> g_o, ConstMatrixRef<S> z, ConstMatrixRef<S> a, Matrix<S>& mean,
                          Matrix<S>& std_dev, const Compute& compute = Compute{}) {
    stack(g_o, z, p_s_);
    p_t_in_.resize(config_.augmented_embedding + config_.action_embedding, g_o.cols());
    p_t_in_.topRows(config_.augmented_embedding) = t_state_.predict(p_s_, compute);
    if (t_action_) p_t_in_.bottomRows(config_.action_embedding) = t_action_->predict(a, compute);
    const Matrix<S>& trunk = detail::predict_or_forward(transition_, p_t_in_, compute);
    const Matrix<S>& raw = t_head_.predict(t_norm_ ? t_norm_->predict(trunk) : trunk, compute);
    mean = raw.topRows(state_dim_);
    bound_std(raw.bottomRows(state_dim_), p_sigmoid_, std_dev);
  }
  /// R_l([g_next, z_next], a) without gradients (1 x N), valid until the next predict_reward.
  const Matrix<S>& predict_reward(ConstMatrixRef<S> g_next, ConstMatrixRef<S> z_next, ConstMatrixRef<S> a,
                                  const Compute& compute = Compute{}) {
    stack(g_next, z_next, p_s_);
    p_r_in_.resize(config_.augmented_embedding + config_.action_embedding, g_next.cols());
    p_r_in_.topRows(config_.augmented_embedding) = r_state_.predict(p_s_, compute);
    if (r_action_) p_r_in_.bottomRows(config_.action_embedding) = r_action_->predict(a, compute);
    return detail::predict_or_forward(reward_, p_r_in_, compute);
  }
  /// I_l([g_o, z, g_next, z_next]) without gradients (d_a x N, batch statistics of this input),
  /// valid until the next predict_inverse.
  const Matrix<S>& predict_inverse(ConstMatrixRef<S> g_o, ConstMatrixRef<S> z, ConstMatrixRef<S> g_next,
                                   ConstMatrixRef<S> z_next, const Compute& compute = Compute{}) {
    stack(g_o, z, g_next, z_next, p_inv_in_);
    return detail::predict_or_forward(inverse_, p_inv_in_, compute);
  }

  std::size_t num_parameter_blocks() const noexcept { return blocks_.size(); }
  Vector<S>& parameters(std::size_t i) {
    return visit(i, [](auto& m) -> Vector<S>& { return m.parameters(); });
  }
  Vector<S>& gradients(std::size_t i) {
    return visit(i, [](auto& m) -> Vector<S>& { return m.gradients(); });
  }
  DynamicsPart block_part(std::size_t i) const {
    switch (blocks_.at(i)) {
      case Slot::g: return DynamicsPart::state_encoder;
      case Slot::t_state: case Slot::t_action: case Slot::transition: case Slot::t_norm: case Slot::t_head:
        return DynamicsPart::transition;
      case Slot::r_state: case Slot::r_action: case Slot::reward: return DynamicsPart::reward;
      case Slot::inverse: break;
    }
    return DynamicsPart::inverse;
  }
  void zero_grad() {
    for (std::size_t i = 0; i < blocks_.size(); ++i)
      visit(i, [](auto& m) -> Vector<S>& { m.zero_grad(); return m.gradients(); });
  }

  const Config& config() const noexcept { return config_; }
  Dims dims() const noexcept { return {.obs = obs_dim_, .act = act_dim_}; }
  Index latent_dim() const noexcept { return latent_dim_; }
  Index latent_state_dim() const noexcept { return state_dim_; }

  /// Every module's state (its own serialize when it has one, else its parameter vector).
  template <class Archive>
  void serialize(Archive& ar) {
    static constexpr const char* names[] = {"state_encoder", "transition_state", "transition_action",
                                            "transition", "transition_norm", "transition_head",
                                            "reward_state", "reward_action", "reward", "inverse"};
    for (std::size_t i = 0; i < blocks_.size(); ++i)
      visit(i, [&](auto& m) -> Vector<S>& {
        if constexpr (requires { m.serialize(ar); }) ar(names[int(blocks_[i])], m);
        else ar(names[int(blocks_[i])], m.parameters());
        return m.parameters();
      });
  }

 private:
  enum class Slot { g, t_state, t_action, transition, t_norm, t_head, r_state, r_action, reward, inverse };

  // g on the stacked [o, o'] in one pass (training forward or cache-free predict).
  void encode_pair(ConstMatrixRef<S> o, ConstMatrixRef<S> o_next, Matrix<S>& stacked, Matrix<S>& g_o, Matrix<S>& g_next,
                   bool training, const Compute& compute) {
    const Index n = o.cols();
    stacked.resize(obs_dim_, 2 * n);
    stacked.leftCols(n) = o;
    stacked.rightCols(n) = o_next;
    const Matrix<S>& encoded = training ? g_.forward(stacked, compute) : g_.predict(stacked, compute);
    g_o = encoded.leftCols(n);
    g_next = encoded.rightCols(n);
  }

  static Config validated(Config c, Dims dims, Index latent_dim) {
    constexpr const char* where = "LatentDynamics::Config";
    detail::require(dims.obs > 0, "LatentDynamics", "dims.obs", "must be > 0", dims.obs);
    detail::require(dims.act > 0, "LatentDynamics", "dims.act", "must be > 0", dims.act);
    detail::require(latent_dim > 0, "LatentDynamics", "latent_dim", "must be > 0", latent_dim);
    for (Index h : c.state_encoder_hidden) detail::require(h > 0, where, "state_encoder_hidden", "widths must be > 0", h);
    detail::require(c.inverse_weight >= 0 && std::isfinite(c.inverse_weight), where, "inverse_weight", "must be finite and >= 0", c.inverse_weight);
    detail::require(c.latent_state_dim > 0, where, "latent_state_dim", "must be > 0", c.latent_state_dim);
    detail::require(c.augmented_embedding > 0, where, "augmented_embedding", "must be > 0", c.augmented_embedding);
    detail::require(c.action_embedding >= 0, where, "action_embedding", "must be >= 0", c.action_embedding);
    detail::require(c.transition_width > 0, where, "transition_width", "must be > 0", c.transition_width);
    detail::require(std::isfinite(c.min_std) && c.min_std > 0, where, "min_std", "must be finite and > 0", c.min_std);
    detail::require(std::isfinite(c.max_std) && c.max_std > c.min_std, where, "max_std",
                    "must be finite and > min_std", c.max_std);
    return c;
  }

  std::optional<BasicLinear<S>> make_action_extractor(Rng& rng) const {
    if (config_.action_embedding == 0) return std::nullopt;  // FeatureExtractor(k = 0): input dropped
    return BasicLinear<S>(act_dim_, config_.action_embedding, {.activation = Activation::relu}, rng);
  }

  void check_shapes(ConstMatrixRef<S> o, ConstMatrixRef<S> a, ConstMatrixRef<S> r, ConstMatrixRef<S> o_next,
                    ConstMatrixRef<S> z, ConstMatrixRef<S> z_next) const {
    const Index n = o.cols();
    SIMBELIEF_ASSERT(n > 0 && o.rows() == obs_dim_ && o_next.rows() == obs_dim_ && o_next.cols() == n,
                     "LatentDynamics: o and o' must be d_o x N");
    SIMBELIEF_ASSERT(a.rows() == act_dim_ && a.cols() == n && r.rows() == 1 && r.cols() == n,
                     "LatentDynamics: a must be d_a x N and r 1 x N");
    SIMBELIEF_ASSERT(z.rows() == latent_dim_ && z.cols() == n && z_next.rows() == latent_dim_ && z_next.cols() == n,
                     "LatentDynamics: z and z' must be K x N");
    (void)o, (void)a, (void)r, (void)o_next, (void)z, (void)z_next, (void)n;
  }

  /// Trunk input [ReLU(W s + b); ReLU(W_a a + b_a)] -> Transition -> LayerNorm (training path).
  const Matrix<S>& transition_trunk_forward(ConstMatrixRef<S> s_plus, ConstMatrixRef<S> a, const Compute& compute) {
    t_in_.resize(config_.augmented_embedding + config_.action_embedding, s_plus.cols());
    t_in_.topRows(config_.augmented_embedding) = t_state_.forward(s_plus, compute);
    if (t_action_) t_in_.bottomRows(config_.action_embedding) = t_action_->forward(a, compute);
    const Matrix<S>& trunk = transition_.forward(t_in_, compute);
    return t_norm_ ? t_norm_->forward(trunk) : trunk;
  }
  const Matrix<S>& reward_features_forward(ConstMatrixRef<S> s_next_plus, ConstMatrixRef<S> a,
                                           const Compute& compute) {
    r_in_.resize(config_.augmented_embedding + config_.action_embedding, s_next_plus.cols());
    r_in_.topRows(config_.augmented_embedding) = r_state_.forward(s_next_plus, compute);
    if (r_action_) r_in_.bottomRows(config_.action_embedding) = r_action_->forward(a, compute);
    return r_in_;
  }

  /// sigma = min_std + (max_std - min_std) sigmoid(raw), keeping sigmoid(raw) for the backward.
  void bound_std(ConstMatrixRef<S> raw, Matrix<S>& sigmoid, Matrix<S>& std_dev) const {
    sigmoid.resize(raw.rows(), raw.cols());
    sigmoid.array() = (S(1) + (-raw.array()).exp()).inverse();  // exp overflow -> sigmoid 0, no NaN
    std_dev.resize(raw.rows(), raw.cols());
    std_dev.array() = S(config_.min_std) + S(config_.max_std - config_.min_std) * sigmoid.array();
  }

  static void stack(ConstMatrixRef<S> top, ConstMatrixRef<S> bottom, Matrix<S>& out) {
    out.resize(top.rows() + bottom.rows(), top.cols());
    out.topRows(top.rows()) = top;
    out.bottomRows(bottom.rows()) = bottom;
  }
  static void stack(ConstMatrixRef<S> a, ConstMatrixRef<S> b, ConstMatrixRef<S> c, ConstMatrixRef<S> d, Matrix<S>& out) {
    out.resize(a.rows() + b.rows() + c.rows() + d.rows(), a.cols());
    out.topRows(a.rows()) = a;
    out.middleRows(a.rows(), b.rows()) = b;
    out.middleRows(a.rows() + b.rows(), c.rows()) = c;
    out.bottomRows(d.rows()) = d;
  }

  template <class F>
  Vector<S>& visit(std::size_t i, F&& f) {
    switch (blocks_.at(i)) {
      case Slot::g: return f(g_);
      case Slot::t_state: return f(t_state_);
      case Slot::t_action: return f(*t_action_);
      case Slot::transition: return f(transition_);
      case Slot::t_norm: return f(*t_norm_);
      case Slot::t_head: return f(t_head_);
      case Slot::r_state: return f(r_state_);
      case Slot::r_action: return f(*r_action_);
      case Slot::reward: return f(reward_);
      case Slot::inverse: break;
    }
    return f(inverse_);
  }

  Config config_;
  Index obs_dim_, act_dim_, latent_dim_, state_dim_;
  BasicMLP<S> g_;
  BasicLinear<S> t_state_;
  std::optional<BasicLinear<S>> t_action_;
  Transition transition_;
  std::optional<BasicLayerNorm<S>> t_norm_;
  BasicLinear<S> t_head_, r_state_;
  std::optional<BasicLinear<S>> r_action_;
  Reward reward_;
  Inverse inverse_;
  std::vector<Slot> blocks_;
  // Training buffers (sized on the first call per N).
  Matrix<S> obs2_, g_o_, g_next_, inv_in_, t_in_, r_in_, sigmoid_, std_, diff_, d_raw_, r_err_, a_err_;
  Matrix<S> d_encoded_, grad_z_, grad_z_next_;
  // Prediction buffers.
  Matrix<S> p_obs2_, p_g_o_, p_g_next_, p_mean_, p_std_, p_s_, p_t_in_, p_r_in_, p_inv_in_, p_sigmoid_;
};

static_assert(ParameterBlocks<LatentDynamics<MLP, MLP, BatchNormMLP>>);
static_assert(ParameterBlocks<LatentDynamics<MLPd, MLPd, BatchNormMLPd>>);

}  // namespace simbelief

#include <simbelief/model/latent_dynamics_loss.hpp>
