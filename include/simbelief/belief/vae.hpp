// SPDX-License-Identifier: MIT
/// @file
/// @brief VAE<Net>: the context encoder q_phi, the reward decoder p_phi and their ELBO with a
/// factorised all-pairs reconstruction (docs/algorithm.md §1.8, §3.1, §8 D9/B1).
#pragma once
#include <simbelief/belief/context_encoder.hpp>
#include <simbelief/belief/reward_decoder.hpp>
#include <simbelief/core/batch.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/dense.hpp>
#include <simbelief/detail/gemm.hpp>
#include <simbelief/distributions/diagonal_gaussian.hpp>
#include <simbelief/nn/mlp.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

namespace simbelief {

/// One ELBO evaluation, as means over the sequences. `kl` is unweighted; total = reconstruction +
/// kl_weight * kl. `finite` is false when the total is NaN or infinite (never thrown).
struct ElboStats {
  double reconstruction = 0;
  double kl = 0;
  double total = 0;
  bool finite = true;
};

/// sum += weight * x, fieldwise (UpdateStatistics).
inline void accumulate_stats(ElboStats& sum, const ElboStats& x, double weight) {
  sum.reconstruction += weight * x.reconstruction, sum.kl += weight * x.kl, sum.total += weight * x.total;
  sum.finite = sum.finite && x.finite;
}
/// Fieldwise maximum that keeps a NaN (UpdateStatistics).
inline void keep_maxima(ElboStats& max, const ElboStats& x) {
  max.reconstruction = detail::max_keeping_nan(max.reconstruction, x.reconstruction);
  max.kl = detail::max_keeping_nan(max.kl, x.kl);
  max.total = detail::max_keeping_nan(max.total, x.total);
  max.finite = max.finite && x.finite;
}

namespace detail {
/// VariBAD's "KL to the previous posterior": KL_t = KL(q_t || q_{t-1}) summed over K for each column
/// t*S + s of K x (T+1)S beliefs, with q_{-1} = N(0, I).
template <class S>
class PosteriorKLChain {
 public:
  /// Fills per_step() (1 x (T+1)S) and returns the sum over all columns.
  double forward(ConstMatrixRef<S> mean, ConstMatrixRef<S> logvar, Index sequences) {
    const Index K = mean.rows(), cols = mean.cols(), shift = cols - sequences;
    sequences_ = sequences;
    prev_mean_.resize(K, cols);
    prev_logvar_.resize(K, cols);
    prev_mean_.leftCols(sequences).setZero();
    prev_logvar_.leftCols(sequences).setZero();
    prev_mean_.rightCols(shift) = mean.leftCols(shift);
    prev_logvar_.rightCols(shift) = logvar.leftCols(shift);
    kl_diagonal_gaussian<S>(mean, logvar, prev_mean_, prev_logvar_, kl_);
    per_step_.resize(1, cols);
    per_step_ = kl_.colwise().sum();
    return per_step_.template cast<double>().sum();
  }
  const Matrix<S>& per_step() const noexcept { return per_step_; }

  /// Writes dL/dmean and dL/dlogvar of weight * sum for the inputs of the last forward; both sides
  /// of every KL receive gradient (q_{t-1} is not detached).
  void backward(ConstMatrixRef<S> mean, ConstMatrixRef<S> logvar, S weight, Matrix<S>& d_mean, Matrix<S>& d_logvar) {
    const Index shift = mean.cols() - sequences_;
    d_kl_.resize(mean.rows(), mean.cols());
    d_kl_.setConstant(weight);
    kl_diagonal_gaussian_backward<S>(mean, logvar, prev_mean_, prev_logvar_, d_kl_, d_mean, d_logvar, d_prev_mean_,
                                     d_prev_logvar_);
    d_mean.leftCols(shift) += d_prev_mean_.rightCols(shift);  // q_{t-1} of column c is column c - S
    d_logvar.leftCols(shift) += d_prev_logvar_.rightCols(shift);
  }

