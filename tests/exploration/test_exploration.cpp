// SPDX-License-Identifier: MIT
// exploration/running_mean_std.hpp, discounted_return.hpp, linear_anneal.hpp and
// random_network_distillation.hpp: HyperX's bonus parts; information_gain_reward.hpp and
// task_aware_predictor.hpp: MetaCURE's; against the hand values of docs/baselines.md ("HyperX",
// "MetaCURE") and central differences.
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/exploration/discounted_return.hpp>
#include <simbelief/exploration/information_gain_reward.hpp>
#include <simbelief/exploration/linear_anneal.hpp>
#include <simbelief/exploration/random_network_distillation.hpp>
#include <simbelief/exploration/running_mean_std.hpp>
#include <simbelief/exploration/task_aware_predictor.hpp>

#include "support/allocation_counter.hpp"
#include "env/config_error_check.hpp"
#include "support/gradcheck.hpp"

#include <cmath>
#include <sstream>
#include <string>

namespace sb = simbelief;

namespace {
using simbelief::test::config_error_message;
}  // namespace

TEST_CASE("RunningMeanStd: HyperX's batch update by the parallel-variance formula (hand values)") {
  sb::RunningMeanStd s;
  CHECK(s.mean() == 0.0);
  CHECK(s.variance() == 1.0);
  CHECK(s.count() == 1e-4);
  const double batch[] = {1.0, 3.0};  // mean 2, unbiased variance 2
  s.update(batch, 2);
  CHECK(s.mean() == doctest::Approx(1.9999000).epsilon(1e-7));
  CHECK(s.variance() == doctest::Approx(2.0001500).epsilon(1e-7));
  CHECK(s.count() == doctest::Approx(2.0001).epsilon(1e-12));
  CHECK(s.scale(1.0) == doctest::Approx(0.7070803).epsilon(1e-6));  // 1 / sqrt(2.00015 + 1e-8)
  // A second batch [2, 2] (mean 2, variance 0): mean (2.0001 * 1.9999 + 2 * 2) / 4.0001 = 1.99995,
  // variance (2.00015 * 2.0001 + 0 + delta^2 ...) / 4.0001 = 1.0001 (delta = 1e-4 adds 1e-12).
  const double twos[] = {2.0, 2.0};
  sb::RunningMeanStd a = s;
  a.update(twos, 2);
  CHECK(a.mean() == doctest::Approx(1.99995).epsilon(1e-9));
  CHECK(a.variance() == doctest::Approx(1.0001).epsilon(1e-7));
  CHECK(a.count() == doctest::Approx(4.0001).epsilon(1e-12));
  const double one[] = {7.0};
  a.update(one, 1);  // a single value: no batch variance of its own
  CHECK(a.finite());
  const double bad[] = {std::nan("")};
  a.update(bad, 1);
  CHECK_FALSE(a.finite());
  CHECK(config_error_message([&] { a.update(bad, 0); }) == "RunningMeanStd: n must be >= 1, got 0");
  // Round trip through an archive.
  std::stringstream buffer;
  sb::OutputArchive out(buffer);
  s.serialize(out);
  sb::RunningMeanStd back;
  sb::InputArchive in(buffer);
  back.serialize(in);
  CHECK(back.mean() == s.mean());
  CHECK(back.variance() == s.variance());
  CHECK(back.count() == s.count());
}

TEST_CASE("DiscountedReturnTracker and LinearAnneal: hand values") {
  sb::DiscountedReturnTracker r(0.99);
  CHECK(r.push(1, false) == 1.0);
  CHECK(r.push(1, true) == doctest::Approx(1.99).epsilon(1e-15));  // the episode ends here
  CHECK(r.push(1, false) == 1.0);                                   // and the next starts from 0
  sb::DiscountedReturnTracker s(0.99);
  s.push(1, false);
  s.push(1, false);
  CHECK(s.push(1, false) == doctest::Approx(2.9701).epsilon(1e-15));
  s.reset();
  CHECK(s.value() == 0.0);
  CHECK(config_error_message([] { sb::DiscountedReturnTracker(1.5); }) ==
        "DiscountedReturnTracker: gamma must be in [0, 1], got 1.5");
  const sb::LinearAnneal w(2e7);
  CHECK(w(5e6) == doctest::Approx(0.75).epsilon(1e-15));
  CHECK(w(0) == 1.0);
  CHECK(w(2e7) == 0.0);
  CHECK(w(3e7) == 0.0);  // clamped past the budget
  CHECK(config_error_message([] { sb::LinearAnneal(0); }) == "LinearAnneal: total must be > 0, got 0");
}

