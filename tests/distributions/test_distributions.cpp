// SPDX-License-Identifier: MIT
// distributions/: hand-checked values (docs/algorithm.md §9 items 1, 2, 3, 4, 7, 8; the product of
// Gaussians of docs/baselines.md, "PEARL") and gradient checks.
#include <doctest/doctest.h>
#include <simbelief/distributions/diagonal_gaussian.hpp>
#include <simbelief/distributions/gaussian_mixture.hpp>
#include <simbelief/distributions/product_of_gaussians.hpp>
#include <simbelief/distributions/tanh_gaussian.hpp>

#include <cmath>

#include "support/gradcheck.hpp"

namespace sb = simbelief;
using Eigen::MatrixXd;
using sb::test::check_gradient;
using sb::test::flat;

namespace dist_test {
MatrixXd m1(double v) { return MatrixXd::Constant(1, 1, v); }
// The reference's kl_b1_b2(mu1, lv1, mu2, lv2) = mean over dims of KL(N(mu2, v2) || N(mu1, v1)).
double kl_b1_b2(const MatrixXd& mu1, const MatrixXd& lv1, const MatrixXd& mu2, const MatrixXd& lv2) {
  MatrixXd out;
  sb::kl_diagonal_gaussian<double>(mu2, lv2, mu1, lv1, out);
  return out.mean();
}
MatrixXd random(sb::Index r, sb::Index c, sb::Rng& rng, double scale = 1.0) {
  MatrixXd m(r, c);
  sb::fill_standard_normal(m, rng);
  return m * scale;
}
Eigen::Map<const Eigen::VectorXd> vec(const MatrixXd& m) { return {m.data(), m.size()}; }
}  // namespace dist_test
using namespace dist_test;

TEST_CASE("KL of diagonal Gaussians: the reference's kl_b1_b2 values (docs/algorithm.md §9 item 1)") {
  CHECK(kl_b1_b2(m1(0), m1(0), m1(0), m1(std::log(4.0))) == doctest::Approx(0.806853).epsilon(1e-6));
  CHECK(kl_b1_b2(m1(0.4), m1(-1), m1(-0.2), m1(0.5)) == doctest::Approx(1.480135).epsilon(1e-6));
  CHECK(kl_b1_b2(m1(0.3), m1(0.7), m1(0.3), m1(0.7)) == doctest::Approx(0.0));
  MatrixXd mu1(2, 1), lv1(2, 1), mu2(2, 1), lv2(2, 1);
  mu1 << 0, 0;
  lv1 << 0, 0;
  mu2 << 0, 0;
  lv2 << 0, std::log(4.0);
  CHECK(kl_b1_b2(mu1, lv1, mu2, lv2) == doctest::Approx(0.403426).epsilon(1e-6));
}

TEST_CASE("KL to the previous posterior chain (docs/algorithm.md §9 item 2)") {
  MatrixXd kl0, kl1;
  sb::kl_diagonal_gaussian<double>(m1(0.5), m1(0), m1(0), m1(0), kl0);
  sb::kl_diagonal_gaussian<double>(m1(1.0), m1(-1), m1(0.5), m1(0), kl1);
  CHECK(kl0(0) == doctest::Approx(0.125));
  CHECK(kl1(0) == doctest::Approx(0.308940).epsilon(1e-6));
  CHECK(kl0(0) + kl1(0) == doctest::Approx(0.433940).epsilon(1e-6));
}

