// SPDX-License-Identifier: MIT
// Central-difference gradient checking in double.
#pragma once
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace simbelief::test {

struct GradCheckResult {
  double relative_error = 0;  ///< ||analytic - numeric|| / max(||analytic||, ||numeric||, 1e-12)
  double max_abs_error = 0;   ///< largest element-wise |analytic - numeric|
  Eigen::Index worst = -1;    ///< index of that element
};

/// Compares `analytic` (dL/dx) with central differences of `loss()`, perturbing `x` in place
/// (x is restored afterwards). `loss` must read `x` each time it is called.
template <class Loss, class Vec>
GradCheckResult check_gradient(Loss&& loss, Vec&& x, const Eigen::VectorXd& analytic, double h = 1e-6) {
  Eigen::VectorXd numeric(x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double saved = x[i];
    x[i] = saved + h;
    const double up = loss();
    x[i] = saved - h;
    const double down = loss();
    x[i] = saved;
    numeric[i] = (up - down) / (2 * h);
  }
  GradCheckResult r;
  const double scale = std::max({analytic.norm(), numeric.norm(), 1e-12});
  r.relative_error = (analytic - numeric).norm() / scale;
  r.max_abs_error = (analytic - numeric).cwiseAbs().maxCoeff(&r.worst);
  return r;
}

/// Flattens any dense double matrix into a mutable vector view.
template <class Derived>
Eigen::Map<Eigen::VectorXd> flat(Eigen::PlainObjectBase<Derived>& m) {
  return Eigen::Map<Eigen::VectorXd>(m.data(), m.size());
}

}  // namespace simbelief::test