 private:
  Index sequences_ = 1;
  Matrix<S> prev_mean_, prev_logvar_, kl_, per_step_, d_kl_, d_prev_mean_, d_prev_logvar_;
};

/// The reference's decode_only_past aggregation (B1): sums the slices [0,1), [1,3), [3,6), ... of a
/// per-latent loss vector. They partition it, so the result is the plain sum; kept as a test of B1.
template <class S>
double triangular_slice_sum(const Vector<S>& per_latent) {
  double total = 0;
  for (Index k = 0, begin = 0; begin < per_latent.size(); ++k, begin += k) {
    const Index end = std::min<Index>(begin + k + 1, per_latent.size());
    total += double(per_latent.segment(begin, end - begin).sum());
  }
  return total;
}
}  // namespace detail

/// The SimBelief VAE (docs/algorithm.md §3.1): the ELBO of the context encoder q_phi and the reward decoder
/// p_phi over complete meta-episodes. Per sequence, from h_0 = 0 without resets: beliefs q_t,
/// t = 0..T; one reparameterised sample z_t per (t, s) (library sampler, caller's Rng); loss =
/// sum_t rec_t + kl_weight sum_t KL(q_t || q_{t-1}) with q_{-1} = N(0, I); the batch loss is the mean
/// over sequences. rec_t follows `decoding` (the reference's all_positions by default, §8 D9/B1).
///
/// Parameter blocks: the encoder's, then the decoder's. `loss_and_gradients` accumulates into them
/// (the caller zero_grads and steps the optimizer). No allocation after the first call at a shape.
/// @tparam Net models RecurrentModule, e.g. GRU
/// @tparam RewardDecoderT models SequenceRewardDecoder, e.g. BasicRewardDecoder (the default)
/// @throws ConfigError on an invalid Config (including the encoder's and decoder's)
template <RecurrentModule Net, class RewardDecoderT = BasicRewardDecoder<typename Net::Scalar>>
  requires SequenceRewardDecoder<RewardDecoderT> &&
           std::same_as<typename Net::Scalar, typename RewardDecoderT::Scalar>
class VAE {
 public:
  using Scalar = typename Net::Scalar;
  using S = Scalar;
  using Encoder = ContextEncoder<Net>;
  using Decoder = RewardDecoderT;
  using Decoding = typename Decoder::Decoding;
  struct Config {
    typename Encoder::Config encoder{};  ///< q_phi (GRU 128, K = 10, embeddings 16/32/16)
    typename Decoder::Config decoder{};  ///< p_phi (state embedding 32, hidden {64, 32})
    double kl_weight = 0.1;              ///< weight of the KL chain (reference 0.1; 1.0 in the cheetah and walker configs), >= 0
    Decoding decoding = Decoding::all_positions;  ///< all_positions = the reference (B1)
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("encoder", c.encoder);
      v("decoder", c.decoder);
      v("kl_weight", c.kl_weight);
      v("decoding", c.decoding);
    }
  };

  /// @param dims dims.obs = d_o (wrapped observation), dims.act = d_a
  VAE(Dims dims, Config config, Rng& rng)
      : config_(validated(std::move(config))),
        encoder_(dims, config_.encoder, rng),
        decoder_(encoder_.latent_dim(), dims.obs, config_.decoder, rng) {}

  /// The ELBO loss of the batch; accumulates its gradients into every block.
  ElboStats loss_and_gradients(const SequenceBatch<S>& batch, Rng& rng, const Compute& compute = Compute{}) {
    return run(batch, rng, Mode::gradients, compute);
  }
  /// The same value with the same Rng consumption, without gradients.
  double loss(const SequenceBatch<S>& batch, Rng& rng, const Compute& compute = Compute{}) {
    return run(batch, rng, Mode::value, compute).total;
  }
  /// The same value, decoding every (t, j) pair with the plain first layer: the test oracle (slow).
  double naive_loss(const SequenceBatch<S>& batch, Rng& rng)
    requires requires(Decoder d, ConstMatrixRef<S> m, Index n, Decoding c) { d.naive_pair_loss(m, m, m, n, c); }
  {
    return run(batch, rng, Mode::naive, Compute{}).total;
  }