TEST_CASE("KL gradients with respect to all four parameters (double)") {
  sb::Rng rng(31);
  MatrixXd mp = random(3, 4, rng), lp = random(3, 4, rng, 0.5), mq = random(3, 4, rng), lq = random(3, 4, rng, 0.5);
  const MatrixXd c = random(3, 4, rng);
  MatrixXd out, dmp, dlp, dmq, dlq;
  sb::kl_diagonal_gaussian_backward<double>(mp, lp, mq, lq, c, dmp, dlp, dmq, dlq);
  auto loss = [&] {
    sb::kl_diagonal_gaussian<double>(mp, lp, mq, lq, out);
    return (out.array() * c.array()).sum();
  };
  CHECK(check_gradient(loss, flat(mp), vec(dmp)).relative_error < 1e-6);
  CHECK(check_gradient(loss, flat(lp), vec(dlp)).relative_error < 1e-6);
  CHECK(check_gradient(loss, flat(mq), vec(dmq)).relative_error < 1e-6);
  CHECK(check_gradient(loss, flat(lq), vec(dlq)).relative_error < 1e-6);
  // The p-side half (L_KL, whose b_r is a constant) gives the same bits as the full backward, in
  // float too, at the trainer's shape (K = 10 rows of a wider matrix's columns).
  MatrixXd fmp, flp;
  sb::kl_diagonal_gaussian_backward_first<double>(mp, lp, mq, lq, c, fmp, flp);
  CHECK(fmp == dmp);
  CHECK(flp == dlp);
  sb::Matrix<float> wide_mu(10, 70), wide_lv(10, 70), mq_f(10, 64), lq_f(10, 64), c_f(10, 64);
  for (sb::Matrix<float>* m : {&wide_mu, &wide_lv, &mq_f, &lq_f, &c_f})
    *m = random(m->rows(), m->cols(), rng, 0.7).cast<float>();
  sb::Matrix<float> a, b, unused_mu, unused_lv, fa, fb;
  sb::kl_diagonal_gaussian_backward<float>(wide_mu.leftCols(64), wide_lv.leftCols(64), mq_f, lq_f, c_f, a, b,
                                           unused_mu, unused_lv);
  sb::kl_diagonal_gaussian_backward_first<float>(wide_mu.leftCols(64), wide_lv.leftCols(64), mq_f, lq_f, c_f, fa, fb);
  CHECK(fa == a);
  CHECK(fb == b);
}

TEST_CASE("moment-matched mixture (docs/algorithm.md §9 item 3) and its gradients") {
  MatrixXd mu, lv;
  sb::moment_match_mixture<double>(0.5, m1(0), m1(0), 0.5, m1(2), m1(0), mu, lv);
  CHECK(mu(0) == doctest::Approx(1.0));
  CHECK(lv(0) == doctest::Approx(0.693147).epsilon(1e-6));
  sb::moment_match_mixture<double>(0.5, m1(0.4), m1(-1), 0.5, m1(-0.2), m1(0.5), mu, lv);
  CHECK(mu(0) == doctest::Approx(0.1));
  CHECK(std::exp(lv(0)) == doctest::Approx(1.098300).epsilon(1e-6));
  CHECK(lv(0) == doctest::Approx(0.093764).epsilon(1e-5));
  sb::moment_match_mixture<double>(0.5, m1(-5), m1(0), 0.5, m1(5), m1(0), mu, lv);
  CHECK(lv(0) == 2.0);  // log 26 = 3.258 clamped
  sb::moment_match_mixture<double>(0.5, m1(0.7), m1(-0.3), 0.5, m1(0.7), m1(-0.3), mu, lv);
  CHECK(mu(0) == doctest::Approx(0.7));
  CHECK(lv(0) == doctest::Approx(-0.3));

  sb::Rng rng(3);
  MatrixXd a = random(4, 3, rng), la = random(4, 3, rng, 0.3), b = random(4, 3, rng), lb = random(4, 3, rng, 0.3);
  const MatrixXd cm = random(4, 3, rng), cl = random(4, 3, rng);
  for (double w1 : {0.5, 0.3}) {
    CAPTURE(w1);
    const double w2 = 1 - w1;
    MatrixXd da, dla, db, dlb;
    sb::moment_match_mixture_backward<double>(w1, a, la, w2, b, lb, cm, cl, da, dla, db, dlb);
    auto loss = [&] {
      sb::moment_match_mixture<double>(w1, a, la, w2, b, lb, mu, lv);
      return (mu.array() * cm.array() + lv.array() * cl.array()).sum();
    };
    CHECK(check_gradient(loss, flat(a), vec(da)).relative_error < 1e-6);
    CHECK(check_gradient(loss, flat(la), vec(dla)).relative_error < 1e-6);
    CHECK(check_gradient(loss, flat(b), vec(db)).relative_error < 1e-6);
    CHECK(check_gradient(loss, flat(lb), vec(dlb)).relative_error < 1e-6);
  }
}

