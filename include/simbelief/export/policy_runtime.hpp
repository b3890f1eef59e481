// SPDX-License-Identifier: MIT
/// @file
/// @brief The code that write_policy_header (export/policy_export.hpp) copies into every generated
/// header, as text: the kernels (products, Eigen's float exp, logistic and tanh, dense layers, MLPs,
/// the GRU cell) and the public API of the generated namespace (reset, step, belief, act).
#pragma once

namespace simbelief::detail {

// The kernels of the generated header. Each mirrors, rounding for rounding, what the library runs
// for one column (batch 1): gemm_accumulate's explicit one-column order, Eigen 3.4's float logistic
// (rational approximation; Eigen's own exp below -9 in packets, std::exp in scalar tails) and fast
// tanh as the GRU cell evaluates them, ReLU and clamps with Eigen's operand order, and the mixture's
// explicit std::fma. Every product that must not be contracted is written so that none can be.
inline constexpr const char* policy_kernels = R"KERNELS(
inline real mul(real a, real b) { return std::fma(a, b, real(-0.0)); }  // a * b, rounded once, never contracted
inline real madd(real a, real b, real c) {  // Eigen's pmadd
  if constexpr (eigen_fma) return std::fma(a, b, c);
  else return c + mul(a, b);
}
inline real max_of(real a, real b) { return b > a ? b : a; }  // Eigen's pmax(a, b) operand order
inline real min_of(real a, real b) { return b < a ? b : a; }

// y += W x for W (m x k, column-major): simbelief::detail::gemm_accumulate's one-column order
// (per block of 256 columns, a sum from 0 in column order, then added to y).
inline void gemv_accumulate(const real* w, int m, int k, const real* x, real* y) {
  for (int p = 0; p < k; p += 256) {
    const int end = k < p + 256 ? k : p + 256;
    for (int i = 0; i < m; ++i) {
      real acc = real(0);
      for (int j = p; j < end; ++j) {
        if constexpr (gemv_fused) acc = std::fma(w[j * m + i], x[j], acc);
        else acc = acc + mul(w[j * m + i], x[j]);
      }
      y[i] = y[i] + acc;
    }
  }
}

// Eigen 3.4's packet exp for float (AVX-512 variant when packet == 16, else the generic one).
inline real eigen_exp(real x0) {
  if constexpr (packet == 16) {
    real x = max_of(min_of(x0, real(88.3762626647950f)), real(-88.3762626647949f));
    const real m = std::floor(madd(x, real(1.44269504088896341f), real(0.5f)));
    const real r = std::fma(m, real(-0.6931471805599453f), x);
    const real r2 = r * r, r3 = r2 * r;
    real y = madd(real(1.9875691500E-4f), r, real(1.3981999507E-3f));
    real y1 = madd(real(4.1665795894E-2f), r, real(1.6666665459E-1f));
    const real y2 = r + real(1);
    y = madd(y, r, real(8.3334519073E-3f));
    y1 = madd(y1, r, real(5.0000001201E-1f));
    y = madd(y, r3, y1);
    y = madd(y, r2, y2);
    // 2^m from the exponent bits, as Eigen builds it (including its edge at m <= -127).
    const std::uint32_t bits = std::uint32_t(std::int32_t(m + real(127))) << 23;
    real two_m;
    std::memcpy(&two_m, &bits, sizeof two_m);
    return max_of(y * two_m, x0);
  } else {
    real x = max_of(min_of(x0, real(88.723f)), real(-88.723f));
    const real m = std::floor(madd(x, real(1.44269504088896341f), real(0.5f)));
    real r = madd(m, real(-0.693359375f), x);
    r = madd(m, real(2.12194440e-4f), r);
    const real r2 = r * r, r3 = r2 * r;
    real y = madd(real(1.9875691500E-4f), r, real(1.3981999507E-3f));
    real y1 = madd(real(4.1665795894E-2f), r, real(1.6666665459E-1f));
    const real y2 = r + real(1);
    y = madd(y, r, real(8.3334519073E-3f));
    y1 = madd(y1, r, real(5.0000001201E-1f));
    y = madd(y, r3, y1);
    y = madd(y, r2, y2);
    return max_of(std::ldexp(y, int(m)), x0);
  }
}

// Eigen 3.4's float logistic; `in_packet`: computed by a packet (exp below -9 is Eigen's own).
inline real eigen_logistic(real x0, bool in_packet) {
  const real x = min_of(x0, logistic_upper);
  const real x2 = x * x;
  real p = madd(x2, real(4.37031012579801e-11f), real(1.15627324459942e-07f));
  p = madd(x2, p, real(6.08574864600143e-05f));
  p = madd(x2, p, real(8.51377133304701e-03f));
  p = madd(x2, p, real(2.48287947061529e-01f));
  p = x * p;
  real q = madd(x2, real(6.10247389755681e-13f), real(5.76102136993427e-09f));
  q = madd(x2, q, real(6.29106785017040e-06f));
  q = madd(x2, q, real(1.70198817374094e-03f));
  q = madd(x2, q, real(1.16817656904453e-01f));
  q = madd(x2, q, real(9.93151921023180e-01f));
  const real logistic = p / q + real(0.5f);
  if (x0 < real(-9.f)) return in_packet ? eigen_exp(x0) : std::exp(x0);
  return logistic;
}

// Eigen 3.4's fast float tanh (generic_fast_tanh_float).
inline real eigen_tanh(real a) {
  const real x = max_of(min_of(a, tanh_clamp), -tanh_clamp);
  const bool tiny = std::fabs(a) < real(0.0004f);
  const real x2 = x * x;
  real p = madd(x2, real(-2.76076847742355e-16f), real(2.00018790482477e-13f));
  p = madd(x2, p, real(-8.60467152213735e-11f));
  p = madd(x2, p, real(5.12229709037114e-08f));
  p = madd(x2, p, real(1.48572235717979e-05f));
  p = madd(x2, p, real(6.37261928875436e-04f));
  p = madd(x2, p, real(4.89352455891786e-03f));
  p = x * p;
  real q = madd(x2, real(1.19825839466702e-06f), real(1.18534705686654e-04f));
  q = madd(x2, q, real(2.26843463243900e-03f));
  q = madd(x2, q, real(4.89352518554385e-03f));
  return tiny ? x : p / q;
}

struct Layer {
  const real* w;
  const real* b;
  int out, in, act;  // act: 0 identity, 1 relu, 2 tanh
};

// y = act(b + W x), as detail::dense_forward.
inline void dense(const Layer& l, const real* x, real* y) {
  for (int i = 0; i < l.out; ++i) y[i] = l.b[i];
  gemv_accumulate(l.w, l.out, l.in, x, y);
  for (int i = 0; i < l.out; ++i) {
    if (l.act == 1) y[i] = max_of(y[i], real(0));
    else if (l.act == 2) y[i] = eigen_tanh(y[i]);
  }
}

// BasicMLP::predict; `a` and `b` are scratch of at least the widest layer.
template <int Depth>
inline const real* mlp(const Layer (&layers)[Depth], const real* x, real* a, real* b) {
  const real* in = x;
  for (int l = 0; l < Depth; ++l) {
    real* out = (l % 2 == 0) ? a : b;
    dense(layers[l], in, out);
    in = out;
  }
  return in;
}

// One GRU cell step (BasicGRU::cell) in place on h.
inline void gru_step(const real* x, real* h) {
  real gi[3 * hidden_dim], gh[3 * hidden_dim], gates[3 * hidden_dim];
  for (int i = 0; i < 3 * hidden_dim; ++i) gi[i] = gh[i] = real(0);
  gemv_accumulate(gru_p, 3 * hidden_dim, gru_input_dim, x, gi);
  gemv_accumulate(gru_p + 3 * hidden_dim * gru_input_dim, 3 * hidden_dim, hidden_dim, h, gh);
  const real* b_ih = gru_p + 3 * hidden_dim * (gru_input_dim + hidden_dim);
  const real* b_hh = b_ih + 3 * hidden_dim;
  for (int i = 0; i < 3 * hidden_dim; ++i) {
    gi[i] = gi[i] + b_ih[i];
    gh[i] = gh[i] + b_hh[i];
  }
  constexpr int packet_end = vectorized ? (2 * hidden_dim / packet) * packet : 0;
  for (int i = 0; i < 2 * hidden_dim; ++i) gates[i] = eigen_logistic(gi[i] + gh[i], i < packet_end);
  for (int i = 0; i < hidden_dim; ++i)
    gates[2 * hidden_dim + i] = eigen_tanh(madd(gates[i], gh[2 * hidden_dim + i], gi[2 * hidden_dim + i]));
  for (int i = 0; i < hidden_dim; ++i) {
    const real n = gates[2 * hidden_dim + i];
    h[i] = madd(gates[hidden_dim + i], h[i] - n, n);
  }
}

inline void latent_belief(const real* h, real* mu, real* logvar) {
  if constexpr (!has_latent_belief) {
    for (int i = 0; i < latent_dim; ++i) mu[i] = logvar[i] = real(0);
  } else {
    real a[latent_net_width], b[latent_net_width];
    const real* out = mlp(latent_net_layers, h, a, b);
    for (int i = 0; i < latent_dim; ++i) {
      mu[i] = out[i];
      logvar[i] = min_of(max_of(out[latent_dim + i], latent_logvar_min), latent_logvar_max);
    }
  }
}
)KERNELS";

