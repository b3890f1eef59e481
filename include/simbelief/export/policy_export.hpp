// SPDX-License-Identifier: MIT
/// @file
/// @brief write_policy_header: the adaptive policy of a trained SimBelief agent (context encoder,
/// belief heads, mixture, actor) as one dependency-free C++ header with an explicit hidden state,
/// reproducing the library's deterministic actions bit for bit (docs/export.md).
#pragma once
#include <simbelief/belief/gaussian_mixture_belief.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/gemm.hpp>
#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/version.hpp>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace simbelief {

/// How the exported policy forms and carries its beliefs; MetaTrainer's overload fills it from the
/// trainer's Config.
struct PolicyExportOptions {
  std::string name = "simbelief_policy";  ///< C++ namespace of the generated code (an identifier)
  bool eval_prior_from_latent = false;    ///< B8 fix (MetaTrainer::Config::fix_eval_prior): b_l starts at psi_l(0), not (0, 0)
  bool reset_after_encode = false;        ///< B4 fix (MetaTrainer::Config::fix_reset_after_encode)
  Index meta_episode_steps = 0;           ///< T = N * H; with the B4 quirk, step() number T zeroes h before encoding (0: never)
};

namespace detail {

inline bool is_identifier(std::string_view s) {
  if (s.empty()) return false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    if (!(alpha || (i > 0 && c >= '0' && c <= '9'))) return false;
  }
  return true;
}

/// Round-trip-exact literal of v (hexfloat; non-finite values through numeric_limits).
template <class S>
std::string exact_literal(S v) {
  if (std::isnan(v)) return "std::numeric_limits<real>::quiet_NaN()";
  if (std::isinf(v)) return v > 0 ? "std::numeric_limits<real>::infinity()" : "-std::numeric_limits<real>::infinity()";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%a", static_cast<double>(v));
  return std::string(buf) + (std::is_same_v<S, float> ? "f" : "");
}

template <class S>
void emit_array(std::ostream& out, const std::string& name, const S* p, Index n) {
  out << "inline constexpr real " << name << "[" << std::max<Index>(n, 1) << "] = {";
  for (Index i = 0; i < n; ++i) out << (i % 6 == 0 ? "\n    " : " ") << exact_literal(p[i]) << ",";
  if (n == 0) out << "0";
  out << "\n};\n";
}

inline int activation_code(Activation a, const char* where) {
  switch (a) {
    case Activation::identity: return 0;
    case Activation::relu: return 1;
    case Activation::tanh: return 2;
    default:
      throw ConfigError(std::string("write_policy_header: ") + where + " uses the activation '" +
                        std::string(activation_name(a)) + "', which the exporter does not support (identity, relu, tanh)");
  }
}

/// An MLP as a flat parameter array plus a layer table.
template <class S>
void emit_mlp(std::ostream& out, const std::string& name, const BasicMLP<S>& net, const char* where) {
  const Vector<S>& p = net.parameters();
  emit_array(out, name + "_p", p.data(), p.size());
  std::vector<Index> dims{net.input_dim()};
  for (Index h : net.config().hidden) dims.push_back(h);
  dims.push_back(net.output_dim());
  const int hidden_act = activation_code(net.config().hidden_activation, where);
  const int out_act = activation_code(net.config().output_activation, where);
  out << "inline constexpr Layer " << name << "_layers[" << dims.size() - 1 << "] = {";
  Index offset = 0;
  for (std::size_t l = 0; l + 1 < dims.size(); ++l) {
    const Index in = dims[l], o = dims[l + 1];
    out << "\n    {" << name << "_p + " << offset << ", " << name << "_p + " << offset + o * in << ", " << o << ", " << in
        << ", " << (l + 2 == dims.size() ? out_act : hidden_act) << "},";
    offset += o * in + o;
  }
  out << "\n};\n";
  out << "inline constexpr int " << name << "_depth = " << dims.size() - 1 << ";\n";
  out << "inline constexpr int " << name << "_width = " << *std::max_element(dims.begin(), dims.end()) << ";\n";
}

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

}  // namespace detail

