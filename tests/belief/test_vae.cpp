// SPDX-License-Identifier: MIT
// belief/vae.hpp: the ELBO gradient check for every block, factorised == naive reconstruction,
// hand values (docs/algorithm.md §9 items 2 and 10), the B1 slicing property, allocation-free updates, config errors.
#include <doctest/doctest.h>
#include <simbelief/belief/vae.hpp>
#include <simbelief/core/serialization.hpp>

#include <cmath>
#include <sstream>
#include <string>

#include "support/allocation_counter.hpp"
#include "env/config_error_check.hpp"
#include "support/gradcheck.hpp"

namespace {
namespace sb = simbelief;
using sb::Index;
using sb::Matrix;
using VAEd = sb::VAE<sb::GRUd>;

template <class S>
sb::SequenceBatch<S> random_batch(sb::Dims dims, Index T, Index S_, sb::Rng& rng) {
  sb::SequenceBatch<S> batch;
  batch.resize(dims, T, S_);
  sb::fill_uniform(batch.actions, rng, -1.0, 1.0);
  sb::fill_uniform(batch.next_obs, rng, -1.0, 1.0);
  sb::fill_uniform(batch.rewards, rng, -1.0, 1.0);
  return batch;
}

VAEd::Config small_config(sb::RewardDecoding decoding, Index chunk = 1024,
                          sb::RewardReduction reduction = sb::RewardReduction::mean) {
  return {.encoder = {.hidden_dim = 5, .latent_dim = 3, .action_embedding = 2, .state_embedding = 3,
                      .reward_embedding = 2},
          .decoder = {.state_embedding = 4, .hidden = {5, 4}, .pair_chunk = chunk, .reduction = reduction},
          .kl_weight = 0.7,
          .decoding = decoding};
}

std::string name(sb::RewardDecoding d) { return d == sb::RewardDecoding::all_positions ? "all_positions" : "past_only"; }

using simbelief::test::config_error_message;
}  // namespace

TEST_CASE("VAE: ELBO gradients with respect to every encoder and decoder block (double)") {
  for (sb::RewardReduction reduction : {sb::RewardReduction::mean, sb::RewardReduction::sum})
  for (sb::RewardDecoding decoding : {sb::RewardDecoding::all_positions, sb::RewardDecoding::past_only}) {
    const std::string label = name(decoding);
    CAPTURE(label);
    CAPTURE(int(reduction));
    sb::Rng rng(21);
    const sb::Dims dims{.obs = 3, .act = 2};
    VAEd vae(dims, small_config(decoding, 7, reduction), rng);  // chunk 7: runs straddle chunks and sequences
    REQUIRE(vae.num_parameter_blocks() == 8);
    sb::fill_uniform(vae.encoder().parameters(2), rng, 0.2, 0.8);   // reward extractor: alive units
    sb::fill_uniform(vae.encoder().parameters(3), rng, -0.7, 0.7);  // GRU with nonzero biases
    const sb::SequenceBatch<double> batch = random_batch<double>(dims, 4, 2, rng);
    const sb::Rng noise = rng;
    auto loss = [&] {
      sb::Rng copy = noise;  // the same eps at every evaluation
      return vae.loss(batch, copy);
    };
    vae.zero_grad();
    sb::Rng copy = noise;
    const sb::ElboStats stats = vae.loss_and_gradients(batch, copy);
    CHECK(stats.finite);
    CHECK(stats.total == doctest::Approx(loss()).epsilon(1e-12));
    for (std::size_t i = 0; i < vae.num_parameter_blocks(); ++i) {
      CAPTURE(i);
      const Eigen::VectorXd analytic = vae.gradients(i);
      CHECK(analytic.norm() > 0);
      CHECK(sb::test::check_gradient(loss, vae.parameters(i), analytic).relative_error < 1e-6);
    }
  }
}