TEST_CASE("RandomNetworkDistillation: bonus hand value, the prior's scaled initialisation, no gradient into the prior") {
  using RND = sb::BasicRandomNetworkDistillation<double>;
  // Bonus: prior output (1, 2), predictor output (0, 0) -> (1 + 4) / 2 = 2.5.
  sb::Rng rng(3);
  RND rnd(2, 4, {.embedding = 3, .hidden = {}, .output_dim = 2}, rng);
  rnd.prior_state_embedding().parameters().setZero();
  rnd.prior_belief_embedding().parameters().setZero();
  rnd.prior_trunk().parameters().setZero();
  rnd.prior_trunk().bias_view(0) << 1.0, 2.0;
  rnd.predictor().parameters().setZero();
  const sb::Matrix<double> state = sb::Matrix<double>::Random(2, 3), belief = sb::Matrix<double>::Random(4, 3);
  const sb::Matrix<double> bonus = rnd.bonus(state, belief);
  REQUIRE(bonus.rows() == 1);
  REQUIRE(bonus.cols() == 3);
  for (int j = 0; j < 3; ++j) CHECK(bonus(0, j) == 2.5);

  // The prior: torch's default init times 10. A Linear(2 -> 64) has |w| <= 1/sqrt(2) unscaled,
  // 7.0711 scaled; the stored weights are exactly 10 times a plain layer drawn from the same stream.
  sb::Rng r1(5), r2(5);
  const sb::BasicLinear<double> plain(2, 64, {.activation = sb::Activation::relu}, r1);
  const RND scaled(2, 6, {}, r2);
  CHECK(scaled.prior_state_embedding().parameters() == plain.parameters() * 10.0);
  const double bound = 10.0 / std::sqrt(2.0);
  CHECK(bound == doctest::Approx(7.0711).epsilon(1e-5));
  CHECK(scaled.prior_state_embedding().parameters().cwiseAbs().maxCoeff() <= bound);
  CHECK(scaled.prior_state_embedding().parameters().cwiseAbs().maxCoeff() > 0.9 * bound);

  // The predictor's loss: central differences on every predictor parameter; the prior is untouched
  // by update(), and the bonus falls as the predictor learns the prior.
  sb::Rng r3(7);
  RND learner(3, 4, {.embedding = 5, .hidden = {6, 5}, .output_dim = 4, .optimizer = {.lr = 1e-2}}, r3);
  sb::Matrix<double> s(3, 8), b(4, 8);
  sb::fill_standard_normal(s, r3);
  sb::fill_standard_normal(b, r3);
  learner.loss_and_gradients(s, b);
  const Eigen::VectorXd analytic = learner.predictor().gradients();
  auto loss = [&] {
    const sb::Matrix<double>& target = learner.prior(s, b);
    sb::Matrix<double> x(7, 8);
    x.topRows(3) = s;
    x.bottomRows(4) = b;
    const sb::Matrix<double> diff = target - learner.predictor().predict(x);
    return diff.squaredNorm() / double(diff.size());
  };
  CHECK(analytic.norm() > 0);
  CHECK(sb::test::check_gradient(loss, learner.predictor().parameters(), analytic).relative_error < 1e-6);
  CHECK(learner.bonus(s, b).mean() == doctest::Approx(loss()).epsilon(1e-12));  // the mean bonus is the loss
  const sb::Vector<double> prior_before = learner.prior_trunk().parameters();
  const double first = learner.bonus(s, b).mean();
  for (int i = 0; i < 200; ++i) learner.update(s, b);
  CHECK(learner.prior_trunk().parameters() == prior_before);
  CHECK(learner.bonus(s, b).mean() < 0.5 * first);

  // Allocation-free after warm-up; invalid configs name the field.
  sb::test::AllocationScope allocations;
  for (int i = 0; i < 2; ++i) {
    learner.update(s, b);
    learner.bonus(s, b);
  }
  CHECK(allocations.count() == 0);
  sb::Rng r4(1);
  CHECK(config_error_message([&] { RND(2, 4, {.output_dim = 0}, r4); }) ==
        "RandomNetworkDistillation::Config: output_dim must be > 0, got 0");
  CHECK(config_error_message([&] { RND(2, 4, {.prior_weight_scale = -1}, r4); }) ==
        "RandomNetworkDistillation::Config: prior_weight_scale must be finite and > 0, got -1");
}

