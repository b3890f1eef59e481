// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicGRU<S> (GRU, GRUd): one-layer GRU with PyTorch's gate convention, sequence mode with
/// reset-before-encode and back-propagation through time, and an allocation-free single-step mode.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/gemm.hpp>
#include <simbelief/nn/init.hpp>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

namespace simbelief {



/// How BasicGRU initialises its parameters.
enum class GRUInit {
  orthogonal,     ///< stacked 3H x in and 3H x H weights orthogonal, all biases 0 (the reference)
  torch_default,  ///< every weight and bias ~ U(+-1/sqrt(H)) (PyTorch's nn.GRU default)
};

/// Names of the GRU inits in configs (core/describe.hpp).
constexpr std::array<EnumName<GRUInit>, 2> enum_names(GRUInit) {
  return {{
      EnumName<GRUInit>{GRUInit::orthogonal, "orthogonal"},
      EnumName<GRUInit>{GRUInit::torch_default, "torch_default"},
  }};
}

/// One-layer gated recurrent unit (Cho et al. 2014) in PyTorch's convention, where the reset gate
/// scales the whole recurrent term of the candidate, bias included:
///
///   r = sigma(W_ir x + b_ir + W_hr h + b_hr),  z = sigma(W_iz x + b_iz + W_hz h + b_hz),
///   n = tanh(W_in x + b_in + r (.) (W_hn h + b_hn)),  h' = (1 - z) (.) n + z (.) h.
///
/// Parameters are one flat vector holding PyTorch's `weight_ih_l0`, `weight_hh_l0`, `bias_ih_l0`,
/// `bias_hh_l0` in that order: W_ih (3H x in, gate row blocks r, z, n), W_hh (3H x H), b_ih (3H),
/// b_hh (3H). The matrices are the same as nn.GRU(in, H)'s but stored column-major, whereas torch
/// tensors are row-major: exchange them as `weight.t().contiguous()` (or flatten in Fortran order).
///
/// Sequence layout (see RecurrentModule): a batch of B sequences of T steps is an in x (T*B) matrix
/// whose column t*B + b is step t of sequence b. `forward_sequence` returns h_0 = 0, h_1, ..., h_T
/// (hidden x (T+1)*B, h_t as the cell produced it). A reset mask m (T x B, or empty for none)
/// multiplies the state *before* step t consumes x_t: h_{t+1} = cell(x_t, m(t, b) h_t); a 0 is
/// the reference's reset-before-encode (docs/algorithm.md §1.1, B4). `backward_sequence` runs full BPTT
/// through the cell and the mask.
///
/// `step(x, state)` is the acting mode: it runs the very same kernel on buffers of the same shape
/// and alignment as the sequence mode (the input projection is therefore done per step in both),
/// so acting step by step gives bitwise the states that `forward_sequence` returns (tested for
/// float and double; resetting is the caller's job: multiply the state columns first).
///
/// @code{.bib}
/// @inproceedings{cho2014gru,
///   title = {Learning Phrase Representations using {RNN} Encoder-Decoder for Statistical Machine Translation},
///   author = {Cho, Kyunghyun and van Merri{\"e}nboer, Bart and Gulcehre, Caglar and Bahdanau, Dzmitry and
///             Bougares, Fethi and Schwenk, Holger and Bengio, Yoshua},
///   booktitle = {EMNLP}, year = {2014}}
/// @endcode
/// @tparam S scalar type, float or double
/// @throws ConfigError from the constructor on a non-positive dimension or an invalid Config
template <class S>
class BasicGRU {
 public:
  using Scalar = S;
  using State = Matrix<S>;  ///< hidden x B, one sequence per column

  struct Config {
    GRUInit init = GRUInit::orthogonal;  ///< parameter init; orthogonal + zero biases is the reference's
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("init", c.init);
    }
  };

