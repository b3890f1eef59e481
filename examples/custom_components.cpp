// SPDX-License-Identifier: MIT
// Composing the library with your own pieces: a network Module, an environment and a task family,
// all written here, trained by the library's MetaTrainer (BisimBeliefLearner + SAC).
//
// - TanhSkip: y = W2 tanh(W1 x + b1) + b2 + P x, a one-hidden-layer network with a linear skip
//   path, used as the latent transition and reward trunks, as the policy and as both critics.
// - LineReach: a point on a line that must find a hidden goal; reward 1 within `radius` of it.
// - LineReachTasks: goals drawn once from [goal_low, goal_high], split into train and eval tasks.
//
// Usage: custom_components [--iterations N] [--seed S] [--check]
// With --check (the ctest `custom_components`) it first evaluates the untrained policy, trains, and
// exits 1 unless the trained policy's eval success is above the untrained one's.
#include "common/cli.hpp"

#include <simbelief/simbelief.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace sb = simbelief;

// ---- a Module of our own -----------------------------------------------------------------------
struct TanhSkip {
  using Scalar = float;
  struct Config {
    sb::Index width = 32;  ///< hidden width
  };

  TanhSkip(sb::Index in, sb::Index out, Config config, sb::Rng& rng) : in_(in), out_(out), width_(config.width) {
    if (in <= 0 || out <= 0 || config.width <= 0) throw sb::ConfigError("TanhSkip: dimensions and width must be > 0");
    params_.resize(size());
    grads_ = sb::Vector<float>::Zero(size());
    // Uniform(+-1/sqrt(fan_in)) weights, zero biases; the skip path starts small.
    auto fill = [&](float* p, sb::Index n, double bound) {
      for (sb::Index i = 0; i < n; ++i) p[i] = float(sb::uniform(rng, -bound, bound));
    };
    fill(w1(params_.data()), width_ * in_, 1.0 / std::sqrt(double(in_)));
    fill(b1(params_.data()), width_, 0.0);
    fill(w2(params_.data()), out_ * width_, 1.0 / std::sqrt(double(width_)));
    fill(b2(params_.data()), out_, 0.0);
    fill(skip(params_.data()), out_ * in_, 0.1 / std::sqrt(double(in_)));
  }

  // Products here are plain Eigen on this thread, so the caller's Compute (lane, precision) is unused.
  const sb::Matrix<float>& forward(sb::ConstMatrixRef<float> x, const sb::Compute& = {}) {
    x_ = x;
    h_.noalias() = map(w1(params_.data()), width_, in_) * x;
    h_.colwise() += map(b1(params_.data()), width_, 1).col(0);
    h_ = h_.array().tanh().matrix();
    y_.noalias() = map(w2(params_.data()), out_, width_) * h_;
    y_.noalias() += map(skip(params_.data()), out_, in_) * x;
    y_.colwise() += map(b2(params_.data()), out_, 1).col(0);
    return y_;
  }

  // dL/dy -> dL/dx; accumulates dL/dtheta.
  const sb::Matrix<float>& backward(sb::ConstMatrixRef<float> dy, const sb::Compute& = {}) {
    float* g = grads_.data();
    map(w2(g), out_, width_).noalias() += dy * h_.transpose();
    map(b2(g), out_, 1).col(0) += dy.rowwise().sum();
    map(skip(g), out_, in_).noalias() += dy * x_.transpose();
    d_pre_.noalias() = map(w2(params_.data()), out_, width_).transpose() * dy;
    d_pre_.array() *= 1.0f - h_.array().square();
    map(w1(g), width_, in_).noalias() += d_pre_ * x_.transpose();
    map(b1(g), width_, 1).col(0) += d_pre_.rowwise().sum();
    dx_.noalias() = map(w1(params_.data()), width_, in_).transpose() * d_pre_;
    dx_.noalias() += map(skip(params_.data()), out_, in_).transpose() * dy;
    return dx_;
  }

  void zero_grad() { grads_.setZero(); }
  sb::Index input_dim() const { return in_; }
  sb::Index output_dim() const { return out_; }
  sb::Vector<float>& parameters() { return params_; }
  sb::Vector<float>& gradients() { return grads_; }

