// SPDX-License-Identifier: MIT
/// @file
/// @brief The pieces of C++ text write_policy_header (export/policy_export.hpp) emits: identifiers,
/// round-trip-exact literals, constexpr arrays and the layer tables of an MLP.
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/mlp.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace simbelief::detail {

inline bool is_identifier(std::string_view s) {
  if (s.empty()) return false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    if (!(alpha || (i > 0 && c >= '0' && c <= '9'))) return false;
  }
  return true;
}

/// Round-trip-exact literal of v (hexfloat; non-finite values through numeric_limits).
template <class S>
std::string exact_literal(S v) {
  if (std::isnan(v)) return "std::numeric_limits<real>::quiet_NaN()";
  if (std::isinf(v)) return v > 0 ? "std::numeric_limits<real>::infinity()" : "-std::numeric_limits<real>::infinity()";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%a", static_cast<double>(v));
  return std::string(buf) + (std::is_same_v<S, float> ? "f" : "");
}

template <class S>
void emit_array(std::ostream& out, const std::string& name, const S* p, Index n) {
  out << "inline constexpr real " << name << "[" << std::max<Index>(n, 1) << "] = {";
  for (Index i = 0; i < n; ++i) out << (i % 6 == 0 ? "\n    " : " ") << exact_literal(p[i]) << ",";
  if (n == 0) out << "0";
  out << "\n};\n";
}

inline int activation_code(Activation a, const char* where) {
  switch (a) {
    case Activation::identity: return 0;
    case Activation::relu: return 1;
    case Activation::tanh: return 2;
    default:
      throw ConfigError(std::string("write_policy_header: ") + where + " uses the activation '" +
                        std::string(activation_name(a)) + "', which the exporter does not support (identity, relu, tanh)");
  }
}

/// An MLP as a flat parameter array plus a layer table.
template <class S>
void emit_mlp(std::ostream& out, const std::string& name, const BasicMLP<S>& net, const char* where) {
  const Vector<S>& p = net.parameters();
  emit_array(out, name + "_p", p.data(), p.size());
  std::vector<Index> dims{net.input_dim()};
  for (Index h : net.config().hidden) dims.push_back(h);
  dims.push_back(net.output_dim());
  const int hidden_act = activation_code(net.config().hidden_activation, where);
  const int out_act = activation_code(net.config().output_activation, where);
  out << "inline constexpr Layer " << name << "_layers[" << dims.size() - 1 << "] = {";
  Index offset = 0;
  for (std::size_t l = 0; l + 1 < dims.size(); ++l) {
    const Index in = dims[l], o = dims[l + 1];
    out << "\n    {" << name << "_p + " << offset << ", " << name << "_p + " << offset + o * in << ", " << o << ", " << in
        << ", " << (l + 2 == dims.size() ? out_act : hidden_act) << "},";
    offset += o * in + o;
  }
  out << "\n};\n";
  out << "inline constexpr int " << name << "_depth = " << dims.size() - 1 << ";\n";
  out << "inline constexpr int " << name << "_width = " << *std::max_element(dims.begin(), dims.end()) << ";\n";
}

}  // namespace simbelief::detail