  /// @param in input dimension, @param out hidden size H. Draws W_ih then W_hh (or the whole flat
  /// vector, for torch_default) from rng.
  BasicGRU(Index in, Index out, Config config, Rng& rng) : in_(in), hidden_(out), config_(std::move(config)) {
    detail::require(in > 0, "BasicGRU", "in", "must be positive", in);
    detail::require(out > 0, "BasicGRU", "out (the hidden size)", "must be positive", out);
    detail::require(config_.init == GRUInit::orthogonal || config_.init == GRUInit::torch_default,
                    "BasicGRU::Config", "init", "must be GRUInit::orthogonal or GRUInit::torch_default",
                    static_cast<int>(config_.init));
    params_.setZero(parameter_count());
    grads_.setZero(parameter_count());
    if (config_.init == GRUInit::orthogonal) {
      Eigen::Map<Matrix<S>> w_ih(params_.data(), 3 * hidden_, in_);
      Eigen::Map<Matrix<S>> w_hh(params_.data() + w_hh_offset(), 3 * hidden_, hidden_);
      init_orthogonal(w_ih, rng);
      init_orthogonal(w_hh, rng);
    } else {
      const double bound = 1.0 / std::sqrt(static_cast<double>(hidden_));
      fill_uniform(params_, rng, -bound, bound);  // same order as PyTorch's parameter list
    }
  }

  /// A zero state for `batch` sequences (hidden x batch).
  State initial_state(Index batch) const { return State::Zero(hidden_, batch); }

  /// One step for x (in x B): state (hidden x B) <- cell(x, state), returned. No cache, no
  /// gradients, no allocation after the first call with a given B.
  const Matrix<S>& step(ConstMatrixRef<S> x, State& state, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(x.rows() == in_ && state.rows() == hidden_ && state.cols() == x.cols(),
                     "BasicGRU::step: x must be in x B and state hidden x B");
    act_.resize(hidden_, x.cols());
    cell(x, state, act_, compute);
    state = act_.h;
    return state;
  }

  /// Runs `batch` sequences (x: in x (T*batch)) from h_0 = 0 and caches for backward_sequence.
  /// `reset` is T x batch (multiplies the state before step t) or empty (0 x 0) for no resets.
  /// @returns all states h_0..h_T, hidden x ((T+1)*batch); valid until the next call.
  const Matrix<S>& forward_sequence(ConstMatrixRef<S> x, Index batch, ConstMatrixRef<S> reset,
                                    const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(batch > 0 && x.rows() == in_ && x.cols() % batch == 0,
                     "BasicGRU::forward_sequence: x must be in x (T*batch)");
    const Index H = hidden_, B = batch, T = x.cols() / batch;
    SIMBELIEF_ASSERT(reset.size() == 0 || (reset.rows() == T && reset.cols() == B),
                     "BasicGRU::forward_sequence: reset must be T x batch or empty");
    batch_ = B;
    x_ = x;
    mask_.resize(T * B);
    if (reset.size() == 0) {
      mask_.setOnes();
    } else {
      for (Index t = 0; t < T; ++t)
        for (Index b = 0; b < B; ++b) mask_(t * B + b) = reset(t, b);
    }
    states_.resize(H, (T + 1) * B);
    states_.leftCols(B).setZero();
    prev_.resize(H, T * B);
    gates_.resize(3 * H, T * B);
    recurrent_n_.resize(H, T * B);
    seq_.resize(H, B);
    for (Index t = 0; t < T; ++t) {
      const Index c = t * B;
      prev_.middleCols(c, B).array() = states_.middleCols(c, B).array().rowwise() * mask_.segment(c, B).array();
      cell(x_.middleCols(c, B), prev_.middleCols(c, B), seq_, compute);
      gates_.middleCols(c, B) = seq_.gates;
      recurrent_n_.middleCols(c, B) = seq_.gh.bottomRows(H);
      states_.middleCols(c + B, B) = seq_.h;
    }
    return states_;
  }

  /// forward_sequence without resets.
  const Matrix<S>& forward_sequence(ConstMatrixRef<S> x, Index batch, const Compute& compute = Compute{}) {
    const Matrix<S> none;  // 0 x 0: allocates nothing
    return forward_sequence(x, batch, none, compute);
  }

