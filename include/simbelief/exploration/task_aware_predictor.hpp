// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicTaskAwarePredictor<S>: MetaCURE's predictor that knows the training task (Zhang et
/// al., 2021, Sec. 4.3; docs/baselines.md, "MetaCURE"), the baseline of its intrinsic reward.
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/init.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/optim/adam.hpp>

#include <array>
#include <string>
#include <vector>

namespace simbelief {

/// How the task enters a task-aware predictor.
enum class TaskPredictorForm {
  per_task,  ///< one net per train task on [o, a], each with its own Adam (MetaCURE's ExpSACFinSubtract3)
  one_hot,   ///< one net on [one-hot(task), o, a] (ExpSACFinSubtract4)
};
constexpr std::array<EnumName<TaskPredictorForm>, 2> enum_names(TaskPredictorForm) {
  return {{
      EnumName<TaskPredictorForm>{TaskPredictorForm::per_task, "per_task"},
      EnumName<TaskPredictorForm>{TaskPredictorForm::one_hot, "one_hot"},
  }};
}

/// y = f_task(x): a regression on rows x (in x n) to targets (out x n) given the train task of each
/// group of rows, fitted by one Adam step per call on scale * mean((y - target)^2) over all entries
/// (torch MSELoss), per group (per_task) or over the whole batch (one_hot).
/// A batch is `groups` equal blocks of columns, block g from train task tasks[g] (a task may repeat;
/// with per_task each occurrence takes its own step, as the original's loop over the meta-batch).
/// @tparam S float or double
template <class S>
class BasicTaskAwarePredictor {
 public:
  using Scalar = S;
  struct Config {
    typename BasicMLP<S>::Config net{.hidden = {300, 300, 300}, .init = InitScheme::rlkit};
    TaskPredictorForm form = TaskPredictorForm::per_task;
    AdamConfig optimizer{.lr = 3e-4};
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("net", c.net);
      v("form", c.form);
      v("optimizer", c.optimizer);
    }
  };

  BasicTaskAwarePredictor(Index num_tasks, Index input_dim, Index output_dim, Config config, Rng& rng)
      : config_(std::move(config)), num_tasks_(num_tasks), input_dim_(input_dim) {
    detail::require(num_tasks >= 1, "TaskAwarePredictor", "num_tasks", "must be >= 1", num_tasks);
    detail::require(input_dim >= 1, "TaskAwarePredictor", "input_dim", "must be >= 1", input_dim);
    const Index nets = config_.form == TaskPredictorForm::per_task ? num_tasks : 1;
    const Index in = input_dim + (config_.form == TaskPredictorForm::one_hot ? num_tasks : 0);
    for (Index t = 0; t < nets; ++t) {
      nets_.emplace_back(in, output_dim, config_.net, rng);
      optimizers_.emplace_back(nets_.back().parameters().size(), config_.optimizer);
    }
  }

  /// One fit step on `x` (in x groups*n) and `target` (out x groups*n); returns the mean of the
  /// groups' scaled losses before the step.
  double fit(const std::vector<Index>& tasks, ConstMatrixRef<S> x, ConstMatrixRef<S> target, double scale,
             const Compute& compute = Compute{}) {
    check(tasks, x);
    const Index G = Index(tasks.size()), n = x.cols() / G;
    if (config_.form == TaskPredictorForm::one_hot) {
      one_hot_input(tasks, x);
      return step(0, input_, target, scale, compute);
    }
    double loss = 0;
    for (Index g = 0; g < G; ++g)
      loss += step(tasks[std::size_t(g)], x.middleCols(g * n, n), target.middleCols(g * n, n), scale, compute);
    return loss / double(G);
  }

  /// The predictions for `x` (in x groups*n) under each group's task (out x groups*n).
  const Matrix<S>& predict(const std::vector<Index>& tasks, ConstMatrixRef<S> x, const Compute& compute = Compute{}) {
    check(tasks, x);
    const Index G = Index(tasks.size()), n = x.cols() / G;
    if (config_.form == TaskPredictorForm::one_hot) {
      one_hot_input(tasks, x);
      prediction_ = nets_[0].predict(input_, compute);
      return prediction_;
    }
    prediction_.resize(nets_[0].output_dim(), x.cols());
    for (Index g = 0; g < G; ++g)
      prediction_.middleCols(g * n, n) = nets_[std::size_t(tasks[std::size_t(g)])].predict(x.middleCols(g * n, n), compute);
    return prediction_;
  }

  Index num_nets() const noexcept { return Index(nets_.size()); }
  BasicMLP<S>& net(Index i) { return nets_[std::size_t(i)]; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    for (std::size_t i = 0; i < nets_.size(); ++i) {
      const std::string p = "net" + std::to_string(i);
      ar(p.c_str(), nets_[i].parameters());
      ar((p + "_optimizer").c_str(), optimizers_[i]);
    }
  }

 private:
  void check([[maybe_unused]] const std::vector<Index>& tasks, [[maybe_unused]] ConstMatrixRef<S> x) const {
    SIMBELIEF_ASSERT(!tasks.empty() && x.rows() == input_dim_ && x.cols() % Index(tasks.size()) == 0,
                     "TaskAwarePredictor: in x (groups * n) rows, one task per group");
    for ([[maybe_unused]] Index t : tasks) SIMBELIEF_ASSERT(t >= 0 && t < num_tasks_, "TaskAwarePredictor: task id");
  }
  void one_hot_input(const std::vector<Index>& tasks, ConstMatrixRef<S> x) {
    const Index G = Index(tasks.size()), n = x.cols() / G;
    input_.setZero(num_tasks_ + input_dim_, x.cols());
    for (Index g = 0; g < G; ++g) input_.block(tasks[std::size_t(g)], g * n, 1, n).setOnes();
    input_.bottomRows(input_dim_) = x;
  }
  double step(Index net, ConstMatrixRef<S> x, ConstMatrixRef<S> target, double scale, const Compute& compute) {
    BasicMLP<S>& f = nets_[std::size_t(net)];
    const Matrix<S>& y = f.forward(x, compute);
    d_y_ = y - target;
    const double loss = scale * double(d_y_.squaredNorm()) / double(d_y_.size());
    d_y_ *= S(2.0 * scale / double(d_y_.size()));
    f.zero_grad();
    f.backward_parameters(d_y_, compute);
    optimizers_[std::size_t(net)].step(f.parameters(), f.gradients());
    return loss;
  }

  Config config_;
  Index num_tasks_, input_dim_;
  std::vector<BasicMLP<S>> nets_;
  std::vector<BasicAdam<S>> optimizers_;
  Matrix<S> input_, prediction_, d_y_;
};

using TaskAwarePredictor = BasicTaskAwarePredictor<float>;

}  // namespace simbelief