TEST_CASE("VAE: factorised reconstruction equals the naive all-pairs decoder (T = 5, 12; S = 3)") {
  for (sb::RewardReduction reduction : {sb::RewardReduction::mean, sb::RewardReduction::sum})
  for (sb::RewardDecoding decoding : {sb::RewardDecoding::all_positions, sb::RewardDecoding::past_only})
    for (Index T : {5, 12})
      for (Index chunk : {1, 13, 1024})
        for (Index embedding : {0, 4}) {
          const std::string label = name(decoding);
          CAPTURE(label);
          CAPTURE(T);
          CAPTURE(chunk);
          CAPTURE(embedding);
          sb::Rng rng(30 + T);
          const sb::Dims dims{.obs = 3, .act = 2};
          CAPTURE(int(reduction));
          VAEd::Config config = small_config(decoding, chunk, reduction);
          config.decoder.state_embedding = embedding;
          config.decoder.hidden = {6, 5, 3};
          VAEd vae(dims, config, rng);
          const sb::SequenceBatch<double> batch = random_batch<double>(dims, T, 3, rng);
          sb::Rng r1 = rng, r2 = rng, r3 = rng;
          const double naive = vae.naive_loss(batch, r1);
          const double factorised = vae.loss(batch, r2);
          const double with_gradients = vae.loss_and_gradients(batch, r3).total;
          CHECK(std::abs(factorised - naive) <= 1e-10 * std::abs(naive));
          CHECK(std::abs(with_gradients - naive) <= 1e-10 * std::abs(naive));
          CHECK((r1 == r2));  // the same Rng consumption
          CHECK((r2 == r3));
        }
}

TEST_CASE("VAE: KL chain to the previous posterior (docs/algorithm.md §9 item 2)") {
  // K = 1, one sequence: q_0 = N(0.5, e^0), q_1 = N(1.0, e^-1).
  Matrix<double> mean(1, 2), logvar(1, 2);
  mean << 0.5, 1.0;
  logvar << 0.0, -1.0;
  sb::detail::PosteriorKLChain<double> chain;
  const double total = chain.forward(mean, logvar, 1);
  CHECK(chain.per_step()(0, 0) == doctest::Approx(0.125).epsilon(1e-12));
  CHECK(chain.per_step()(0, 1) == doctest::Approx(0.308940).epsilon(1e-6));
  CHECK(total == doctest::Approx(0.433940).epsilon(1e-6));

  // Gradients flow into both q_t and q_{t-1} (several sequences, K = 3).
  sb::Rng rng(7);
  Matrix<double> m(3, 4 * 2), lv(3, 4 * 2);
  sb::fill_uniform(m, rng, -1, 1);
  sb::fill_uniform(lv, rng, -1, 1);
  Matrix<double> dm, dlv;
  chain.forward(m, lv, 2);
  chain.backward(m, lv, 0.3, dm, dlv);
  auto loss = [&] { return 0.3 * chain.forward(m, lv, 2); };
  CHECK(sb::test::check_gradient(loss, sb::test::flat(m), Eigen::Map<const Eigen::VectorXd>(dm.data(), dm.size()))
            .relative_error < 1e-6);
  CHECK(sb::test::check_gradient(loss, sb::test::flat(lv), Eigen::Map<const Eigen::VectorXd>(dlv.data(), dlv.size()))
            .relative_error < 1e-6);
}