TEST_CASE("W2: diagonal closed form and the reference's per-dimension form (docs/algorithm.md §9 item 4), gradients") {
  MatrixXd mu1(2, 1), s1(2, 1), mu2(2, 1), s2(2, 1), w;
  mu1 << 3, 0;
  mu2 << 0, 0;
  s1 << 1, 5;
  s2 << 1, 1;
  sb::wasserstein2_diagonal<double>(mu1, s1, mu2, s2, w);
  CHECK(w(0) == doctest::Approx(5.0));
  sb::wasserstein2_per_dimension<double>(mu1, s1, mu2, s2, w);
  CHECK(w(0) == doctest::Approx(3.0));
  CHECK(w(1) == doctest::Approx(4.0));

  sb::Rng rng(9);
  MatrixXd a = random(5, 3, rng), sa = random(5, 3, rng).array().abs() + 0.1, b = random(5, 3, rng),
           sbb = random(5, 3, rng).array().abs() + 0.1;
  for (bool diagonal : {true, false}) {
    CAPTURE(diagonal);
    auto forward = [&](MatrixXd& out) {
      if (diagonal) sb::wasserstein2_diagonal<double>(a, sa, b, sbb, out);
      else sb::wasserstein2_per_dimension<double>(a, sa, b, sbb, out);
    };
    MatrixXd out;
    forward(out);
    const MatrixXd c = random(out.rows(), out.cols(), rng);
    MatrixXd da, dsa;
    sb::wasserstein2_backward<double>(a, sa, b, sbb, out, c, da, dsa);
    auto loss = [&] {
      MatrixXd o;
      forward(o);
      return (o.array() * c.array()).sum();
    };
    CHECK(check_gradient(loss, flat(a), vec(da)).relative_error < 1e-6);
    CHECK(check_gradient(loss, flat(sa), vec(dsa)).relative_error < 1e-6);
    CHECK(check_gradient(loss, flat(b), vec(MatrixXd(-da))).relative_error < 1e-6);
  }
}

TEST_CASE("Gaussian NLL element and the bounded std head (docs/algorithm.md §9 item 8), gradients") {
  MatrixXd out;
  sb::gaussian_nll<double>(m1(0), m1(2), m1(1), out);
  CHECK(out(0) == doctest::Approx(0.818147).epsilon(1e-6));
  CHECK(sb::bounded_std(0.0) == doctest::Approx(5.00005));
  sb::Rng rng(4);
  MatrixXd mean = random(3, 2, rng), sd = random(3, 2, rng).array().abs() + 0.2, target = random(3, 2, rng);
  const MatrixXd c = random(3, 2, rng);
  MatrixXd dm, ds, dt;
  sb::gaussian_nll_backward<double>(mean, sd, target, c, dm, ds, dt);
  auto loss = [&] {
    sb::gaussian_nll<double>(mean, sd, target, out);
    return (out.array() * c.array()).sum();
  };
  CHECK(check_gradient(loss, flat(mean), vec(dm)).relative_error < 1e-6);
  CHECK(check_gradient(loss, flat(sd), vec(ds)).relative_error < 1e-6);
  CHECK(check_gradient(loss, flat(target), vec(dt)).relative_error < 1e-6);
}