  /// BPTT for the last forward_sequence. dH is dL/dh_t for all T+1 states (hidden x ((T+1)*B)); the
  /// h_0 columns have no effect (h_0 is the constant 0). Accumulates dL/dtheta into gradients().
  /// @returns dL/dx, in x (T*B); valid until the next call.
  const Matrix<S>& backward_sequence(ConstMatrixRef<S> dH, const Compute& compute = Compute{}) {
    const ProductPrecision precision = compute.products();
    const Index H = hidden_, B = batch_, T = prev_.cols() / std::max<Index>(batch_, 1);
    SIMBELIEF_ASSERT(B > 0 && dH.rows() == H && dH.cols() == (T + 1) * B,
                     "BasicGRU::backward_sequence: dH must be hidden x ((T+1)*B) of the last forward_sequence");
    d_gi_.resize(3 * H, T * B);
    d_gh_.resize(3 * H, T * B);
    dx_.resize(in_, T * B);
    carry_.resize(H, B);
    d_prev_.resize(H, B);
    carry_ = dH.middleCols(T * B, B);  // carry_ = total dL/dh_{t+1} at the top of each iteration
    // W_hh^T once, contiguous: the per-step product then reads it in place instead of packing its
    // strided rows at every step (the same operands in the same order: the same bits).
    w_hh_transposed_.resize(H, 3 * H);
    w_hh_transposed_ = w_hh().transpose();
    for (Index t = T - 1; t >= 0; --t) {
      const Index c = t * B;
      const ConstMatrixRef<S> r = gates_.block(0, c, H, B);
      const ConstMatrixRef<S> z = gates_.block(H, c, H, B);
      const ConstMatrixRef<S> n = gates_.block(2 * H, c, H, B);
      const ConstMatrixRef<S> hp = prev_.middleCols(c, B);
      const ConstMatrixRef<S> hn = recurrent_n_.middleCols(c, B);
      // h' = n + z (h - n): dn = g (1 - z), dz = g (h - n), dh = g z (plus the recurrent products).
      d_prev_.array() = carry_.array() * z.array();
      d_gi_.block(2 * H, c, H, B).array() =
          carry_.array() * (S(1) - z.array()) * (S(1) - n.array().square());  // d(pre-tanh)
      d_gh_.block(2 * H, c, H, B).array() = d_gi_.block(2 * H, c, H, B).array() * r.array();
      d_gi_.block(0, c, H, B).array() =
          d_gi_.block(2 * H, c, H, B).array() * hn.array() * r.array() * (S(1) - r.array());
      d_gi_.block(H, c, H, B).array() =
          carry_.array() * (hp.array() - n.array()) * z.array() * (S(1) - z.array());
      d_gh_.block(0, c, 2 * H, B) = d_gi_.block(0, c, 2 * H, B);  // r and z see x and h alike
      detail::gemm_accumulate(d_prev_, w_hh_transposed_, d_gh_.middleCols(c, B), precision);
      if (t > 0) {
        carry_.array() = dH.middleCols(c, B).array() + d_prev_.array().rowwise() * mask_.segment(c, B).array();
      }
    }
    // Parameter and input gradients for all steps at once: one blocked GEMM each.
    Eigen::Map<Matrix<S>> g_w_ih(grads_.data(), 3 * H, in_);
    Eigen::Map<Matrix<S>> g_w_hh(grads_.data() + w_hh_offset(), 3 * H, H);
    Eigen::Map<Vector<S>> g_b_ih(grads_.data() + b_ih_offset(), 3 * H);
    Eigen::Map<Vector<S>> g_b_hh(grads_.data() + b_hh_offset(), 3 * H);
    detail::gemm_accumulate(g_w_ih, d_gi_, x_.transpose(), precision);
    detail::gemm_accumulate(g_w_hh, d_gh_, prev_.transpose(), precision);
    g_b_ih += d_gi_.rowwise().sum();
    g_b_hh += d_gh_.rowwise().sum();
    detail::gemm_assign(dx_, w_ih().transpose(), d_gi_, precision);
    return dx_;
  }

  void zero_grad() { grads_.setZero(); }

  Index input_dim() const { return in_; }
  Index hidden_dim() const { return hidden_; }
  Index output_dim() const { return hidden_; }
  /// 3H (in + H) + 6H.
  Index parameter_count() const { return 3 * hidden_ * (in_ + hidden_) + 6 * hidden_; }
  const Config& config() const noexcept { return config_; }

  /// Flat parameters [W_ih | W_hh | b_ih | b_hh] (PyTorch's order); may be updated or swapped for
  /// a vector of the same size between calls.
  Vector<S>& parameters() { return params_; }
  const Vector<S>& parameters() const { return params_; }
  /// Flat gradients, same layout; accumulated by backward_sequence, cleared by zero_grad.
  Vector<S>& gradients() { return grads_; }
  const Vector<S>& gradients() const { return grads_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("parameters", params_);
  }

