// SPDX-License-Identifier: MIT
// optim/adam.hpp: Adam's update against the closed form of its first steps.
#include <doctest/doctest.h>
#include <simbelief/optim/adam.hpp>

#include <simbelief/core/random.hpp>

#include <cmath>
#include <vector>

namespace sb = simbelief;

TEST_CASE_TEMPLATE("Adam: first step moves every parameter by lr against the gradient sign", S, float, double) {
  sb::BasicAdam<S> adam(3, {.lr = 0.1});
  sb::Vector<S> p(3), g(3);
  p << S(1), S(-2), S(0.5);
  g << S(0.3), S(-4), S(0);
  adam.step(p, g);
  // t = 1: m_hat = g, v_hat = g^2, so the step is lr * g / (|g| + eps) = lr * sign(g).
  CHECK(double(p[0]) == doctest::Approx(0.9).epsilon(1e-5));
  CHECK(double(p[1]) == doctest::Approx(-1.9).epsilon(1e-5));
  CHECK(double(p[2]) == doctest::Approx(0.5));
  CHECK(adam.steps() == 1);
}

TEST_CASE("Adam: two steps against the hand-computed PyTorch recurrence, with coupled weight decay") {
  const double lr = 0.01, b1 = 0.9, b2 = 0.999, eps = 1e-8, wd = 0.1;
  sb::Adamd adam(1, {.lr = lr, .beta1 = b1, .beta2 = b2, .eps = eps, .weight_decay = wd});
  sb::Vector<double> p(1), g(1);
  p << 2.0;
  double theta = 2.0, m = 0, v = 0;
  const double grads[2] = {0.5, -1.5};
  for (int t = 1; t <= 2; ++t) {
    g << grads[t - 1];
    adam.step(p, g);
    const double gt = grads[t - 1] + wd * theta;
    m = b1 * m + (1 - b1) * gt;
    v = b2 * v + (1 - b2) * gt * gt;
    theta -= lr / (1 - std::pow(b1, t)) * m / (std::sqrt(v) / std::sqrt(1 - std::pow(b2, t)) + eps);
    CHECK(p[0] == doctest::Approx(theta).epsilon(1e-12));
  }
  CHECK(adam.first_moment()[0] == doctest::Approx(m));
  CHECK(adam.second_moment()[0] == doctest::Approx(v));
}

TEST_CASE("Adam: a learning-rate scale multiplies the step; invalid scales are rejected") {
  sb::Adamd adam(2, {.lr = 0.1});
  sb::Vector<double> p(2), g(2);
  p << 1.0, -1.0;
  g << 2.0, -0.5;
  CHECK(adam.lr_scale() == 1.0);
  adam.set_lr_scale(0.25);
  adam.step(p, g);
  // t = 1: the step is lr * scale * sign(g) (eps aside).
  CHECK(p[0] == doctest::Approx(1.0 - 0.025).epsilon(1e-9));
  CHECK(p[1] == doctest::Approx(-1.0 + 0.025).epsilon(1e-9));
  CHECK_THROWS_WITH_AS(adam.set_lr_scale(0.0), "Adam: lr_scale must be finite and > 0, got 0", sb::ConfigError);
  CHECK_THROWS_AS(adam.set_lr_scale(std::nan("")), sb::ConfigError);
  CHECK(adam.lr_scale() == 0.25);  // a rejected scale keeps the old one
}

TEST_CASE("Adam (float): every element has the bits of the scalar recurrence with a correctly rounded sqrt") {
  // 37 parameters: two 16-lane packets and a scalar tail. Before exact_sqrt.hpp, Eigen's fast
  // packet sqrt gave different bits in the packets than in the tail, and on AMD than on Intel.
  const sb::Index n = 37;
  const sb::AdamConfig config{.lr = 3e-3, .beta1 = 0.9, .beta2 = 0.999, .eps = 1e-8};
  sb::BasicAdam<float> adam(n, config);
  sb::Rng rng(3);
  sb::Vector<float> p(n), g(n);
  sb::fill_uniform(p, rng, -1.0, 1.0);
  std::vector<float> theta(p.data(), p.data() + n), m(n, 0.0f), v(n, 0.0f);
  for (int t = 1; t <= 4; ++t) {
    sb::fill_uniform(g, rng, -2.0, 2.0);
    adam.step(p, g);
    const float b1 = 0.9f, b2 = 0.999f;
    const float step_size = float(config.lr / (1.0 - std::pow(config.beta1, double(t))));
    const float inv_sqrt_bias2 = float(1.0 / std::sqrt(1.0 - std::pow(config.beta2, double(t))));
    sb::Index wrong = 0;
    for (sb::Index i = 0; i < n; ++i) {
      m[i] += (1.0f - b1) * (g[i] - m[i]);
      v[i] = b2 * v[i] + (1.0f - b2) * (g[i] * g[i]);
      const float denominator = std::sqrt(v[i]) * inv_sqrt_bias2 + float(config.eps);
      theta[i] -= step_size * m[i] / denominator;
      wrong += p[i] != theta[i];
    }
    CHECK_MESSAGE(wrong == 0, "step ", t);
  }
}

TEST_CASE("Adam: minimises a quadratic") {
  sb::Adamd adam(2, {.lr = 0.05});
  sb::Vector<double> p(2), g(2);
  p << 3.0, -2.0;
  for (int i = 0; i < 2000; ++i) {
    g << 2 * (p[0] - 1.0), 2 * (p[1] + 0.5);
    adam.step(p, g);
  }
  CHECK(p[0] == doctest::Approx(1.0).epsilon(1e-3));
  CHECK(p[1] == doctest::Approx(-0.5).epsilon(1e-3));
}
