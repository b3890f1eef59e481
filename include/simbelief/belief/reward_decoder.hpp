// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicRewardDecoder<S>: the VAE reward decoder p_phi with its factorised all-pairs
/// reconstruction (docs/algorithm.md §1.8, §3.1), and RewardDecoding, which pairs it averages over.
#pragma once
#include <simbelief/core/batch.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/dense.hpp>
#include <simbelief/detail/gemm.hpp>
#include <simbelief/nn/mlp.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

namespace simbelief {

/// Which (belief t, decode position j) pairs the reward reconstruction averages over.
enum class RewardDecoding {
  all_positions,  ///< the reference: every z_t, t = 0..T, decodes all T rewards, (1/T) sum_j, summed over t (B1)
  past_only,      ///< the paper's wording: for t >= 1, (1/t) sum_{j<t}; t = 0 contributes nothing
};

/// Names of the reward decodings in configs (core/describe.hpp).
constexpr std::array<EnumName<RewardDecoding>, 2> enum_names(RewardDecoding) {
  return {{
      EnumName<RewardDecoding>{RewardDecoding::all_positions, "all_positions"},
      EnumName<RewardDecoding>{RewardDecoding::past_only, "past_only"},
  }};
}

/// How a belief's reconstruction errors over its decode positions are reduced.
enum class RewardReduction {
  mean,  ///< the reference and BOReL: (1/T) sum_j (past_only: (1/t) sum_{j<t})
  sum,   ///< VariBAD's original (vae_avg_reconstruction_terms = False): sum_j, T times larger
};

/// Names of the reductions in configs (core/describe.hpp).
constexpr std::array<EnumName<RewardReduction>, 2> enum_names(RewardReduction) {
  return {{
      EnumName<RewardReduction>{RewardReduction::mean, "mean"},
      EnumName<RewardReduction>{RewardReduction::sum, "sum"},
  }};
}

/// The VAE reward decoder p_phi (docs/algorithm.md §1.8): r_hat = f([z, ReLU(Linear(d_o -> E)(o'))]) with
/// ReLU hidden layers and a Linear(-> 1) output, torch-default init throughout.
///
/// Parameter blocks: the state extractor (absent when state_embedding = 0), the first hidden layer
/// [W1 (h1 x (K+E), column-major), b1] with W1 = [W_z | W_e], and the MLP of the remaining layers.
///
/// The ELBO decodes every reward r_j (with o'_j) from every belief sample z_t of its sequence. The
/// factorised evaluation (`pair_loss*`) uses pre_{t,j} = W_z z_t + (W_e e_j + b1): A = W_z Z and
/// B = W_e E + b1 are computed once per sequence, so the first layer costs O(T) per sequence instead
/// of O(T^2); layers 2.. still run on all O(T^2) pair activations ReLU(A_t + B_j), in chunks of
/// `pair_chunk` columns so memory stays bounded and the working set stays in cache. Backward reduces
/// dpre over j for dA and over t for dB, then dW_z = dA Z^T, dW_e = dB E^T, dZ = W_z^T dA, dE = W_e^T dB.
/// No allocation after the first call at a given shape.
/// @tparam S float or double
/// @throws ConfigError on a non-positive dimension or an invalid Config
template <class S>
class BasicRewardDecoder {
 public:
  using Scalar = S;
  using Decoding = RewardDecoding;
  struct Config {
    Index state_embedding = 32;         ///< width of ReLU(Linear(d_o)) of o'; 0 drops the observation
    std::vector<Index> hidden{64, 32};  ///< ReLU hidden widths, at least one ([64, 32] point/panda, [64, 64] cheetah)
    Index pair_chunk = 1024;            ///< pair columns per pass through layers 2.. (a speed/memory knob)
    RewardReduction reduction = RewardReduction::mean;  ///< over a belief's decode positions (mean: the reference)
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("state_embedding", c.state_embedding);
      v("hidden", c.hidden);
      v("pair_chunk", c.pair_chunk);
      v("reduction", c.reduction);
    }
  };

  BasicRewardDecoder(Index latent_dim, Index obs_dim, Config config, Rng& rng)
      : config_(validated(latent_dim, obs_dim, std::move(config))),
        latent_(latent_dim),
        obs_(obs_dim),
        extractor_(make_extractor(obs_dim, config_, rng)),
        first_(make_first_layer(rng)),
        first_grad_(Vector<S>::Zero(first_.size())),
        rest_(width(), 1, {.hidden = std::vector<Index>(config_.hidden.begin() + 1, config_.hidden.end())}, rng) {}