/// Writes the adaptive policy of `learner` (a BisimBeliefLearner over a BasicGRU encoder) and
/// `agent` (a SAC whose policy is a TanhGaussianPolicy over a BasicMLP) as a C++ header that needs
/// only the standard library: namespace `options.name` with `State`, `reset`, `step`, `belief` and
/// `act`, weights as constexpr arrays of hexfloat literals. Its actions equal the library's
/// deterministic actions (MetaTrainer::evaluate) bit for bit under the conditions in docs/export.md.
/// @throws ConfigError on an invalid name or an activation the exporter does not support
template <class Learner, class Agent>
void write_policy_header(std::ostream& out, const Learner& learner, const Agent& agent, const PolicyExportOptions& options) {
  using S = typename Learner::Scalar;
  static_assert(std::is_same_v<S, typename Agent::Scalar>, "write_policy_header: learner and agent scalars differ");
  static_assert(std::is_same_v<S, float>, "write_policy_header: the kernels mirror Eigen's float paths (the library's precision)");
  using Net = std::remove_cvref_t<decltype(learner.encoder().net())>;
  static_assert(std::is_same_v<Net, BasicGRU<S>>, "write_policy_header: the context encoder must be a BasicGRU");
  using PolicyNet = std::remove_cvref_t<decltype(agent.policy().net())>;
  static_assert(std::is_same_v<PolicyNet, BasicMLP<S>>, "write_policy_header: the policy network must be a BasicMLP");
  if (!detail::is_identifier(options.name))
    throw ConfigError("write_policy_header: name '" + options.name + "' is not a C++ identifier");
  if (options.meta_episode_steps < 0)
    throw ConfigError("write_policy_header: meta_episode_steps must be >= 0, got " + std::to_string(options.meta_episode_steps));

  const auto& enc = learner.encoder();
  const auto& ec = enc.config();
  const auto& lc = learner.config();
  const auto& belief = learner.belief();
  const auto& bc = belief.config();
  const Index K = enc.latent_dim(), H = enc.hidden_dim(), d_o = enc.dims().obs, d_a = agent.policy().action_dim();
  const bool vectorized = Eigen::internal::packet_traits<S>::Vectorizable;
#ifdef EIGEN_VECTORIZE_FMA
  const bool fused = true;
#else
  const bool fused = false;
#endif
  const std::string real = std::is_same_v<S, float> ? "float" : "double";

  out << "// Generated by simbelief " << SIMBELIEF_VERSION_MAJOR << "." << SIMBELIEF_VERSION_MINOR << "."
      << SIMBELIEF_VERSION_PATCH << " (simbelief::write_policy_header); do not edit.\n"
      << "// The SimBelief adaptive policy: context encoder (embeddings + GRU), belief heads b_r and b_l,\n"
      << "// their Gaussian mixture, and the actor's deterministic action tanh(mean). Standard library only.\n"
      << "// Bitwise equal to the library's deterministic actions when compiled with FMA contraction on an\n"
      << "// FMA machine (see docs/export.md); the constants below record the generating build.\n"
      << "#pragma once\n#include <cmath>\n#include <cstdint>\n#include <cstring>\n#include <limits>\n\nnamespace " << options.name << " {\n\n"
      << "using real = " << real << ";\n"
      << "inline constexpr int obs_dim = " << d_o << ";     // the BAMDP wrapper's observation (done flag last)\n"
      << "inline constexpr int action_dim = " << d_a << ";  // policy space [-1, 1]\n"
      << "inline constexpr int latent_dim = " << K << ";\n"
      << "inline constexpr int hidden_dim = " << H << ";\n"
      << "inline constexpr long long meta_episode_steps = " << options.meta_episode_steps << ";\n"
      << "inline constexpr bool eval_prior_from_latent = " << (options.eval_prior_from_latent ? "true" : "false") << ";\n"
      << "inline constexpr bool reset_after_encode = " << (options.reset_after_encode ? "true" : "false") << ";\n"
      << "inline constexpr int offset_mode = "
      << (bc.offset == OffsetMode::none ? 0 : (bc.offset == OffsetMode::outside ? 1 : 2)) << ";  // 0 none, 1 outside, 2 inside\n"
      << "inline constexpr bool has_latent_belief = " << (lc.latent_belief ? "true" : "false") << ";\n\n"
      << "/// The hidden state: the GRU state h and the beliefs after the transitions seen so far.\n"
      << "struct State {\n  real h[hidden_dim];\n  real mu_r[latent_dim], logvar_r[latent_dim];  // b_r = q_phi(h)\n"
      << "  real mu_l[latent_dim], logvar_l[latent_dim];  // b_l = psi_l(h)\n  long long steps;  // transitions of this meta-episode\n};\n\n"
      << "namespace detail {\n"
      << "inline constexpr bool eigen_fma = " << (fused ? "true" : "false") << ";    // Eigen's pmadd is an FMA in the generating build\n"
      << "inline constexpr bool gemv_fused = " << (detail::gemv_fused ? "true" : "false") << ";   // one-column products use std::fma\n"
      << "inline constexpr bool vectorized = " << (vectorized ? "true" : "false") << ";\n"
      << "inline constexpr int packet = " << Eigen::internal::packet_traits<S>::size << ";         // Eigen packet width\n"
      << "inline constexpr real logistic_upper = " << detail::exact_literal(S(fused ? 15.7243833541870117f : 15.6437711715698242f)) << ";\n"
      << "inline constexpr real tanh_clamp = " << detail::exact_literal(S(fused ? 7.99881172180175781f : 7.90531110763549805f)) << ";\n";
  // Mixture constants, cast exactly as BasicGaussianMixtureBelief does.
  const double total = bc.weight_specific + bc.weight_latent;
  out << "inline constexpr real w_r = " << detail::exact_literal(S(bc.weight_specific / total)) << ";\n"
      << "inline constexpr real w_l = " << detail::exact_literal(S(bc.weight_latent / total)) << ";\n"
      << "inline constexpr real min_variance = " << detail::exact_literal(S(bc.min_variance)) << ";\n"
      << "inline constexpr real min_log_variance = " << detail::exact_literal(S(bc.min_log_variance)) << ";\n"
      << "inline constexpr real max_log_variance = " << detail::exact_literal(S(bc.max_log_variance)) << ";\n"
      << "inline constexpr real latent_logvar_min = " << detail::exact_literal(S(lc.latent_logvar_min)) << ";\n"
      << "inline constexpr real latent_logvar_max = " << detail::exact_literal(S(lc.latent_logvar_max)) << ";\n";

  // Weights. Encoder blocks: extractors (action, state, reward; zero widths absent), GRU, heads.
  out << "\n// ---- weights ----\n";
  // Layer must be complete before the tables: emit the kernels' Layer first by splitting the text.
  const std::string kernels = detail::policy_kernels;
  const std::size_t layer_pos = kernels.find("struct Layer {");
  const std::size_t layer_end = kernels.find("};", layer_pos) + 2;
  out << kernels.substr(layer_pos, layer_end - layer_pos) << "\n";
  const std::array<Index, 3> widths{ec.action_embedding, ec.state_embedding, ec.reward_embedding};
  const std::array<Index, 3> in_dims{enc.dims().act, d_o, 1};
  const std::array<const char*, 3> names{"action_embedding", "state_embedding", "reward_embedding"};
  std::vector<int> sources;
  std::size_t block = 0;
  Index widest = 1;
  for (int k = 0; k < 3; ++k) {
    const std::size_t u = std::size_t(k);
    if (widths[u] == 0) continue;
    const Vector<S>& p = enc.parameters(block++);
    const std::string n = names[u];
    detail::emit_array(out, n + "_p", p.data(), p.size());
    out << "inline constexpr Layer " << n << "_layers[1] = {{" << n << "_p, " << n << "_p + " << widths[u] * in_dims[u]
        << ", " << widths[u] << ", " << in_dims[u] << ", 1}};\n";
    sources.push_back(k);
    widest = std::max(widest, widths[u]);
  }
  out << "inline constexpr int embedding_count = " << sources.size() << ";\n"
      << "inline constexpr int embedding_width = " << widest << ";\n"
      << "inline constexpr int embedding_source[" << std::max<std::size_t>(sources.size(), 1) << "] = {";
  for (int s : sources) out << s << ", ";
  out << (sources.empty() ? "0" : "") << "};  // 0 action, 1 next observation, 2 reward\n"
      << "inline constexpr const Layer (*embeddings[" << std::max<std::size_t>(sources.size(), 1) << "])[1] = {";
  for (int s : sources) out << "&" << names[std::size_t(s)] << "_layers, ";
  out << (sources.empty() ? "nullptr" : "") << "};\n";
  const Vector<S>& gru = enc.net().parameters();
  out << "inline constexpr int gru_input_dim = " << enc.input_dim() << ";\n";
  detail::emit_array(out, "gru_p", gru.data(), gru.size());
  const Vector<S>& head = enc.parameters(block + 1);
  detail::emit_array(out, "head_p", head.data(), head.size());
  out << "inline constexpr Layer head_layers[1] = {{head_p, head_p + " << 2 * K * H << ", " << 2 * K << ", " << H << ", 0}};\n";
  if (lc.latent_belief) {
    detail::emit_mlp(out, "latent_net", learner.latent_network(), "psi_l (latent_network)");
  } else {
    out << "inline constexpr int latent_net_width = 1;\n";
  }
  if (bc.offset != OffsetMode::none) {
    detail::emit_mlp(out, "offset_net", belief.offset_network(), "the offset network");
  } else {
    out << "inline constexpr int offset_net_width = 1;\n";
  }
  detail::emit_mlp(out, "policy_net", agent.policy().net(), "the policy network");
  if (!lc.latent_belief) out << "inline constexpr Layer latent_net_layers[1] = {{nullptr, nullptr, 0, 0, 0}};\n";
  if (bc.offset == OffsetMode::none) out << "inline constexpr Layer offset_net_layers[1] = {{nullptr, nullptr, 0, 0, 0}};\n";

  out << "\n// ---- kernels ----\n" << kernels.substr(0, layer_pos) << kernels.substr(layer_end) << detail::policy_api
      << "\n}  // namespace " << options.name << "\n";
  if (!out) throw SerializationError("write_policy_header: writing the header failed");
}

/// As above with the options of a MetaTrainer (its B4/B8 settings and meta-episode length T = N * H).
/// `name` is the namespace of the generated code.
template <class Trainer>
  requires requires(const Trainer& t) {
    t.learner();
    t.agent();
    t.config().fix_eval_prior;
    t.tasks().make_environment().episode_length();
  }
void write_policy_header(std::ostream& out, const Trainer& trainer, std::string_view name = "simbelief_policy") {
  PolicyExportOptions options;
  options.name = std::string(name);
  options.eval_prior_from_latent = trainer.config().fix_eval_prior;
  options.reset_after_encode = trainer.config().fix_reset_after_encode;
  options.meta_episode_steps = trainer.config().wrapper.episodes_per_task * trainer.tasks().make_environment().episode_length();
  write_policy_header(out, trainer.learner(), trainer.agent(), options);
}

}  // namespace simbelief
