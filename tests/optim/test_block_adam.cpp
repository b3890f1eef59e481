// SPDX-License-Identifier: MIT
// optim/block_adam.hpp: BlockAdam is one Adam over the concatenation of a component's parameter
// blocks (bit for bit, Adam being elementwise), with global-norm clipping across the blocks,
// coupled weight decay, and per-block moments that survive serialisation.
#include <doctest/doctest.h>
#include <simbelief/core/random.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/optim/block_adam.hpp>

#include <cmath>
#include <cstring>
#include <initializer_list>
#include <sstream>
#include <string>
#include <vector>

namespace sb = simbelief;

namespace block_adam_test {
// The smallest ParameterBlocks component: a few vectors and their gradients.
template <class S>
struct Blocks {
  using Scalar = S;
  std::vector<sb::Vector<S>> params, grads;
  Blocks(std::initializer_list<sb::Index> sizes, sb::Rng& rng) {
    for (sb::Index n : sizes) {
      params.emplace_back(n);
      sb::fill_uniform(params.back(), rng, -1.0, 1.0);
      grads.push_back(sb::Vector<S>::Zero(n));
    }
  }
  std::size_t num_parameter_blocks() const { return params.size(); }
  sb::Vector<S>& parameters(std::size_t i) { return params[i]; }
  sb::Vector<S>& gradients(std::size_t i) { return grads[i]; }
  void zero_grad() {
    for (auto& g : grads) g.setZero();
  }
};
static_assert(sb::ParameterBlocks<Blocks<float>>);

// The listed blocks one after the other.
template <class S>
sb::Vector<S> concatenated(const std::vector<sb::Vector<S>>& blocks, const std::vector<std::size_t>& which) {
  sb::Index n = 0;
  for (std::size_t b : which) n += blocks[b].size();
  sb::Vector<S> out(n);
  sb::Index at = 0;
  for (std::size_t b : which) {
    out.segment(at, blocks[b].size()) = blocks[b];
    at += blocks[b].size();
  }
  return out;
}

bool same_bits(const sb::Vector<float>& a, const sb::Vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(float) * std::size_t(a.size())) == 0;
}
}  // namespace block_adam_test

using namespace block_adam_test;

TEST_CASE("BlockAdam: several blocks step with the bits of one BasicAdam over their concatenation (float)") {
  // Odd block sizes put elements at other packet positions than in the concatenation; weight decay
  // on, so the coupled term is per element as well.
  const sb::AdamConfig config{.lr = 3e-3, .beta1 = 0.8, .beta2 = 0.99, .eps = 1e-6, .weight_decay = 0.05};
  sb::Rng rng(4);
  Blocks<float> net({3, 17, 40, 1}, rng);
  const std::vector<std::size_t> all{0, 1, 2, 3};
  sb::BlockAdam<float> block_adam(net, config);
  CHECK(block_adam.num_blocks() == 4);
  sb::Adam flat_adam(61, config);
  sb::Vector<float> flat = concatenated(net.params, all);
  for (int step = 0; step < 6; ++step) {
    for (auto& g : net.grads) sb::fill_uniform(g, rng, -2.0, 2.0);
    const sb::Vector<float> flat_grads = concatenated(net.grads, all);
    block_adam.step(net);
    flat_adam.step(flat, flat_grads);
    CHECK(same_bits(concatenated(net.params, all), flat));
  }
  for (std::size_t b = 0; b < 4; ++b) CHECK(block_adam.block(b).steps() == 6);
  std::vector<sb::Vector<float>> first, second;
  for (std::size_t b = 0; b < 4; ++b) {
    first.push_back(block_adam.block(b).first_moment());
    second.push_back(block_adam.block(b).second_moment());
  }
  CHECK(same_bits(concatenated(first, all), flat_adam.first_moment()));
  CHECK(same_bits(concatenated(second, all), flat_adam.second_moment()));

  // Only the listed blocks: the others keep their values, the listed ones follow one Adam over them.
  Blocks<float> part({5, 9, 33}, rng);
  const std::vector<std::size_t> listed{2, 0};
  const sb::Vector<float> untouched = part.params[1];
  sb::BlockAdam<float> part_adam(part, listed, config);
  CHECK(part_adam.num_blocks() == 2);
  sb::Adam listed_adam(38, config);
  sb::Vector<float> listed_flat = concatenated(part.params, listed);
  for (int step = 0; step < 3; ++step) {
    for (auto& g : part.grads) sb::fill_uniform(g, rng, -1.0, 1.0);
    const sb::Vector<float> listed_grads = concatenated(part.grads, listed);
    part_adam.step(part);
    listed_adam.step(listed_flat, listed_grads);
    CHECK(same_bits(concatenated(part.params, listed), listed_flat));
  }
  CHECK(part.params[1] == untouched);
}