  /// Naive decoder on pairs given as columns: z (K x n), next_obs (d_o x n) -> r_hat (1 x n), with
  /// the plain (unsplit) first layer. Inference buffers only.
  const Matrix<S>& predict(ConstMatrixRef<S> z, ConstMatrixRef<S> next_obs, const Compute& compute = Compute{}) {
    const Index E = embedding();
    input_.resize(latent_ + E, z.cols());
    input_.topRows(latent_) = z;
    if (E > 0) input_.bottomRows(E) = extractor_.front().predict(next_obs, compute);
    detail::dense_forward<S>(detail::ConstMap<S>(first_.data(), width(), latent_ + E), bias(), input_,
                             Activation::relu, first_out_, compute);
    return rest_.predict(first_out_, compute);
  }

  /// Factorised reconstruction sum over all sequences: sum_s sum_t sum_j w_{t,j} (r_hat(z_t, o'_j) - r_j)^2
  /// for beliefs z (K x (T+1)S) and transitions next_obs (d_o x T*S), rewards (1 x T*S), all with
  /// column t*S + s. No gradients, training caches untouched.
  double pair_loss(ConstMatrixRef<S> z, ConstMatrixRef<S> next_obs, ConstMatrixRef<S> rewards, Index sequences,
                   RewardDecoding decoding, const Compute& compute = Compute{}) {
    return run_pairs(z, next_obs, rewards, sequences, decoding, false, S(0), compute);
  }
  /// As pair_loss, and accumulates the parameter gradients of `scale * sum`; dL/dz is then in
  /// latent_gradient(). Returns the unscaled sum.
  double pair_loss_and_gradients(ConstMatrixRef<S> z, ConstMatrixRef<S> next_obs, ConstMatrixRef<S> rewards,
                                 Index sequences, RewardDecoding decoding, S scale,
                                 const Compute& compute = Compute{}) {
    return run_pairs(z, next_obs, rewards, sequences, decoding, true, scale, compute);
  }
  const Matrix<S>& latent_gradient() const noexcept { return dz_; }  ///< K x (T+1)S, time-major

  /// The same sum by evaluating predict() on every (t, j) pair: the test oracle.
  double naive_pair_loss(ConstMatrixRef<S> z, ConstMatrixRef<S> next_obs, ConstMatrixRef<S> rewards, Index sequences,
                         RewardDecoding decoding) {
    const Index T = next_obs.cols() / sequences;
    double total = 0;
    Matrix<S> obs(obs_, T), zs(latent_, T);
    for (Index s = 0; s < sequences; ++s) {
      for (Index j = 0; j < T; ++j) obs.col(j) = next_obs.col(j * sequences + s);
      for (Index t = 0; t <= T; ++t) {
        zs.colwise() = z.col(t * sequences + s);
        const Matrix<S>& r = predict(zs, obs, Compute{});
        const bool past = decoding == RewardDecoding::past_only;
        for (Index j = 0; j < (past ? t : T); ++j) {
          const double e = double(r(0, j)) - double(rewards(0, j * sequences + s));
          total += config_.reduction == RewardReduction::sum ? e * e : e * e / double(past ? t : T);
        }
      }
    }
    return total;
  }

  std::size_t num_parameter_blocks() const noexcept { return extractor_.size() + 2; }
  Vector<S>& parameters(std::size_t i) {
    if (i < extractor_.size()) return extractor_.front().parameters();
    return i == extractor_.size() ? first_ : rest_.parameters();
  }
  Vector<S>& gradients(std::size_t i) {
    if (i < extractor_.size()) return extractor_.front().gradients();
    return i == extractor_.size() ? first_grad_ : rest_.gradients();
  }
  void zero_grad() {
    for (BasicMLP<S>& e : extractor_) e.zero_grad();
    first_grad_.setZero();
    rest_.zero_grad();
  }
  Index latent_dim() const noexcept { return latent_; }
  Index obs_dim() const noexcept { return obs_; }
  const Config& config() const noexcept { return config_; }

  /// GEMM FLOPs of one pass of layers 2.. on one pair (backward with gradients costs twice that).
  double pair_forward_flops() const { return rest_.forward_flops(1); }

  template <class Archive>
  void serialize(Archive& ar) {
    if (!extractor_.empty()) ar("state_embedding", extractor_.front());
    ar("first_layer", first_);
    ar("rest", rest_);
  }

 private:
  struct Run {
    Index col, len, a, b;  // pair columns [col, col + len) use A column a and B columns b, b + 1, ...
  };

