// JsonValue writes the same text as nlohmann::ordered_json for the same document.
#include <simbelief/io/json_value.hpp>

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>

namespace sb = simbelief;

TEST_CASE("JsonValue numbers are nlohmann's text") {
  std::mt19937_64 gen(7);
  std::vector<double> values{0.0, -0.0, 1.0, -1.0, 0.1, 1e-4, 1e-5, 1.25e-5, 123456789012345.0, 1e15, 1e16, 1.5e20,
                             3e-300, 5e-324, std::numeric_limits<double>::max(), 2.5, 100.0, 0.001234, -7e-7,
                             1.0 / 3.0, double(0.1f), 12345.678};
  for (double x : values) {
    std::string ours;
    sb::JsonValue::append_number(ours, x);
    CHECK_MESSAGE(ours == nlohmann::ordered_json(x).dump(), x);
  }
  // Random doubles: the same value, never longer. (nlohmann's Grisu2 is not always the shortest
  // form, so for a few in a thousand it spends one more digit than ours; both read back exactly.)
  std::uniform_real_distribution<double> mantissa(-10, 10);
  std::uniform_int_distribution<int> exponent(-30, 30);
  int same_text = 0;
  for (int i = 0; i < 2000; ++i) {
    const double x = mantissa(gen) * std::pow(10.0, exponent(gen));
    std::string ours;
    sb::JsonValue::append_number(ours, x);
    const std::string theirs = nlohmann::ordered_json(x).dump();
    CHECK_MESSAGE(std::strtod(ours.c_str(), nullptr) == x, ours);
    CHECK(ours.size() <= theirs.size());
    same_text += ours == theirs;
  }
  CHECK(same_text >= 1980);
  std::string nan;
  sb::JsonValue::append_number(nan, std::nan(""));
  CHECK(nan == "null");
  CHECK(sb::JsonValue(std::numeric_limits<double>::infinity()).dump() == "null");
}

TEST_CASE("JsonValue documents are nlohmann's text, compact and indented") {
  sb::JsonValue doc = sb::JsonValue::object();
  nlohmann::ordered_json ref = nlohmann::ordered_json::object();
  doc["name"] = "a \"quoted\"\\ line\n\t\x01";
  ref["name"] = "a \"quoted\"\\ line\n\t\x01";
  doc["seed"] = std::uint64_t(18446744073709551615ULL);
  ref["seed"] = std::uint64_t(18446744073709551615ULL);
  doc["delta"] = -3;
  ref["delta"] = -3;
  doc["ok"] = true;
  ref["ok"] = true;
  doc["none"] = nullptr;
  ref["none"] = nullptr;
  doc["empty_object"] = sb::JsonValue::object();
  ref["empty_object"] = nlohmann::ordered_json::object();
  doc["empty_array"] = sb::JsonValue::array();
  ref["empty_array"] = nlohmann::ordered_json::array();
  sb::JsonValue list = sb::JsonValue::array();
  nlohmann::ordered_json ref_list = nlohmann::ordered_json::array();
  for (double v : {0.5, 2.0, -1e-9}) {
    list.push_back(v);
    ref_list.push_back(v);
  }
  doc["nested"]["list"] = list;
  ref["nested"]["list"] = ref_list;
  doc["nested"]["float"] = 0.1f;
  ref["nested"]["float"] = 0.1f;
  doc["seed"] = std::uint64_t(3);  // an existing key keeps its place
  ref["seed"] = std::uint64_t(3);
  CHECK(doc.dump() == ref.dump());
  CHECK(doc.dump(2) == ref.dump(2));
  CHECK(doc.dump(4) == ref.dump(4));
}