TEST_CASE("MetaCURE's information gain reward and exploration reward (hand values)") {
  Eigen::MatrixXd r(1, 1), belief(1, 1), task(1, 1), out;
  r << 1;
  belief << 0.4;
  task << 0.9;
  sb::information_gain_reward<double>(belief, task, r, out);
  CHECK(out(0, 0) == doctest::Approx(0.35).epsilon(1e-12));  // 0.36 - 0.01
  const double exploration_reward = 1 + 0.2 * out(0, 0);    // r + w_int r_int
  CHECK(exploration_reward == doctest::Approx(1.07).epsilon(1e-12));
  CHECK(100 * exploration_reward == doctest::Approx(107).epsilon(1e-12));  // times c, before bootstrapping
  // The transition part: mean over d_o of the squared errors, belief minus task.
  Eigen::MatrixXd next(2, 1), next_belief(2, 1), next_task(2, 1);
  next << 1, 2;
  next_belief << 0, 2;  // errors 1, 0: mean 0.5
  next_task << 1, 2.5;  // errors 0, 0.25: mean 0.125
  sb::add_transition_information_gain<double>(next_belief, next_task, next, out);
  CHECK(out(0, 0) == doctest::Approx(0.35 + 0.5 - 0.125).epsilon(1e-12));
}

TEST_CASE("MetaCURE's KL: the code's (variance read as a std) and the consistent one; hand values and gradients") {
  Eigen::MatrixXd mean(1, 1), var(1, 1), d_mean, d_var;
  mean << 0;
  var << 2;
  CHECK(sb::metacure_kl<double>(mean, var, sb::MetacureKl::code, d_mean, d_var) ==
        doctest::Approx(0.806853).epsilon(1e-6));  // 0.5 (4 - 2 ln 2 - 1)
  CHECK(sb::metacure_kl<double>(mean, var, sb::MetacureKl::consistent, d_mean, d_var) ==
        doctest::Approx(0.153426).epsilon(1e-6));  // 0.5 (2 - 1 - ln 2)
  // Summed over dims, averaged over columns; central differences for both forms.
  Eigen::MatrixXd m(3, 4), v(3, 4);
  m.setRandom();
  v = Eigen::MatrixXd::Random(3, 4).array().abs() + 0.2;
  for (const auto form : {sb::MetacureKl::code, sb::MetacureKl::consistent}) {
    sb::metacure_kl<double>(m, v, form, d_mean, d_var);
    Eigen::MatrixXd dm, dv;
    Eigen::VectorXd analytic(24);
    analytic << Eigen::Map<Eigen::VectorXd>(d_mean.data(), 12), Eigen::Map<Eigen::VectorXd>(d_var.data(), 12);
    Eigen::VectorXd x(24);
    x << Eigen::Map<Eigen::VectorXd>(m.data(), 12), Eigen::Map<Eigen::VectorXd>(v.data(), 12);
    auto loss = [&] {
      const Eigen::MatrixXd mm = Eigen::Map<const Eigen::MatrixXd>(x.data(), 3, 4);
      const Eigen::MatrixXd vv = Eigen::Map<const Eigen::MatrixXd>(x.data() + 12, 3, 4);
      return sb::metacure_kl<double>(mm, vv, form, dm, dv);
    };
    CHECK(sb::test::check_gradient(loss, x, analytic).relative_error < 1e-7);
  }
  // One column of two dims equals the sum of its dims; two equal columns the same (a mean).
  Eigen::MatrixXd two_m = Eigen::MatrixXd::Zero(1, 2), two_v = Eigen::MatrixXd::Constant(1, 2, 2.0);
  CHECK(sb::metacure_kl<double>(two_m, two_v, sb::MetacureKl::code, d_mean, d_var) ==
        doctest::Approx(0.806853).epsilon(1e-6));
}