TEST_CASE("tanh-Gaussian log-prob hand values and log-std clamp (docs/algorithm.md §9 item 7)") {
  sb::TanhGaussiand tg;
  auto logp = [&](double mean, double log_std, double u) {
    tg.evaluate(m1(mean), m1(log_std), m1((u - mean) / std::exp(log_std)));
    return tg.log_prob()(0);
  };
  CHECK(logp(0, 0, 0) == doctest::Approx(-0.918939).epsilon(1e-6));
  CHECK(logp(0, 0, 1) == doctest::Approx(-0.551379).epsilon(1e-6));
  CHECK(tg.action()(0) == doctest::Approx(0.761594).epsilon(1e-6));
  CHECK(logp(0.5, -1, 0.2) == doctest::Approx(-0.211711).epsilon(1e-6));
  MatrixXd mean2 = MatrixXd::Zero(2, 1), ls2 = MatrixXd::Zero(2, 1), eps2(2, 1);
  eps2 << 0, 1;
  tg.evaluate(mean2, ls2, eps2);
  CHECK(tg.log_prob()(0) == doctest::Approx(-1.470319).epsilon(1e-6));
  // Clamping: raw log-std 5 acts as 2, -30 as -20.
  tg.evaluate(m1(0.1), m1(5), m1(0.3));
  const double high = tg.log_prob()(0);
  tg.evaluate(m1(0.1), m1(2), m1(0.3));
  CHECK(tg.log_prob()(0) == high);
  tg.evaluate(m1(0.1), m1(-30), m1(0.3));
  const double low = tg.log_prob()(0);
  tg.evaluate(m1(0.1), m1(-20), m1(0.3));
  CHECK(tg.log_prob()(0) == low);
  MatrixXd det;
  sb::TanhGaussiand::deterministic(m1(0.0), det);
  CHECK(det(0) == 1e-6);
  sb::TanhGaussiand::deterministic(m1(std::nan("")), det);
  CHECK(det(0) == 1e-6);
}

TEST_CASE("tanh-Gaussian: gradients of actions and log-probs w.r.t. mean and log-std (double)") {
  sb::Rng rng(12);
  MatrixXd mean = random(3, 5, rng, 0.7), ls = random(3, 5, rng, 0.4), eps = random(3, 5, rng);
  ls(0, 0) = 3.0;  // clamped entry: zero gradient, checked numerically too
  eps(0, 0) = 0.05;  // keep u moderate: at |u| ~ 9, 1 - tanh(u)^2 cancels and central differences lose digits
  const MatrixXd ca = random(3, 5, rng), cl = random(1, 5, rng);
  sb::TanhGaussiand tg;
  tg.evaluate(mean, ls, eps);
  MatrixXd dm, dls;
  tg.backward(ca, cl, dm, dls);
  CHECK(dls(0, 0) == 0.0);
  auto loss = [&] {
    sb::TanhGaussiand t;
    t.evaluate(mean, ls, eps);
    return (t.action().array() * ca.array()).sum() + (t.log_prob().array() * cl.array()).sum();
  };
  CHECK(check_gradient(loss, flat(mean), vec(dm)).relative_error < 1e-6);
  CHECK(check_gradient(loss, flat(ls), vec(dls)).relative_error < 1e-6);
}

TEST_CASE("diagonal Gaussian: sampling moments, log-prob and entropy closed forms") {
  sb::Rng rng(1);
  MatrixXd mean = MatrixXd::Constant(1, 100000, 1.5), lv = MatrixXd::Constant(1, 100000, std::log(0.25)), eps, z;
  sb::sample_diagonal_gaussian<double>(mean, lv, rng, eps, z);
  CHECK(z.mean() == doctest::Approx(1.5).epsilon(0.01));
  CHECK(std::sqrt((z.array() - z.mean()).square().mean()) == doctest::Approx(0.5).epsilon(0.01));
  MatrixXd lp, h;
  sb::log_prob_diagonal_gaussian<double>(m1(1.0), m1(0.0), m1(0.0), lp);
  CHECK(lp(0) == doctest::Approx(-1.418939).epsilon(1e-6));
  sb::entropy_diagonal_gaussian<double>(m1(0.0), h);
  CHECK(h(0) == doctest::Approx(1.418939).epsilon(1e-6));
}