  static Config validated(Index latent_dim, Index obs_dim, Config c) {
    constexpr const char* where = "BasicRewardDecoder::Config";
    detail::require(latent_dim > 0, "BasicRewardDecoder", "latent_dim", "must be > 0", latent_dim);
    detail::require(obs_dim > 0, "BasicRewardDecoder", "obs_dim", "must be > 0", obs_dim);
    detail::require(c.state_embedding >= 0, where, "state_embedding", "must be >= 0", c.state_embedding);
    detail::require(!c.hidden.empty(), where, "hidden", "must have at least one layer (size)", c.hidden.size());
    for (Index h : c.hidden) detail::require(h > 0, where, "hidden", "widths must be > 0", h);
    detail::require(c.pair_chunk > 0, where, "pair_chunk", "must be > 0", c.pair_chunk);
    detail::require(c.reduction == RewardReduction::mean || c.reduction == RewardReduction::sum, where, "reduction",
                    "must be mean or sum", static_cast<int>(c.reduction));
    return c;
  }
  static std::vector<BasicMLP<S>> make_extractor(Index obs_dim, const Config& c, Rng& rng) {
    std::vector<BasicMLP<S>> out;
    if (c.state_embedding > 0)
      out.emplace_back(obs_dim, c.state_embedding,
                       typename BasicMLP<S>::Config{.hidden = {}, .output_activation = Activation::relu}, rng);
    return out;
  }
  Vector<S> make_first_layer(Rng& rng) const {
    const Index h1 = width(), in = latent_ + embedding();
    Vector<S> p(h1 * in + h1);
    detail::MutableMap<S> w(p.data(), h1, in);
    Eigen::Map<Vector<S>> b(p.data() + h1 * in, h1);
    init_torch_default(w, b, rng);
    return p;
  }
  Index width() const noexcept { return config_.hidden.front(); }
  Index embedding() const noexcept { return config_.state_embedding; }
  const S* bias() const { return first_.data() + width() * (latent_ + embedding()); }

  double run_pairs(ConstMatrixRef<S> z, ConstMatrixRef<S> next_obs, ConstMatrixRef<S> rewards, Index sequences,
                   RewardDecoding decoding, bool gradients, S scale, const Compute& compute) {
    const ProductPrecision precision = compute.products();
    const Index Sq = sequences, T = next_obs.cols() / Sq, K = latent_, E = embedding(), H1 = width();
    SIMBELIEF_ASSERT(T > 0 && next_obs.cols() == T * Sq && z.rows() == K && z.cols() == (T + 1) * Sq &&
                         rewards.cols() == T * Sq && next_obs.rows() == obs_,
                     "BasicRewardDecoder: z K x (T+1)S, next_obs d_o x T*S, rewards 1 x T*S");
    // Sequence-major copies: column s*(T+1) + t of zs_, s*T + j of obs_seq_ and rew_.
    zs_.resize(K, (T + 1) * Sq);
    obs_seq_.resize(obs_, T * Sq);
    rew_.resize(1, T * Sq);
    for (Index s = 0; s < Sq; ++s) {
      for (Index t = 0; t <= T; ++t) zs_.col(s * (T + 1) + t) = z.col(t * Sq + s);
      for (Index j = 0; j < T; ++j) {
        obs_seq_.col(s * T + j) = next_obs.col(j * Sq + s);
        rew_(0, s * T + j) = rewards(0, j * Sq + s);
      }
    }
    // The split first layer: A = W_z Z once per belief, B = W_e E + b1 once per position.
    const detail::ConstMap<S> w_z(first_.data(), H1, K), w_e(first_.data() + H1 * K, H1, E);
    a_.resize(H1, (T + 1) * Sq);
    detail::gemm_assign(a_, w_z, zs_, precision);
    b_.resize(H1, T * Sq);
    b_.colwise() = Eigen::Map<const Vector<S>>(bias(), H1);
    const Matrix<S>* e = nullptr;
    if (E > 0) {
      e = gradients ? &extractor_.front().forward(obs_seq_, compute) : &extractor_.front().predict(obs_seq_, compute);
      detail::gemm_accumulate(b_, w_e, *e, precision);
    }
    if (gradients) {
      da_.setZero(H1, a_.cols());
      db_.setZero(H1, b_.cols());
    }
    const bool past = decoding == RewardDecoding::past_only;
    const Index t_first = past ? 1 : 0;
    const Index total_pairs = Sq * (past ? T * (T + 1) / 2 : (T + 1) * T);
    const Index N = std::min(config_.pair_chunk, total_pairs);
    pairs_.resize(H1, N);
    target_.resize(1, N);
    weight_.resize(1, N);
    residual_.resize(1, N);
    if (static_cast<Index>(runs_.capacity()) < N) runs_.reserve(static_cast<std::size_t>(N));
    double sum = 0;
    Index s = 0, t = t_first, j = 0;
    for (bool done = false; !done;) {
      // Fill one chunk with the next pairs in (s, t, j) order, as runs of consecutive j.
      runs_.clear();
      Index col = 0;
      while (col < N && !done) {
        const Index j_end = past ? t : T;
        const Index len = std::min(N - col, j_end - j), a = s * (T + 1) + t, b = s * T + j;
        pairs_.middleCols(col, len) = (b_.middleCols(b, len).colwise() + a_.col(a)).cwiseMax(S(0));
        target_.middleCols(col, len) = rew_.middleCols(b, len);
        weight_.middleCols(col, len).setConstant(config_.reduction == RewardReduction::sum ? S(1) : S(1) / S(j_end));
        runs_.push_back({col, len, a, b});
        col += len;
        j += len;
        if (j == j_end) {
          j = 0;
          if (++t > T) {
            t = t_first;
            done = ++s == Sq;
          }
        }
      }
      if (col < N) {  // only the last chunk: zero-weight padding keeps every chunk the same shape
        pairs_.rightCols(N - col).setZero();
        target_.rightCols(N - col).setZero();
        weight_.rightCols(N - col).setZero();
      }
      const Matrix<S>& out = gradients ? rest_.forward(pairs_, compute) : rest_.predict(pairs_, compute);
      residual_ = out - target_;
      sum += double((weight_.array() * residual_.array().square()).sum());
      if (!gradients) continue;
      residual_.array() *= (S(2) * scale) * weight_.array();  // now dL/dr_hat
      const Matrix<S>& d_pairs = rest_.backward(residual_, compute);
      d_pre_.resize(H1, N);
      for (const Run& r : runs_) {
        d_pre_.middleCols(r.col, r.len) =
            (pairs_.middleCols(r.col, r.len).array() > S(0)).select(d_pairs.middleCols(r.col, r.len), S(0));
        da_.col(r.a) += d_pre_.middleCols(r.col, r.len).rowwise().sum();
        db_.middleCols(r.b, r.len) += d_pre_.middleCols(r.col, r.len);
      }
    }
    if (gradients) first_layer_backward(e, T, Sq, compute);
    return sum;
  }

