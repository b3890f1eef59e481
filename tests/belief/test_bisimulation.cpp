// SPDX-License-Identifier: MIT
// belief/bisimulation.hpp: the pairing rule, the docs/algorithm.md §9 item 6 toy, and gradients of both forms.
#include <doctest/doctest.h>
#include <simbelief/belief/bisimulation.hpp>

#include <set>

#include "support/gradcheck.hpp"

namespace sb = simbelief;
using Eigen::MatrixXd;

TEST_CASE("bisimulation pairing: task-axis reversal and random derangement") {
  sb::Rng rng(1);
  const auto p = sb::bisim_partners(4, 3, sb::BisimPairing::task_reversal, rng);
  // row (task m, index k) <-> (task M-1-m, index k)
  for (sb::Index m = 0; m < 4; ++m)
    for (sb::Index k = 0; k < 3; ++k) CHECK(p[std::size_t(m * 3 + k)] == (3 - m) * 3 + k);
  for (std::size_t n = 0; n < p.size(); ++n) CHECK(p[std::size_t(p[n])] == sb::Index(n));  // involution
  for (int trial = 0; trial < 20; ++trial) {
    const auto d = sb::bisim_partners(5, 2, sb::BisimPairing::random_derangement, rng);
    std::set<sb::Index> targets;
    for (sb::Index m = 0; m < 5; ++m) {
      const sb::Index partner_task = d[std::size_t(m * 2)] / 2;
      CHECK(partner_task != m);                            // no fixed point
      CHECK(d[std::size_t(m * 2 + 1)] == partner_task * 2 + 1);  // same within-task index
      targets.insert(partner_task);
    }
    CHECK(targets.size() == 5);  // a permutation
  }
}

TEST_CASE("bisimulation loss: the docs/algorithm.md §9 item 6 toy gives 1.62") {
  // M = 2 tasks, B = 1, K = 1, F = 1.
  sb::Rng rng(0);
  const auto partner = sb::bisim_partners(2, 1, sb::BisimPairing::task_reversal, rng);
  MatrixXd z(1, 2);
  z << 0.2, 1.7;
  MatrixXd r_i(1, 2), r_j(1, 2), mu_i(1, 2), sd_i(1, 2), mu_j(1, 2), sd_j(1, 2), inv_i(1, 2), inv_j(1, 2);
  r_i << 0.0, 1.0;  // own belief
  r_j << 1.0, 0.0;  // partner belief
  mu_i << 0.0, 0.0;
  sd_i << 1.0, 1.0;
  mu_j << 0.6, 0.6;
  sd_j << 1.8, 1.8;
  inv_i << 0.1, 0.1;
  inv_j << -0.3, -0.3;
  MatrixXd d, dz;
  sb::bisim_target<double>(r_i, r_j, mu_i, sd_i, mu_j, sd_j, inv_i, inv_j, sb::BisimW2::per_dimension, d);
  CHECK(d(0, 0) == doctest::Approx(1.9));
  CHECK(d(0, 1) == doctest::Approx(1.9));
  CHECK(sb::bisim_loss<double>(z, partner, d, sb::BisimLossForm::global_norm, dz) == doctest::Approx(1.62));
  sb::bisim_target<double>(r_i, r_j, mu_i, sd_i, mu_j, sd_j, inv_i, inv_j, sb::BisimW2::diagonal, d);
  CHECK(d.rows() == 1);
  CHECK(d(0, 0) == doctest::Approx(1.9));  // one latent dim: both W2 forms agree
}

TEST_CASE("bisimulation loss: gradients w.r.t. the belief samples, both forms (double)") {
  sb::Rng rng(7);
  for (auto form : {sb::BisimLossForm::global_norm, sb::BisimLossForm::per_pair}) {
    for (auto pairing : {sb::BisimPairing::task_reversal, sb::BisimPairing::random_derangement}) {
      CAPTURE(int(form));
      CAPTURE(int(pairing));
      const auto partner = sb::bisim_partners(4, 3, pairing, rng);
      MatrixXd z(3, 12), d(5, 12), dz;
      sb::fill_standard_normal(z, rng);
      z *= 1.5;  // both Huber branches
      sb::fill_uniform(d, rng, 0.5, 2.0);
      sb::bisim_loss<double>(z, partner, d, form, dz);
      auto loss = [&] {
        MatrixXd unused;
        return sb::bisim_loss<double>(z, partner, d, form, unused);
      };
      const Eigen::VectorXd analytic = Eigen::Map<const Eigen::VectorXd>(dz.data(), dz.size());
      CHECK(sb::test::check_gradient(loss, sb::test::flat(z), analytic).relative_error < 1e-6);
    }
  }
}
