// SPDX-License-Identifier: MIT
/// @file
/// @brief Weight initialisers taking Rng&: torch-default, rlkit (fanin_init quirk), orthogonal.
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>

#include <Eigen/QR>
#include <array>
#include <cmath>

namespace simbelief {

/// How a Linear layer (or every layer of an MLP) is initialised.
enum class InitScheme {
  torch_default,  ///< weight and bias ~ U(+-1/sqrt(fan_in)) (PyTorch's kaiming_uniform(a=sqrt 5) rule)
  rlkit,          ///< hidden: weight ~ U(+-1/sqrt(out_features)) (rlkit fanin_init quirk), bias 0.1;
                  ///< last layer: weight and bias ~ U(+-last_layer_init)
};

/// Names of the init schemes in configs (core/describe.hpp).
constexpr std::array<EnumName<InitScheme>, 2> enum_names(InitScheme) {
  return {{
      EnumName<InitScheme>{InitScheme::torch_default, "torch_default"},
      EnumName<InitScheme>{InitScheme::rlkit, "rlkit"},
  }};
}

/// torch-default Linear init: weight (out x in) and bias ~ U(+-1/sqrt(in)).
template <class DW, class DB>
void init_torch_default(Eigen::MatrixBase<DW>& weight, Eigen::MatrixBase<DB>& bias, Rng& rng) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(weight.cols()));
  fill_uniform(weight, rng, -bound, bound);
  fill_uniform(bias, rng, -bound, bound);
}

/// rlkit hidden-layer init: weight ~ U(+-1/sqrt(weight.size(0))) where size(0) = out_features
/// (rlkit's `fanin_init` reads the wrong axis; reproduced on purpose), bias = 0.1.
template <class DW, class DB>
void init_rlkit_hidden(Eigen::MatrixBase<DW>& weight, Eigen::MatrixBase<DB>& bias, Rng& rng) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(weight.rows()));
  fill_uniform(weight, rng, -bound, bound);
  bias.setConstant(typename DB::Scalar(0.1));
}

/// Uniform init of weight and bias in +-bound (rlkit's last layer: 3e-3 critics, 1e-3 policy heads).
template <class DW, class DB>
void init_uniform(Eigen::MatrixBase<DW>& weight, Eigen::MatrixBase<DB>& bias, double bound, Rng& rng) {
  fill_uniform(weight, rng, -bound, bound);
  fill_uniform(bias, rng, -bound, bound);
}

/// Orthogonal init (torch.nn.init.orthogonal_): QR of a standard-normal matrix, with the signs of
/// R's diagonal folded into Q so the result is uniformly (Haar) distributed. Rows (or columns, for a
/// wide matrix) are orthonormal.
template <class DW>
void init_orthogonal(Eigen::MatrixBase<DW>& weight, Rng& rng) {
  using S = typename DW::Scalar;
  const Index rows = weight.rows(), cols = weight.cols();
  const bool transpose = rows < cols;
  const Index n = transpose ? cols : rows, m = transpose ? rows : cols;  // n >= m
  Eigen::MatrixXd a(n, m);
  fill_standard_normal(a, rng);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(n, m);
  const Eigen::MatrixXd r = qr.matrixQR().topRows(m).template triangularView<Eigen::Upper>();
  for (Index j = 0; j < m; ++j)
    if (r(j, j) < 0) q.col(j) = -q.col(j);
  if (transpose)
    weight = q.transpose().cast<S>();
  else
    weight = q.cast<S>();
}

}  // namespace simbelief
