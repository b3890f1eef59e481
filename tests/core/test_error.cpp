// SPDX-License-Identifier: MIT
// core/error.hpp: the Config validation of every component (each ConfigError names class, field and value).
#include <doctest/doctest.h>
#include <simbelief/core/error.hpp>
#include <simbelief/nn/linear.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/optim/adam.hpp>
#include <simbelief/rl/replay_buffer.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>
#include <simbelief/rl/twin_critic.hpp>

#include <functional>
#include <string>

namespace sb = simbelief;

namespace core_test {
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const sb::ConfigError& e) {
    return e.what();
  }
  return "<no ConfigError>";
}
}  // namespace core_test

using namespace core_test;

TEST_CASE("config: invalid fields throw ConfigError naming class, field and value") {
  sb::Rng rng(1);
  using Agent = sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>;
  const sb::Dims dims{.obs = 3, .act = 2};
  struct Case {
    std::string expected;
    std::function<void()> make;
  };
  const Case cases[] = {
      {"SAC::Config: tau must be in (0, 1], got 1.5", [&] { Agent(dims, {.tau = 1.5}, rng); }},
      {"SAC::Config: gamma must be in [0, 1], got -0.1", [&] { Agent(dims, {.gamma = -0.1}, rng); }},
      {"SAC::Config: alpha must be finite and > 0, got 0", [&] { Agent(dims, {.alpha = 0}, rng); }},
      {"SAC::Config: grad_clip_value must be finite and >= 0 (0 = off), got -1",
       [&] { Agent(dims, {.grad_clip_value = -1}, rng); }},
      {"SAC: dims.act must be > 0, got 0", [&] { Agent({.obs = 3, .act = 0}, {}, rng); }},
      {"Adam::Config: lr must be finite and > 0, got -0.001", [&] { sb::Adam(3, {.lr = -1e-3}); }},
      {"Adam::Config: beta1 must be in [0, 1), got 1", [&] { sb::Adam(3, {.beta1 = 1.0}); }},
      {"Adam::Config: eps must be finite and > 0, got 0", [&] { sb::Adam(3, {.eps = 0}); }},
      {"Adam::Config: weight_decay must be finite and >= 0, got -1", [&] { sb::Adam(3, {.weight_decay = -1}); }},
      {"BasicMLP::Config: hidden widths must be > 0, got 0", [&] { sb::MLP(3, 1, {.hidden = {16, 0}}, rng); }},
      {"BasicMLP: in must be > 0, got 0", [&] { sb::MLP(0, 1, {}, rng); }},
      {"BasicMLP::Config: last_layer_init must be finite and >= 0, got -0.5",
       [&] { sb::MLP(2, 1, {.last_layer_init = -0.5}, rng); }},
      {"BasicLinear: out must be > 0, got -2", [&] { sb::Linear(2, -2, {}, rng); }},
      {"ReplayBuffer: capacity must be > 0, got 0", [&] { sb::ReplayBuffer(2, 2, 0); }},
      {"TanhGaussianPolicy: dims.obs must be > 0, got 0",
       [&] { sb::TanhGaussianPolicy<sb::MLP>({.obs = 0, .act = 2}, {}, rng); }},
  };
  for (const Case& c : cases) {
    CAPTURE(c.expected);
    CHECK(error_of(c.make) == c.expected);
  }
}