TEST_CASE("product of Gaussians: PEARL's posterior, hand values, the variance clamp, gradients (double)") {
  MatrixXd mean, var;
  MatrixXd mu(1, 2), v(1, 2);
  mu << 1, 3;
  v << 1, 1;
  sb::product_of_gaussians<double>(mu, v, 1, mean, var);
  CHECK(mean(0, 0) == doctest::Approx(2.0));
  CHECK(var(0, 0) == doctest::Approx(0.5));
  mu << 0, 4;
  v << 1, 3;
  sb::product_of_gaussians<double>(mu, v, 1, mean, var);
  CHECK(var(0, 0) == doctest::Approx(0.75));
  CHECK(mean(0, 0) == doctest::Approx(1.0));
  mu << 1, 3;
  v << 0, 1;  // the first factor's variance is clamped to 1e-7
  sb::product_of_gaussians<double>(mu, v, 1, mean, var);
  CHECK(var(0, 0) == doctest::Approx(9.99999900e-8).epsilon(1e-9));
  CHECK(mean(0, 0) == doctest::Approx(1.0000002).epsilon(1e-9));
  // Two groups side by side are two independent products; one factor is its own product.
  MatrixXd mu2(1, 4), v2(1, 4);
  mu2 << 1, 3, 0, 4;
  v2 << 1, 1, 1, 3;
  sb::product_of_gaussians<double>(mu2, v2, 2, mean, var);
  CHECK(mean(0, 0) == doctest::Approx(2.0));
  CHECK(mean(0, 1) == doctest::Approx(1.0));
  sb::product_of_gaussians<double>(mu2, v2, 4, mean, var);
  CHECK(mean == mu2);
  CHECK(var == v2);

  // Gradients of L = sum a . mean + sum b . var with respect to every factor's mean and variance.
  sb::Rng rng(3);
  MatrixXd fm(3, 8), fv(3, 8), a(3, 2), b(3, 2);
  for (sb::Index i = 0; i < fm.size(); ++i) fm.data()[i] = sb::uniform(rng, -1, 1);
  for (sb::Index i = 0; i < fv.size(); ++i) fv.data()[i] = sb::uniform(rng, 0.2, 2);
  for (sb::Index i = 0; i < a.size(); ++i) a.data()[i] = sb::uniform(rng, -1, 1), b.data()[i] = sb::uniform(rng, -1, 1);
  auto loss = [&] {
    MatrixXd m, w;
    sb::product_of_gaussians<double>(fm, fv, 2, m, w);
    return (a.array() * m.array()).sum() + (b.array() * w.array()).sum();
  };
  sb::product_of_gaussians<double>(fm, fv, 2, mean, var);
  MatrixXd d_means, d_vars;
  sb::product_of_gaussians_backward<double>(fm, fv, mean, var, a, b, d_means, d_vars);
  CHECK(check_gradient(loss, flat(fm), Eigen::Map<Eigen::VectorXd>(d_means.data(), d_means.size())).relative_error < 1e-6);
  CHECK(check_gradient(loss, flat(fv), Eigen::Map<Eigen::VectorXd>(d_vars.data(), d_vars.size())).relative_error < 1e-6);
  // A clamped factor's variance gets no gradient.
  fv(1, 3) = 1e-9;
  sb::product_of_gaussians<double>(fm, fv, 2, mean, var);
  sb::product_of_gaussians_backward<double>(fm, fv, mean, var, a, b, d_means, d_vars);
  CHECK(d_vars(1, 3) == 0.0);
}
