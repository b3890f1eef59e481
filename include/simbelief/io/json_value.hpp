// SPDX-License-Identifier: MIT
/// @file
/// @brief JsonValue: a small ordered JSON document for the files a run writes (summary.json,
/// metrics.jsonl, config.json), so that writing them needs no JSON library.
///
/// dump(indent) lays the text out as nlohmann::ordered_json::dump(indent) does (two-space style
/// indentation, `"key": value`, shortest round-trip numbers with its fixed/scientific rule,
/// non-finite numbers as null), so files written through either read back as the same document and
/// are the same bytes except in rare numbers where nlohmann's Grisu2 spends one digit more than the
/// shortest form. Reading JSON stays with nlohmann in the optional io/json_config.hpp.
#pragma once
#include <charconv>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace simbelief {

class JsonValue {
 public:
  using Object = std::vector<std::pair<std::string, JsonValue>>;
  using Array = std::vector<JsonValue>;

  JsonValue() = default;  ///< null
  JsonValue(std::nullptr_t) {}
  JsonValue(bool b) : v_(b) {}
  template <std::signed_integral I>
    requires(!std::same_as<I, bool>)
  JsonValue(I i) : v_(std::int64_t(i)) {}
  template <std::unsigned_integral U>
    requires(!std::same_as<U, bool>)
  JsonValue(U u) : v_(std::uint64_t(u)) {}
  template <std::floating_point F>
  JsonValue(F f) : v_(double(f)) {}
  JsonValue(std::string s) : v_(std::move(s)) {}
  JsonValue(const char* s) : v_(std::string(s)) {}

  static JsonValue object() { return JsonValue(Tag{}, Object{}); }
  static JsonValue array() { return JsonValue(Tag{}, Array{}); }

  bool is_null() const noexcept { return std::holds_alternative<std::monostate>(v_); }
  bool is_object() const noexcept { return std::holds_alternative<Object>(v_); }
  bool is_array() const noexcept { return std::holds_alternative<Array>(v_); }

  /// The member `key` of an object (a null one is made an object), added at the end when new.
  JsonValue& operator[](const std::string& key) {
    if (is_null()) v_ = Object{};
    Object& members = std::get<Object>(v_);
    for (auto& [name, value] : members)
      if (name == key) return value;
    members.emplace_back(key, JsonValue());
    return members.back().second;
  }
  /// Appends to an array (a null one is made an array).
  void push_back(JsonValue value) {
    if (is_null()) v_ = Array{};
    std::get<Array>(v_).push_back(std::move(value));
  }

  /// The text: compact for indent < 0, else one member per line indented by `indent` spaces.
  std::string dump(int indent = -1) const {
    std::string out;
    write(out, indent, 0);
    return out;
  }

  /// A double as nlohmann writes it: shortest digits that read back exactly; fixed notation for
  /// decimal exponents from -4 to 15 (with ".0" for whole numbers), else d.ddde+XX.
  static void append_number(std::string& out, double x) {
    if (!std::isfinite(x)) {
      out += "null";
      return;
    }
    if (x == 0) {
      out += std::signbit(x) ? "-0.0" : "0.0";
      return;
    }
    char buf[40];
    const auto res = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific);
    std::string text(buf, res.ptr);
    if (text[0] == '-') {
      out += '-';
      text.erase(0, 1);
    }
    const auto e_pos = text.find('e');
    std::string digits = text.substr(0, e_pos);
    if (digits.size() > 1) digits.erase(1, 1);  // drop the '.'
    const int exponent = std::atoi(text.c_str() + e_pos + 1);
    const int k = int(digits.size());
    const int n = exponent + 1;  // position of the decimal point after the first n digits
    if (k <= n && n <= 15) {
      out += digits + std::string(std::size_t(n - k), '0') + ".0";
    } else if (0 < n && n <= 15) {
      out += digits.substr(0, std::size_t(n)) + "." + digits.substr(std::size_t(n));
    } else if (-4 < n && n <= 0) {
      out += "0." + std::string(std::size_t(-n), '0') + digits;
    } else {
      out += digits.substr(0, 1);
      if (k > 1) out += "." + digits.substr(1);
      const int e = n - 1;
      out += e < 0 ? "e-" : "e+";
      const int a = std::abs(e);
      if (a < 10) out += '0';
      out += std::to_string(a);
    }
  }

  static void append_string(std::string& out, const std::string& s) {
    out += '"';
    for (const char ch : s) {
      const auto c = static_cast<unsigned char>(ch);
      switch (c) {
        case '"': out += "\\\""; break;
        case '\\': out += "\\\\"; break;
        case '\b': out += "\\b"; break;
        case '\f': out += "\\f"; break;
        case '\n': out += "\\n"; break;
        case '\r': out += "\\r"; break;
        case '\t': out += "\\t"; break;
        default:
          if (c < 0x20) {
            static constexpr char hex[] = "0123456789abcdef";
            out += "\\u00";
            out += hex[c >> 4];
            out += hex[c & 15];
          } else {
            out += ch;
          }
      }
    }
    out += '"';
  }

 private:
  struct Tag {};
  template <class T>
  JsonValue(Tag, T value) : v_(std::move(value)) {}

  void write(std::string& out, int indent, int level) const {
    const bool pretty = indent >= 0;
    auto newline = [&](int at) {
      if (!pretty) return;
      out += '\n';
      out.append(std::size_t(indent) * std::size_t(at), ' ');
    };
    if (const auto* o = std::get_if<Object>(&v_)) {
      if (o->empty()) {
        out += "{}";
        return;
      }
      out += '{';
      for (std::size_t i = 0; i < o->size(); ++i) {
        if (i) out += ',';
        newline(level + 1);
        append_string(out, (*o)[i].first);
        out += pretty ? ": " : ":";
        (*o)[i].second.write(out, indent, level + 1);
      }
      newline(level);
      out += '}';
    } else if (const auto* a = std::get_if<Array>(&v_)) {
      if (a->empty()) {
        out += "[]";
        return;
      }
      out += '[';
      for (std::size_t i = 0; i < a->size(); ++i) {
        if (i) out += ',';
        newline(level + 1);
        (*a)[i].write(out, indent, level + 1);
      }
      newline(level);
      out += ']';
    } else if (const auto* s = std::get_if<std::string>(&v_)) {
      append_string(out, *s);
    } else if (const auto* d = std::get_if<double>(&v_)) {
      append_number(out, *d);
    } else if (const auto* i = std::get_if<std::int64_t>(&v_)) {
      out += std::to_string(*i);
    } else if (const auto* u = std::get_if<std::uint64_t>(&v_)) {
      out += std::to_string(*u);
    } else if (const auto* b = std::get_if<bool>(&v_)) {
      out += *b ? "true" : "false";
    } else {
      out += "null";
    }
  }

  std::variant<std::monostate, bool, std::int64_t, std::uint64_t, double, std::string, Object, Array> v_;
};

}  // namespace simbelief