TEST_CASE("TaskAwarePredictor: per-task nets fit only their own task; one-hot input; the fit's gradient (central differences)") {
  sb::Rng rng(4);
  using P = sb::BasicTaskAwarePredictor<double>;
  P::Config config{.net = {.hidden = {8}}};
  P per_task(3, 2, 1, config, rng);
  CHECK(per_task.num_nets() == 3);
  const Eigen::VectorXd net0 = per_task.net(0).parameters(), net2 = per_task.net(2).parameters();
  Eigen::MatrixXd x = Eigen::MatrixXd::Random(2, 10), y = Eigen::MatrixXd::Random(1, 10);
  const std::vector<sb::Index> single{1};
  const Eigen::MatrixXd before = per_task.predict(single, x);
  // The loss before the step: scale * mean((f(x) - y)^2) (torch MSELoss times the scale).
  CHECK(per_task.fit(single, x, y, 10.0) == doctest::Approx(10.0 * (before - y).squaredNorm() / 10.0).epsilon(1e-12));
  const std::vector<sb::Index> tasks{1, 1};  // a task twice: two steps of its net, one per group
  per_task.fit(tasks, x, y, 10.0);
  CHECK(per_task.net(0).parameters() == net0);
  CHECK(per_task.net(2).parameters() == net2);
  CHECK(per_task.predict(tasks, x) != before);
  // The gradient of scale * mean((f(x) - y)^2) that the step used (a tiny lr keeps the parameters).
  P::Config still = config;
  still.optimizer.lr = 1e-15;
  for (const auto form : {sb::TaskPredictorForm::per_task, sb::TaskPredictorForm::one_hot}) {
    still.form = form;
    P p(3, 2, 1, still, rng);
    const std::vector<sb::Index> one{form == sb::TaskPredictorForm::per_task ? sb::Index(2) : sb::Index(0), 1};
    const sb::Index net = form == sb::TaskPredictorForm::per_task ? 1 : 0;
    // per_task: one group of task 1 only; one_hot: groups of tasks 0 and 1 through the one net.
    const std::vector<sb::Index> groups = form == sb::TaskPredictorForm::per_task ? std::vector<sb::Index>{1} : one;
    p.fit(groups, x, y, 3.0);
    const Eigen::VectorXd analytic = p.net(net).gradients();
    auto f = [&] { return 3.0 * (p.predict(groups, x) - y).squaredNorm() / double(y.size()); };
    CHECK(sb::test::check_gradient(f, p.net(net).parameters(), analytic).relative_error < 1e-6);
  }
  // one_hot: the task enters as a one-hot block before [o, a].
  P::Config hot = config;
  hot.form = sb::TaskPredictorForm::one_hot;
  P one_hot(3, 2, 1, hot, rng);
  CHECK(one_hot.num_nets() == 1);
  CHECK(one_hot.net(0).input_dim() == 3 + 2);
  const std::vector<sb::Index> t02{0, 2};
  const Eigen::MatrixXd p02 = one_hot.predict(t02, x);
  const std::vector<sb::Index> t00{0, 0};
  const Eigen::MatrixXd p00 = one_hot.predict(t00, x);
  CHECK(p02.leftCols(5) == p00.leftCols(5));
  CHECK(p02.rightCols(5) != p00.rightCols(5));
  // Checkpoints hold every net and optimizer.
  std::stringstream s;
  {
    sb::OutputArchive out(s);
    out("p", per_task);
  }
  P restored(3, 2, 1, config, rng);
  {
    sb::InputArchive in(s);
    in("p", restored);
  }
  CHECK(restored.predict(tasks, x) == per_task.predict(tasks, x));
}