// The public functions of the generated header (after the weights).
inline constexpr const char* policy_api = R"API(
}  // namespace detail

/// Starts a meta-episode: h = 0, b_r = the encoder's prior (its heads at h = 0), b_l as the library's evaluation forms it.
inline void reset(State& s) {
  for (int i = 0; i < hidden_dim; ++i) s.h[i] = real(0);
  for (int i = 0; i < latent_dim; ++i) {
    s.mu_r[i] = detail::head_p[2 * latent_dim * hidden_dim + i];
    s.logvar_r[i] = detail::head_p[2 * latent_dim * hidden_dim + latent_dim + i];
  }
  if constexpr (eval_prior_from_latent) {
    detail::latent_belief(s.h, s.mu_l, s.logvar_l);
  } else {
    for (int i = 0; i < latent_dim; ++i) s.mu_l[i] = s.logvar_l[i] = real(0);
  }
  s.steps = 0;
}

/// Consumes one transition: the action taken (policy space, action_dim), the wrapper's observation after
/// the step (obs_dim, done flag last) and the reward; updates h and both beliefs.
inline void step(State& s, const real* action, const real* next_obs, real reward) {
  ++s.steps;
  if constexpr (!reset_after_encode && meta_episode_steps > 0) {
    if (s.steps == meta_episode_steps)  // B4: the reference zeroes h before encoding the last transition
      for (int i = 0; i < hidden_dim; ++i) s.h[i] = real(0);
  }
  real input[detail::gru_input_dim];
  real a[detail::embedding_width], b[detail::embedding_width];
  const real reward_in[1] = {reward};
  const real* sources[3] = {action, next_obs, reward_in};
  int row = 0;
  for (int e = 0; e < detail::embedding_count; ++e) {
    const real* y = detail::mlp(*detail::embeddings[e], sources[detail::embedding_source[e]], a, b);
    for (int i = 0; i < (*detail::embeddings[e])[0].out; ++i) input[row + i] = y[i];
    row += (*detail::embeddings[e])[0].out;
  }
  detail::gru_step(input, s.h);
  real out[2 * latent_dim];
  detail::dense(detail::head_layers[0], s.h, out);
  for (int i = 0; i < latent_dim; ++i) {
    s.mu_r[i] = out[i];
    s.logvar_r[i] = out[latent_dim + i];
  }
  detail::latent_belief(s.h, s.mu_l, s.logvar_l);
}