 private:
  /// Scratch of one step (3H x B gate pre-activations and values, H x B new state).
  struct StepBuffers {
    Matrix<S> gi, gh, gates, h;
    void resize(Index hidden, Index batch) {
      gi.resize(3 * hidden, batch);
      gh.resize(3 * hidden, batch);
      gates.resize(3 * hidden, batch);
      h.resize(hidden, batch);
    }
  };

  Index w_hh_offset() const { return 3 * hidden_ * in_; }
  Index b_ih_offset() const { return 3 * hidden_ * (in_ + hidden_); }
  Index b_hh_offset() const { return b_ih_offset() + 3 * hidden_; }
  Eigen::Map<const Matrix<S>> w_ih() const { return Eigen::Map<const Matrix<S>>(params_.data(), 3 * hidden_, in_); }
  Eigen::Map<const Matrix<S>> w_hh() const {
    return Eigen::Map<const Matrix<S>>(params_.data() + w_hh_offset(), 3 * hidden_, hidden_);
  }
  Eigen::Map<const Vector<S>> b_ih() const {
    return Eigen::Map<const Vector<S>>(params_.data() + b_ih_offset(), 3 * hidden_);
  }
  Eigen::Map<const Vector<S>> b_hh() const {
    return Eigen::Map<const Vector<S>>(params_.data() + b_hh_offset(), 3 * hidden_);
  }

  /// The cell for one step, shared by step() and forward_sequence(): s.gates = (r, z, n),
  /// s.gh = W_hh h + b_hh (its n block is what r multiplies), s.h = h'. All element-wise work is
  /// done in `s`, whose shape and alignment are the same in both modes; Eigen's vectorised and
  /// scalar transcendental kernels differ in the last bits, so this is what makes the two modes agree.
  void cell(ConstMatrixRef<S> x, ConstMatrixRef<S> h, StepBuffers& s, const Compute& compute) const {
    const Index H = hidden_;
    const Eigen::Map<const Matrix<S>> w_input = w_ih(), w_hidden = w_hh();
    detail::gemm_assign(s.gi, w_input, x, compute.products());
    detail::gemm_assign(s.gh, w_hidden, h, compute.products());
    s.gi.colwise() += b_ih();
    s.gh.colwise() += b_hh();
    s.gates.topRows(2 * H).array() = (s.gi.topRows(2 * H).array() + s.gh.topRows(2 * H).array()).logistic();
    s.gates.bottomRows(H).array() =
        (s.gi.bottomRows(H).array() + s.gates.topRows(H).array() * s.gh.bottomRows(H).array()).tanh();
    // h' = (1 - z) n + z h, written as n + z (h - n).
    s.h.array() = s.gates.bottomRows(H).array() +
                  s.gates.middleRows(H, H).array() * (h.array() - s.gates.bottomRows(H).array());
  }

  Index in_;
  Index hidden_;
  Config config_;
  Vector<S> params_;
  Vector<S> grads_;
  // Training cache of the last forward_sequence.
  Index batch_ = 0;
  Matrix<S> x_;            // in x TB, the inputs
  RowVector<S> mask_;      // 1 x TB, reset multipliers (1 where no reset)
  Matrix<S> states_;       // H x (T+1)B, h_0..h_T
  Matrix<S> prev_;         // H x TB, masked state each step consumed
  Matrix<S> gates_;        // 3H x TB, r, z, n
  Matrix<S> recurrent_n_;  // H x TB, W_hn h + b_hn
  StepBuffers seq_, act_;  // per-step scratch: sequence mode, acting mode
  // Backward buffers.
  Matrix<S> d_gi_, d_gh_;  // 3H x TB, dL/d(W_ih x + b_ih) and dL/d(W_hh h + b_hh)
  Matrix<S> dx_;           // in x TB
  Matrix<S> carry_, d_prev_;  // H x B
  Matrix<S> w_hh_transposed_;  // H x 3H
};

using GRU = BasicGRU<float>;
using GRUd = BasicGRU<double>;
static_assert(RecurrentModule<GRU>);
static_assert(RecurrentModule<GRUd>);

}  // namespace simbelief