 private:
  using Map = Eigen::Map<sb::Matrix<float>>;
  static Map map(float* p, sb::Index rows, sb::Index cols) { return Map(p, rows, cols); }
  // The flat parameter vector: [W1 | b1 | W2 | b2 | P], each column-major.
  float* w1(float* p) const { return p; }
  float* b1(float* p) const { return w1(p) + width_ * in_; }
  float* w2(float* p) const { return b1(p) + width_; }
  float* b2(float* p) const { return w2(p) + out_ * width_; }
  float* skip(float* p) const { return b2(p) + out_; }
  sb::Index size() const { return width_ * in_ + width_ + out_ * width_ + out_ + out_ * in_; }

  sb::Index in_, out_, width_;
  sb::Vector<float> params_, grads_;
  sb::Matrix<float> x_, h_, y_, d_pre_, dx_;
};
static_assert(sb::Module<TanhSkip>);

// ---- an environment and a task family of our own -----------------------------------------------
struct LineReachConfig {
  sb::Index episode_length = 20;
  double step_scale = 0.1;  ///< position change per unit action
  double radius = 0.2;      ///< success (and reward 1) within this distance of the goal
};

class LineReach {
 public:
  using Task = double;  ///< the goal position
  explicit LineReach(LineReachConfig config = {}) : config_(config) {}

  sb::Index observation_dim() const { return 1; }
  sb::Index action_dim() const { return 1; }
  sb::Index episode_length() const { return config_.episode_length; }
  const Eigen::VectorXd& action_low() const { return low_; }
  const Eigen::VectorXd& action_high() const { return high_; }
  const Eigen::VectorXd& reset(sb::Rng&) {
    goal_ = pending_goal_;
    position_.setZero();
    steps_ = 0;
    return position_;
  }
  sb::StepResult step(const Eigen::VectorXd& action) {
    position_[0] = std::clamp(position_[0] + config_.step_scale * std::clamp(action[0], -1.0, 1.0), -1.5, 1.5);
    ++steps_;
    sb::StepResult r;
    r.success = std::abs(position_[0] - goal_) <= config_.radius;
    r.reward = r.success ? 1.0 : 0.0;
    r.done = steps_ >= config_.episode_length;
    return r;
  }
  const Eigen::VectorXd& observation() const { return position_; }
  void set_task(const Task& goal) { pending_goal_ = goal; }

 private:
  LineReachConfig config_;
  Eigen::VectorXd low_ = Eigen::VectorXd::Constant(1, -1.0), high_ = Eigen::VectorXd::Constant(1, 1.0);
  Eigen::VectorXd position_ = Eigen::VectorXd::Zero(1);
  double goal_ = 0, pending_goal_ = 0;
  sb::Index steps_ = 0;
};
static_assert(sb::Environment<LineReach>);

class LineReachTasks {
 public:
  using Environment = LineReach;
  using Task = LineReach::Task;
  LineReachTasks(sb::Index train, sb::Index eval, double goal_low, double goal_high, sb::Rng& rng) {
    for (sb::Index i = 0; i < train + eval; ++i) {
      goals_.push_back(sb::uniform(rng, goal_low, goal_high));
      (i < train ? train_ : eval_).push_back(i);
    }
  }
  sb::Index num_tasks() const { return sb::Index(goals_.size()); }
  const Task& task(sb::Index i) const { return goals_.at(std::size_t(i)); }
  const std::vector<sb::Index>& train_tasks() const { return train_; }
  const std::vector<sb::Index>& eval_tasks() const { return eval_; }
  LineReach make_environment() const { return LineReach{}; }

 private:
  std::vector<double> goals_;
  std::vector<sb::Index> train_, eval_;
};
static_assert(sb::TaskDistribution<LineReachTasks>);