/// The mixture belief the actor conditions on (mean and clamped log-variance, latent_dim each).
inline void belief(const State& s, real* mean, real* log_variance) {
  real dmu[latent_dim] = {}, dvar[latent_dim] = {};
  if constexpr (offset_mode != 0) {
    real a[detail::offset_net_width], b[detail::offset_net_width];
    const real* out = detail::mlp(detail::offset_net_layers, s.h, a, b);
    for (int i = 0; i < latent_dim; ++i) {
      dmu[i] = out[i];
      const real raw = out[latent_dim + i];
      dvar[i] = raw < detail::min_variance ? detail::min_variance : raw;
    }
  }
  constexpr bool inside = offset_mode == 2, outside = offset_mode == 1;
  for (int i = 0; i < latent_dim; ++i) {
    const real dm = offset_mode != 0 ? dmu[i] : real(0), dv = offset_mode != 0 ? dvar[i] : real(0);
    const real ar = s.mu_r[i] + (inside ? dm : real(0)), al = s.mu_l[i] + (inside ? dm : real(0));
    const real sr = std::exp(s.logvar_r[i]) + (inside ? dv : real(0));
    const real sl = std::exp(s.logvar_l[i]) + (inside ? dv : real(0));
    const real m = std::fma(detail::w_r, ar, detail::w_l * al);
    const real raw = std::fma(-m, m, std::fma(detail::w_r, std::fma(ar, ar, sr), detail::w_l * std::fma(al, al, sl)));
    const real v = detail::min_variance < raw ? raw : detail::min_variance;
    mean[i] = outside ? m + dm : m;
    const real lv = std::log(outside ? v + dv : v);
    log_variance[i] = lv < detail::min_log_variance ? detail::min_log_variance
                                                    : (detail::max_log_variance < lv ? detail::max_log_variance : lv);
  }
}

/// The deterministic action tanh(mean) for the observation `obs` (obs_dim, the wrapper's acting observation).
inline void act(const State& s, const real* obs, real* action) {
  real x[obs_dim + 2 * latent_dim];
  for (int i = 0; i < obs_dim; ++i) x[i] = obs[i];
  belief(s, x + obs_dim, x + obs_dim + latent_dim);
  real a[detail::policy_net_width], b[detail::policy_net_width];
  const real* out = detail::mlp(detail::policy_net_layers, x, a, b);
  for (int i = 0; i < action_dim; ++i) {
    const real m = out[i];
    real y = std::isfinite(m) ? std::tanh(m) : (std::isnan(m) ? real(0) : (m > 0 ? real(1) : real(-1)));
    if (y == real(0)) y = real(1e-6);
    action[i] = y;
  }
}
)API";

}  // namespace simbelief::detail