TEST_CASE("VAE: reconstruction aggregation hand values (docs/algorithm.md §9 item 10) and the B1 slicing property") {
  const sb::Dims dims{.obs = 2, .act = 1};
  for (sb::RewardDecoding decoding : {sb::RewardDecoding::all_positions, sb::RewardDecoding::past_only}) {
    const std::string label = name(decoding);
    CAPTURE(label);
    sb::Rng rng(8);
    VAEd vae(dims, {.encoder = {.hidden_dim = 4, .latent_dim = 2}, .kl_weight = 0.0, .decoding = decoding}, rng);
    const std::size_t n = vae.encoder().num_parameter_blocks();
    for (std::size_t i = n; i < vae.num_parameter_blocks(); ++i) vae.parameters(i).setZero();  // r_hat = 0
    sb::SequenceBatch<double> batch = random_batch<double>(dims, 2, 1, rng);
    const bool past = decoding == sb::RewardDecoding::past_only;
    batch.rewards << 1.0, 0.0;
    // all: l_t = (1 + 0) / 2 for t = 0, 1, 2 -> 1.5.  past: t = 1: 1/1, t = 2: (1 + 0) / 2 -> 1.5.
    sb::Rng r1 = rng, r2 = rng;
    CHECK(vae.loss_and_gradients(batch, r1).reconstruction == doctest::Approx(1.5).epsilon(1e-12));
    CHECK(vae.naive_loss(batch, r2) == doctest::Approx(1.5).epsilon(1e-12));
    batch.rewards << 0.0, 1.0;
    // all: again 1.5.  past: t = 1: 0, t = 2: (0 + 1) / 2 -> 0.5.
    CHECK(vae.loss(batch, rng) == doctest::Approx(past ? 0.5 : 1.5).epsilon(1e-12));
    // VariBAD's sum over decode positions (docs/baselines.md): rewards (1, 0), 3 beliefs.
    // all: l_t = 1 + 0 for t = 0, 1, 2 -> 3.0 (T = 2 times the mean's).  past: t = 1: 1, t = 2: 1 -> 2.0.
    VAEd summed(dims, {.encoder = {.hidden_dim = 4, .latent_dim = 2}, .decoder = {.reduction = sb::RewardReduction::sum},
                       .kl_weight = 0.0, .decoding = decoding}, rng);
    for (std::size_t i = n; i < summed.num_parameter_blocks(); ++i) summed.parameters(i).setZero();
    batch.rewards << 1.0, 0.0;
    sb::Rng r3 = rng, r4 = rng;
    CHECK(summed.loss_and_gradients(batch, r3).reconstruction == doctest::Approx(past ? 2.0 : 3.0).epsilon(1e-12));
    CHECK(summed.naive_loss(batch, r4) == doctest::Approx(past ? 2.0 : 3.0).epsilon(1e-12));
  }
  sb::Vector<double> per_latent = sb::Vector<double>::Constant(3, 0.5);
  CHECK(sb::detail::triangular_slice_sum(per_latent) == doctest::Approx(1.5));  // slices [0,1), [1,3)
  sb::Rng rng(9);
  for (Index T : {1, 2, 5, 100, 120, 150, 200, 400}) {
    CAPTURE(T);
    per_latent.resize(T + 1);
    sb::fill_uniform(per_latent, rng, 0.0, 2.0);
    CHECK(sb::detail::triangular_slice_sum(per_latent) == doctest::Approx(per_latent.sum()).epsilon(1e-12));
  }
}

TEST_CASE("VAE: loss_and_gradients allocates nothing after warm-up at point sizes (T = 120, S = 4, float)") {
  sb::Rng rng(10);
  const sb::Dims dims{.obs = 3, .act = 2};
  sb::VAE<sb::GRU> vae(dims, {.encoder = {.action_embedding = 0, .reward_embedding = 8}}, rng);
  const sb::SequenceBatch<float> batch = random_batch<float>(dims, 120, 4, rng);
  vae.zero_grad();
  const sb::ElboStats warm = vae.loss_and_gradients(batch, rng);
  CHECK(warm.finite);
  vae.loss(batch, rng);
  sb::test::AllocationScope scope;
  for (int i = 0; i < 2; ++i) {
    vae.zero_grad();
    CHECK(vae.loss_and_gradients(batch, rng).finite);
    vae.loss(batch, rng);
  }
  CHECK(scope.count() == 0);
}

