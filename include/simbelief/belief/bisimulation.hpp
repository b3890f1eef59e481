// SPDX-License-Identifier: MIT
/// @file
/// @brief The belief-similarity (bisimulation) loss of paper eq. 5 as pure functions: the pairing
/// rule, the dynamics-distance target and both loss forms with their gradients (docs/algorithm.md §3.3, D2–D5).
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>

#include <array>
#include <cmath>
#include <vector>

namespace simbelief {

/// How rows are paired with a partner row of another task.
enum class BisimPairing {
  task_reversal,       ///< the reference: row (task m, index k) <-> (task M-1-m, index k)
  random_derangement,  ///< tasks permuted at random with no fixed point (same index k)
};

/// Names of the pairing rules in configs (core/describe.hpp).
constexpr std::array<EnumName<BisimPairing>, 2> enum_names(BisimPairing) {
  return {{
      EnumName<BisimPairing>{BisimPairing::task_reversal, "task_reversal"},
      EnumName<BisimPairing>{BisimPairing::random_derangement, "random_derangement"},
  }};
}

/// How the belief distances are matched to the dynamics distances.
enum class BisimLossForm {
  global_norm,  ///< the reference: (||Z||_F - ||D||_F)^2 over the whole batch (one scalar match)
  per_pair,     ///< DBC-style: mean_n (sum_k |z_n,k - z_pi(n),k| - d_n)^2, d_n = mean_f D_n,f
};

/// Names of the loss forms in configs (core/describe.hpp).
constexpr std::array<EnumName<BisimLossForm>, 2> enum_names(BisimLossForm) {
  return {{
      EnumName<BisimLossForm>{BisimLossForm::global_norm, "global_norm"},
      EnumName<BisimLossForm>{BisimLossForm::per_pair, "per_pair"},
  }};
}

/// Which Wasserstein-2 distance between the predicted latent transitions enters D.
enum class BisimW2 {
  per_dimension,  ///< the reference: sqrt(dmu_f^2 + dsigma_f^2) for each latent state dim f (D is F x N)
  diagonal,       ///< the closed form sqrt(sum_f dmu_f^2 + dsigma_f^2) of diagonal Gaussians (D is 1 x N)
};

/// Names of the W2 distances in configs (core/describe.hpp).
constexpr std::array<EnumName<BisimW2>, 2> enum_names(BisimW2) {
  return {{
      EnumName<BisimW2>{BisimW2::per_dimension, "per_dimension"},
      EnumName<BisimW2>{BisimW2::diagonal, "diagonal"},
  }};
}

/// Partner index of each of the `tasks * per_task` rows (rows laid out task-major: n = m * per_task + k),
/// written to `partner` (whose capacity is kept, so repeated calls do not allocate).
/// The reversal is an involution; with the random derangement a pair may appear once or twice.
inline void bisim_partners(Index tasks, Index per_task, BisimPairing pairing, Rng& rng, std::vector<Index>& partner) {
  const std::size_t rows = static_cast<std::size_t>(tasks * per_task);
  partner.resize(rows + static_cast<std::size_t>(tasks));
  Index* task_partner = partner.data() + rows;  // the task-level permutation, in the tail
  if (pairing == BisimPairing::task_reversal || tasks < 2) {
    for (Index m = 0; m < tasks; ++m) task_partner[m] = tasks - 1 - m;
  } else {
    // Sattolo's algorithm: a uniformly random cyclic permutation, hence no fixed point.
    for (Index m = 0; m < tasks; ++m) task_partner[m] = m;
    for (Index i = tasks - 1; i > 0; --i) {
      const Index j = Index(uniform_index(rng, std::uint64_t(i)));
      std::swap(task_partner[i], task_partner[j]);
    }
  }
  for (Index m = 0; m < tasks; ++m)
    for (Index k = 0; k < per_task; ++k) partner[std::size_t(m * per_task + k)] = task_partner[m] * per_task + k;
  partner.resize(rows);
}
inline std::vector<Index> bisim_partners(Index tasks, Index per_task, BisimPairing pairing, Rng& rng) {
  std::vector<Index> partner;
  bisim_partners(tasks, per_task, pairing, rng, partner);
  return partner;
}

/// out.col(n) = in.col(partner[n]).
template <class S>
void gather_partners(ConstMatrixRef<S> in, const std::vector<Index>& partner, Matrix<S>& out) {
  out.resize(in.rows(), in.cols());
  for (Index n = 0; n < in.cols(); ++n) out.col(n) = in.col(partner[std::size_t(n)]);
}

/// Assembles the dynamics distance D (docs/algorithm.md §3.3) from the no-gradient predictions of both members
/// of every pair: reward r_i, r_j (1 x N); transition means and stds (F x N); inverse actions (A x N).
///   D_{f,n} = Huber(r_i - r_j)_n + W2_{f,n} + a_bar,  a_bar = mean over all entries |I_i - I_j|
/// (a_bar is one scalar for the whole batch, D4). With BisimW2::diagonal, D is 1 x N.
template <class S>
void bisim_target(ConstMatrixRef<S> reward_i, ConstMatrixRef<S> reward_j, ConstMatrixRef<S> mean_i,
                  ConstMatrixRef<S> std_i, ConstMatrixRef<S> mean_j, ConstMatrixRef<S> std_j,
                  ConstMatrixRef<S> inverse_i, ConstMatrixRef<S> inverse_j, BisimW2 w2, Matrix<S>& distance) {
  const Index n = reward_i.cols(), f = mean_i.rows();
  const S a_bar = (inverse_i - inverse_j).cwiseAbs().mean();
  distance.resize(w2 == BisimW2::per_dimension ? f : 1, n);
  for (Index c = 0; c < n; ++c) {
    const S r = huber(reward_i(0, c) - reward_j(0, c));
    if (w2 == BisimW2::per_dimension) {
      for (Index i = 0; i < f; ++i) {
        const S dm = mean_i(i, c) - mean_j(i, c), ds = std_i(i, c) - std_j(i, c);
        distance(i, c) = r + std::sqrt(dm * dm + ds * ds) + a_bar;
      }
    } else {
      S sq = 0;
      for (Index i = 0; i < f; ++i) {
        const S dm = mean_i(i, c) - mean_j(i, c), ds = std_i(i, c) - std_j(i, c);
        sq += dm * dm + ds * ds;
      }
      distance(0, c) = r + std::sqrt(sq) + a_bar;
    }
  }
}

/// The bisimulation loss on belief samples z (K x N) against the constant target D, with dL/dz
/// written to d_z (the partner terms folded back: Z_n depends on z_n and z_pi(n)).
/// global_norm: Z = Huber(z_n - z_pi(n)) elementwise, L = (||Z||_F - ||D||_F)^2.
/// per_pair:    L = mean_n (||z_n - z_pi(n)||_1 - mean_f D_{f,n})^2.
template <class S>
S bisim_loss(ConstMatrixRef<S> z, const std::vector<Index>& partner, ConstMatrixRef<S> distance, BisimLossForm form,
             Matrix<S>& d_z) {
  const Index k = z.rows(), n = z.cols();
  d_z.setZero(k, n);
  if (form == BisimLossForm::global_norm) {
    double z2 = 0;
    for (Index c = 0; c < n; ++c)
      for (Index i = 0; i < k; ++i) {
        const S h = huber(z(i, c) - z(i, partner[std::size_t(c)]));
        z2 += double(h) * double(h);
      }
    const double z_norm = std::sqrt(z2), d_norm = double(distance.norm());
    const double diff = z_norm - d_norm;
    // dL/dZ = 2 (||Z|| - ||D||) Z / ||Z||; guarded where ||Z|| = 0 (all pairs identical).
    const double scale = z_norm > 0 ? 2.0 * diff / z_norm : 0.0;
    for (Index c = 0; c < n; ++c) {
      const Index p = partner[std::size_t(c)];
      for (Index i = 0; i < k; ++i) {
        const S x = z(i, c) - z(i, p);
        const S g = S(scale) * huber(x) * huber_derivative(x);
        d_z(i, c) += g;
        d_z(i, p) -= g;
      }
    }
    return S(diff * diff);
  }
  double loss = 0;
  for (Index c = 0; c < n; ++c) {
    const Index p = partner[std::size_t(c)];
    S l1 = 0;
    for (Index i = 0; i < k; ++i) l1 += std::abs(z(i, c) - z(i, p));
    const S residual = l1 - distance.col(c).mean();
    loss += double(residual) * double(residual);
    const S g = S(2) * residual / S(n);
    for (Index i = 0; i < k; ++i) {
      const S x = z(i, c) - z(i, p);
      const S sign = x > 0 ? S(1) : (x < 0 ? S(-1) : S(0));
      d_z(i, c) += g * sign;
      d_z(i, p) -= g * sign;
    }
  }
  return S(loss / double(n));
}

}  // namespace simbelief