  std::size_t num_parameter_blocks() const noexcept {
    return encoder_.num_parameter_blocks() + decoder_.num_parameter_blocks();
  }
  Vector<S>& parameters(std::size_t i) {
    const std::size_t n = encoder_.num_parameter_blocks();
    return i < n ? encoder_.parameters(i) : decoder_.parameters(i - n);
  }
  Vector<S>& gradients(std::size_t i) {
    const std::size_t n = encoder_.num_parameter_blocks();
    return i < n ? encoder_.gradients(i) : decoder_.gradients(i - n);
  }
  void zero_grad() {
    encoder_.zero_grad();
    decoder_.zero_grad();
  }

  Encoder& encoder() noexcept { return encoder_; }
  const Encoder& encoder() const noexcept { return encoder_; }
  Decoder& decoder() noexcept { return decoder_; }
  const Decoder& decoder() const noexcept { return decoder_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("encoder", encoder_);
    ar("decoder", decoder_);
  }

 private:
  enum class Mode { gradients, value, naive };

  static Config validated(Config c) {
    detail::require(std::isfinite(c.kl_weight) && c.kl_weight >= 0, "VAE::Config", "kl_weight",
                    "must be finite and >= 0", c.kl_weight);
    if constexpr (std::same_as<Decoding, RewardDecoding>)
      detail::require(c.decoding == RewardDecoding::all_positions || c.decoding == RewardDecoding::past_only,
                      "VAE::Config", "decoding", "must be all_positions or past_only", static_cast<int>(c.decoding));
    return c;
  }

  ElboStats run(const SequenceBatch<S>& batch, Rng& rng, Mode mode, const Compute& compute) {
    const Index Sq = batch.sequences;
    SIMBELIEF_ASSERT(Sq > 0 && batch.steps > 0 && batch.next_obs.cols() == batch.steps * Sq,
                     "VAE: batch shape does not match its steps and sequences");
    const Matrix<S> none;  // no resets inside a meta-episode
    encoder_.encode_sequence(batch.actions, batch.next_obs, batch.rewards, Sq, none, compute);
    const Matrix<S>& mean = encoder_.mean();
    const Matrix<S>& logvar = encoder_.logvar();
    eps_.resize(mean.rows(), mean.cols());
    fill_standard_normal(eps_, rng);
    std_.resize(mean.rows(), mean.cols());
    std_.array() = (S(0.5) * logvar.array()).exp();
    z_.resize(mean.rows(), mean.cols());
    z_.array() = mean.array() + std_.array() * eps_.array();
    const S scale = S(1) / S(Sq);
    double rec = 0;
    if (mode == Mode::gradients)
      rec = decoder_.pair_loss_and_gradients(z_, batch.next_obs, batch.rewards, Sq, config_.decoding, scale, compute);
    else if (mode == Mode::value)
      rec = decoder_.pair_loss(z_, batch.next_obs, batch.rewards, Sq, config_.decoding, compute);
    else if constexpr (requires { decoder_.naive_pair_loss(z_, batch.next_obs, batch.rewards, Sq, config_.decoding); })
      rec = decoder_.naive_pair_loss(z_, batch.next_obs, batch.rewards, Sq, config_.decoding);
    const double kl = kl_.forward(mean, logvar, Sq);
    ElboStats stats;
    stats.reconstruction = rec / double(Sq);
    stats.kl = kl / double(Sq);
    stats.total = stats.reconstruction + config_.kl_weight * stats.kl;
    stats.finite = std::isfinite(stats.total);
    if (mode != Mode::gradients) return stats;
    kl_.backward(mean, logvar, S(config_.kl_weight) * scale, d_mean_, d_logvar_);
    const Matrix<S>& dz = decoder_.latent_gradient();
    d_mean_ += dz;  // z = mean + exp(logvar / 2) eps
    d_logvar_.array() += S(0.5) * dz.array() * std_.array() * eps_.array();
    encoder_.backward_sequence(d_mean_, d_logvar_, compute);
    return stats;
  }

  Config config_;
  Encoder encoder_;
  Decoder decoder_;
  detail::PosteriorKLChain<S> kl_;
  Matrix<S> eps_, std_, z_, d_mean_, d_logvar_;
};

static_assert(ParameterBlocks<VAE<GRU>>);
static_assert(ParameterBlocks<VAE<GRUd>>);

}  // namespace simbelief