TEST_CASE("BlockAdam: global-norm clipping over all blocks, and two steps against hand values") {
  // Gradients (3) and (4): joint norm 5. Clipped to 2.5, each block is scaled by 2.5 / (5 + 1e-6).
  sb::Rng rng(1);
  Blocks<double> net({1, 1}, rng);
  net.params[0] << 0.5;
  net.params[1] << -0.25;
  sb::BlockAdam<double> adam(net, {.lr = 0.1});
  net.grads[0] << 3.0;
  net.grads[1] << 4.0;
  CHECK(adam.step(net, 2.5) == 5.0);  // the norm before clipping
  const double coefficient = 2.5 / (5.0 + 1e-6);
  CHECK(net.grads[0][0] == 3.0 * coefficient);  // clipped in place
  CHECK(net.grads[1][0] == 4.0 * coefficient);
  // Step 1: m_hat = g and v_hat = g^2, so each parameter moves by lr against the gradient sign.
  CHECK(net.params[0][0] == doctest::Approx(0.4).epsilon(1e-9));
  CHECK(net.params[1][0] == doctest::Approx(-0.35).epsilon(1e-9));
  // Step 2, unclipped (max_norm 0), gradient -1/2 of the clipped one: m = 0.9 * 0.1 g - 0.1 g / 2
  // = 0.04 g, v = (0.999 * 0.001 + 0.001 / 4) g^2, bias corrections 0.19 and 0.001999, so the
  // step is lr * (0.04 / 0.19) / sqrt(0.001249 / 0.001999) against the sign of g.
  net.grads[0] << -1.5 * coefficient;
  net.grads[1] << -2.0 * coefficient;
  CHECK(adam.step(net) == doctest::Approx(2.5 * coefficient));
  CHECK(net.grads[0][0] == -1.5 * coefficient);  // max_norm 0: no clipping
  const double second_step = 0.1 * (0.04 / 0.19) / std::sqrt(0.001249 / 0.001999);  // 0.0266336
  CHECK(second_step == doctest::Approx(0.0266336).epsilon(1e-5));
  CHECK(net.params[0][0] == doctest::Approx(0.4 - second_step).epsilon(1e-7));
  CHECK(net.params[1][0] == doctest::Approx(-0.35 - second_step).epsilon(1e-7));
  CHECK(adam.block(0).steps() == 2);

  // A limit above the norm leaves the gradients as they are.
  net.grads[0] << 0.3;
  net.grads[1] << 0.4;
  CHECK(adam.step(net, 10.0) == doctest::Approx(0.5));
  CHECK(net.grads[0][0] == 0.3);
  CHECK(net.grads[1][0] == 0.4);
}

TEST_CASE("BlockAdam: coupled weight decay pulls every block towards zero") {
  // Zero gradients: the decayed gradient is wd * theta, so step 1 moves each parameter by lr
  // towards zero (m_hat / sqrt(v_hat) = sign(theta)).
  sb::Rng rng(2);
  Blocks<double> net({2, 1}, rng);
  net.params[0] << 2.0, -3.0;
  net.params[1] << 0.5;
  sb::BlockAdam<double> adam(net, {.lr = 0.01, .weight_decay = 0.5});
  adam.step(net);
  CHECK(net.params[0][0] == doctest::Approx(1.99).epsilon(1e-9));
  CHECK(net.params[0][1] == doctest::Approx(-2.99).epsilon(1e-9));
  CHECK(net.params[1][0] == doctest::Approx(0.49).epsilon(1e-9));
  // Without decay the same zero gradients leave the parameters where they are.
  Blocks<double> still({2}, rng);
  const sb::Vector<double> before = still.params[0];
  sb::BlockAdam<double> plain(still, {.lr = 0.01});
  plain.step(still);
  CHECK(still.params[0] == before);
}

TEST_CASE("BlockAdam: per-block moments and step counts survive serialisation; other shapes are refused") {
  const sb::AdamConfig config{.lr = 1e-2};
  sb::Rng rng(6);
  Blocks<float> net({4, 16, 7}, rng);
  sb::BlockAdam<float> adam(net, config);
  for (int step = 0; step < 3; ++step) {
    for (auto& g : net.grads) sb::fill_uniform(g, rng, -1.0, 1.0);
    adam.step(net, 1.0);
  }
  std::stringstream ss;
  {
    sb::OutputArchive out(ss);
    out("adam", adam);
  }
  const std::string bytes = ss.str();
  auto restore = [&](auto& target) {
    std::stringstream in(bytes);
    sb::InputArchive ar(in);
    ar("adam", target);
  };
  Blocks<float> copy = net;
  sb::BlockAdam<float> restored(copy, config);
  restore(restored);
  for (std::size_t b = 0; b < 3; ++b) {
    CAPTURE(b);
    CHECK(restored.block(b).steps() == 3);
    CHECK(same_bits(restored.block(b).first_moment(), adam.block(b).first_moment()));
    CHECK(same_bits(restored.block(b).second_moment(), adam.block(b).second_moment()));
  }
  // Resumed steps (bias corrections from step 4 on) give the bits of the uninterrupted run.
  for (int step = 0; step < 2; ++step) {
    for (std::size_t b = 0; b < 3; ++b) {
      sb::fill_uniform(net.grads[b], rng, -1.0, 1.0);
      copy.grads[b] = net.grads[b];
    }
    adam.step(net, 1.0);
    restored.step(copy, 1.0);
  }
  for (std::size_t b = 0; b < 3; ++b) CHECK(same_bits(copy.params[b], net.params[b]));

  Blocks<float> fewer({4, 16}, rng);
  sb::BlockAdam<float> two_blocks(fewer, config);
  CHECK_THROWS_WITH_AS(restore(two_blocks), "BlockAdam: block count 3 does not match 2", sb::SerializationError);
  Blocks<float> resized({4, 17, 7}, rng);
  sb::BlockAdam<float> wrong_size(resized, config);
  CHECK_THROWS_WITH_AS(restore(wrong_size), doctest::Contains("entry 'm' has shape 16x1, expected 17x1"),
                       sb::SerializationError);
}