  void first_layer_backward(const Matrix<S>* e, Index T, Index Sq, const Compute& compute) {
    const ProductPrecision precision = compute.products();
    const Index K = latent_, E = embedding(), H1 = width();
    detail::MutableMap<S> g_wz(first_grad_.data(), H1, K), g_we(first_grad_.data() + H1 * K, H1, E);
    Eigen::Map<Vector<S>> g_b(first_grad_.data() + H1 * (K + E), H1);
    detail::gemm_accumulate(g_wz, da_, zs_.transpose(), precision);
    g_b.noalias() += db_.rowwise().sum();
    const detail::ConstMap<S> w_z(first_.data(), H1, K), w_e(first_.data() + H1 * K, H1, E);
    dzs_.resize(K, zs_.cols());
    detail::gemm_assign(dzs_, w_z.transpose(), da_, precision);
    dz_.resize(K, zs_.cols());
    for (Index s = 0; s < Sq; ++s)
      for (Index t = 0; t <= T; ++t) dz_.col(t * Sq + s) = dzs_.col(s * (T + 1) + t);
    if (E > 0) {
      detail::gemm_accumulate(g_we, db_, e->transpose(), precision);
      de_.resize(E, db_.cols());
      detail::gemm_assign(de_, w_e.transpose(), db_, precision);
      extractor_.front().backward_parameters(de_, compute);
    }
  }

  Config config_;
  Index latent_, obs_;
  std::vector<BasicMLP<S>> extractor_;  // empty or one Linear(d_o -> E) + ReLU
  Vector<S> first_, first_grad_;        // [W1 = (W_z | W_e), b1] and its gradient
  BasicMLP<S> rest_;                    // layers 2.. (ReLU hidden, Linear -> 1)
  std::vector<Run> runs_;
  Matrix<S> zs_, obs_seq_, rew_, a_, b_, da_, db_, pairs_, d_pre_, target_, weight_, residual_, dzs_, dz_, de_;
  Matrix<S> input_, first_out_;  // predict()
};

using RewardDecoder = BasicRewardDecoder<float>;
using RewardDecoderd = BasicRewardDecoder<double>;

static_assert(SequenceRewardDecoder<RewardDecoder>);
static_assert(SequenceRewardDecoder<RewardDecoderd>);

}  // namespace simbelief