TEST_CASE("VAE: float agrees with double; stats are consistent; a copy is deep; serialization round-trips") {
  sb::Rng rng(12);
  const sb::Dims dims{.obs = 3, .act = 2};
  VAEd vae(dims, {.encoder = {.hidden_dim = 16, .latent_dim = 4}}, rng);
  sb::VAE<sb::GRU> vae_f(dims, {.encoder = {.hidden_dim = 16, .latent_dim = 4}}, rng);
  for (std::size_t i = 0; i < vae.num_parameter_blocks(); ++i) vae_f.parameters(i) = vae.parameters(i).cast<float>();
  const sb::SequenceBatch<double> batch = random_batch<double>(dims, 10, 3, rng);
  sb::SequenceBatch<float> batch_f;
  batch_f.resize(dims, 10, 3);
  batch_f.actions = batch.actions.cast<float>();
  batch_f.next_obs = batch.next_obs.cast<float>();
  batch_f.rewards = batch.rewards.cast<float>();
  sb::Rng r1 = rng, r2 = rng;
  const sb::ElboStats d = vae.loss_and_gradients(batch, r1), f = vae_f.loss_and_gradients(batch_f, r2);
  CHECK(d.total == doctest::Approx(d.reconstruction + 0.1 * d.kl).epsilon(1e-12));
  CHECK(f.total == doctest::Approx(d.total).epsilon(1e-4));
  CHECK(f.kl == doctest::Approx(d.kl).epsilon(1e-4));
  for (std::size_t i = 0; i < vae.num_parameter_blocks(); ++i) {
    CAPTURE(i);
    CHECK((vae_f.gradients(i).cast<double>() - vae.gradients(i)).norm() <= 1e-3 * vae.gradients(i).norm());
  }

  VAEd copy = vae;
  copy.parameters(0).setZero();
  CHECK(copy.parameters(0) != vae.parameters(0));
  std::stringstream stream;
  sb::OutputArchive out(stream);
  vae.serialize(out);
  sb::InputArchive in(stream);
  copy.serialize(in);
  for (std::size_t i = 0; i < vae.num_parameter_blocks(); ++i) CHECK(copy.parameters(i) == vae.parameters(i));
}

TEST_CASE("VAE: invalid configs throw ConfigError naming class, field and value") {
  const sb::Dims dims{.obs = 3, .act = 2};
  sb::Rng rng(13);
  using V = sb::VAE<sb::GRU>;
  CHECK(config_error_message([&] { V(dims, {.kl_weight = -1.0}, rng); }) ==
        "VAE::Config: kl_weight must be finite and >= 0, got -1");
  CHECK(config_error_message([&] { V(dims, {.kl_weight = std::nan("")}, rng); }).find("VAE::Config: kl_weight") == 0);
  CHECK(config_error_message([&] { V(dims, {.decoding = static_cast<sb::RewardDecoding>(5)}, rng); }) ==
        "VAE::Config: decoding must be all_positions or past_only, got 5");
  CHECK(config_error_message([&] { V(dims, {.encoder = {.latent_dim = 0}}, rng); }) ==
        "ContextEncoder::Config: latent_dim must be > 0, got 0");
  CHECK(config_error_message([&] { V(dims, {.decoder = {.hidden = {}}}, rng); }) ==
        "BasicRewardDecoder::Config: hidden must have at least one layer (size), got 0");
  CHECK(config_error_message([&] { V(dims, {.decoder = {.hidden = {64, 0}}}, rng); }) ==
        "BasicRewardDecoder::Config: hidden widths must be > 0, got 0");
  CHECK(config_error_message([&] { V(dims, {.decoder = {.state_embedding = -1}}, rng); }) ==
        "BasicRewardDecoder::Config: state_embedding must be >= 0, got -1");
  CHECK(config_error_message([&] { V(dims, {.decoder = {.pair_chunk = 0}}, rng); }) ==
        "BasicRewardDecoder::Config: pair_chunk must be > 0, got 0");
  CHECK(config_error_message([&] { sb::RewardDecoder(3, 0, {}, rng); }) == "BasicRewardDecoder: obs_dim must be > 0, got 0");
}