// ---- the composition ---------------------------------------------------------------------------
using Dynamics = sb::LatentDynamics<TanhSkip, TanhSkip, sb::MLP>;  // reward, transition, inverse
using Learner = sb::BisimBeliefLearner<sb::GRU, Dynamics>;
using Agent = sb::SAC<sb::TanhGaussianPolicy<TanhSkip>, sb::TwinCritic<TanhSkip>>;
using Trainer = sb::MetaTrainer<LineReachTasks, Learner, Agent>;

Trainer::Config small_config(sb::Index iterations) {
  Trainer::Config c;
  c.iterations = iterations;
  c.learner.vae.encoder = {.hidden_dim = 16, .latent_dim = 2, .action_embedding = 0, .state_embedding = 8,
                           .reward_embedding = 4};
  c.learner.vae.decoder = {.state_embedding = 8, .hidden = {16}};
  c.learner.dynamics.reward = {.width = 16};
  c.learner.dynamics.transition = {.width = 16};
  c.learner.dynamics.inverse = {.hidden = {16}};
  c.learner.dynamics.action_embedding = 0;
  c.learner.dynamics.latent_state_dim = 8;
  c.learner.dynamics.augmented_embedding = 16;
  c.learner.dynamics.transition_width = 16;  // the Transition trunk's output width
  c.learner.latent_belief_hidden = {16};
  c.learner.belief.offset_hidden = {8};
  c.agent.policy.net = {.width = 32};
  c.agent.critic.net = {.width = 32};
  c.agent.alpha = 0.01;  // a small fixed entropy weight, as the point-robot presets: the reward is at most 1 per step
  c.agent.gamma = 0.9;
  c.initial_rollouts = 2;
  c.tasks_per_iteration = 4;
  c.rollouts_per_task = 1;
  c.rl_updates_per_iteration = 40;
  c.vae_updates_per_iteration = 2;
  c.meta_batch = 4;
  c.batch_per_task = 64;
  c.vae_sequences_per_task = 1;
  return c;
}

int main(int argc, char** argv) {
  long long iterations = 100, seed = 1;
  bool check = false;
  CLI::App app("A MetaTrainer over a Module, environment and task family of the user's own.", "custom_components");
  example::prepare_app(app);
  example::integer_flag(app, "--iterations", "N", "training iterations (default 100)", [&](long v) { iterations = v; }, 0);
  example::integer_flag(app, "--seed", "S", "the seed (default 1)", [&](long v) { seed = v; }, 0);
  example::switch_flag(app, "--check", "exit 1 unless the trained eval success beats the untrained", check);
  example::parse_flags(app, argc, argv, "custom_components");
  try {
    sb::Rng rng(static_cast<std::uint64_t>(seed));
    LineReachTasks tasks(16, 8, 0.3, 0.7, rng);
    Trainer trainer(tasks, small_config(iterations), rng);
    const auto eval_tasks = trainer.task_list(trainer.tasks(), trainer.tasks().eval_tasks());
    sb::Rng eval_rng(static_cast<std::uint64_t>(seed) + 1000);
    const sb::EvaluationResult before = trainer.evaluate(eval_tasks, eval_rng);
    std::printf("untrained policy: eval success %.2f, meta-episode return %.2f\n", before.success, before.return_mean);
    while (!trainer.step(rng)) {
      if (trainer.iteration() % 10 == 0) {
        const auto& st = trainer.last_stats();
        std::printf("iteration %lld/%lld  env steps %lld  q_loss %.4f  L_dyn %.4f  ELBO %.4f\n",
                    static_cast<long long>(st.iteration), iterations,
                    static_cast<long long>(st.env_steps), st.sac_mean.q_loss, st.latent_mean.dynamics,
                    st.elbo_mean.total);
        std::fflush(stdout);
      }
    }
    const sb::EvaluationResult after = trainer.evaluate(eval_tasks, eval_rng);
    std::printf("trained policy:   eval success %.2f, meta-episode return %.2f\n", after.success, after.return_mean);
    if (check && !(after.success > before.success)) {
      std::fprintf(stderr, "custom_components: trained eval success %.2f is not above the untrained %.2f\n",
                   after.success, before.success);
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "custom_components: %s\n", e.what());
    return 1;
  }
}
