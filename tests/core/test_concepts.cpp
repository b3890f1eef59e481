// SPDX-License-Identifier: MIT
// core/concepts.hpp: library types model their concepts (positive and negative cases).
#include <doctest/doctest.h>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/env/point_robot.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/linear.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>
#include <simbelief/rl/twin_critic.hpp>
#include <simbelief/version.hpp>

#include <string>

namespace sb = simbelief;

namespace core_test {
struct NotAModule {
  using Scalar = float;
  struct Config {};
};
struct MissingBackward {
  using Scalar = float;
  struct Config {};
  MissingBackward(sb::Index, sb::Index, Config, sb::Rng&) {}
  const sb::Matrix<float>& forward(sb::ConstMatrixRef<float>);
  void zero_grad();
  sb::Index input_dim() const;
  sb::Index output_dim() const;
  sb::Vector<float>& parameters();
  sb::Vector<float>& gradients();
};
// The smallest user module (docs/concepts.md shows the same skeleton).
struct MinimalModule {
  using Scalar = double;
  struct Config {};
  MinimalModule(sb::Index, sb::Index, Config, sb::Rng&) {}
  const sb::Matrix<double>& forward(sb::ConstMatrixRef<double>, const sb::Compute& = {}) { return y; }
  const sb::Matrix<double>& backward(sb::ConstMatrixRef<double>, const sb::Compute& = {}) { return y; }
  void zero_grad() {}
  sb::Index input_dim() const { return 1; }
  sb::Index output_dim() const { return 1; }
  sb::Vector<double>& parameters() { return p; }
  sb::Vector<double>& gradients() { return p; }
  sb::Matrix<double> y;
  sb::Vector<double> p;
};
// The same without the Compute argument: the trainer could not hand it its lane and precision.
struct NoComputeArgument {
  using Scalar = double;
  struct Config {};
  NoComputeArgument(sb::Index, sb::Index, Config, sb::Rng&) {}
  const sb::Matrix<double>& forward(sb::ConstMatrixRef<double>);
  const sb::Matrix<double>& backward(sb::ConstMatrixRef<double>);
  void zero_grad();
  sb::Index input_dim() const;
  sb::Index output_dim() const;
  sb::Vector<double>& parameters();
  sb::Vector<double>& gradients();
};

}  // namespace core_test

using namespace core_test;

TEST_CASE("concepts: library types model their concepts, others do not") {
  static_assert(sb::Module<sb::MLP> && sb::Module<sb::MLPd> && sb::Module<sb::Linear>);
  static_assert(sb::Module<MinimalModule>);
  static_assert(!sb::Module<NotAModule>);
  static_assert(!sb::Module<MissingBackward>);
  static_assert(!sb::Module<NoComputeArgument>);
  static_assert(!sb::Module<int>);
  static_assert(!sb::RecurrentModule<sb::MLP>);
  static_assert(sb::RecurrentModule<sb::GRU> && sb::RecurrentModule<sb::GRUd>);
  static_assert(!sb::Module<sb::GRU>);
  static_assert(sb::StochasticPolicy<sb::TanhGaussianPolicy<sb::MLP>>);
  static_assert(!sb::StochasticPolicy<sb::MLP>);
  static_assert(sb::TwinQFunction<sb::TwinCritic<sb::MLP>>);
  static_assert(!sb::TwinQFunction<sb::TanhGaussianPolicy<sb::MLP>>);
  static_assert(sb::Environment<sb::PointRobot>);
  static_assert(sb::Environment<sb::BamdpWrapper<sb::PointRobot>>);
  static_assert(!sb::Environment<sb::MLP>);
  static_assert(sb::TaskDistribution<sb::PointRobotTasks>);
  static_assert(!sb::TaskDistribution<sb::PointRobot>);
  static_assert(sb::Checkpointable<sb::MLP, sb::OutputArchive>);
  CHECK(std::string(sb::version()) == "0.1.0");
}
