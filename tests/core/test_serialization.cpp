// SPDX-License-Identifier: MIT
// core/serialization.hpp: archive round trips, and every corrupt entry refused (named, before allocating).
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/env/point_robot.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/optim/adam.hpp>
#include <simbelief/rl/task_replay.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include "support/tiny_trainer.hpp"

#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

namespace sb = simbelief;

TEST_CASE("serialization: round trip, and truncated, renamed or reshaped input is rejected intact") {
  sb::Rng rng(3);
  sb::MLP net(4, 2, {.hidden = {8}}, rng);
  sb::Adam adam(net.parameters().size(), {});
  net.gradients().setConstant(0.5f);
  adam.step(net.parameters(), net.gradients());
  std::stringstream ss;
  {
    sb::OutputArchive out(ss);
    out("net", net);
    out("adam", adam);
    out("counter", std::int64_t(42));
  }
  const std::string bytes = ss.str();
  sb::Rng rng2(99);
  sb::MLP other(4, 2, {.hidden = {8}}, rng2);
  sb::Adam other_adam(other.parameters().size(), {});
  std::int64_t counter = 0;
  {
    std::stringstream in(bytes);
    sb::InputArchive ar(in);
    ar("net", other);
    ar("adam", other_adam);
    ar("counter", counter);
  }
  CHECK(other.parameters() == net.parameters());
  CHECK(other_adam.first_moment() == adam.first_moment());
  CHECK(other_adam.second_moment() == adam.second_moment());
  CHECK(other_adam.steps() == 1);
  CHECK(counter == 42);

  SUBCASE("truncated stream") {
    sb::MLP victim(4, 2, {.hidden = {8}}, rng2);
    const sb::Vector<float> before = victim.parameters();
    std::stringstream in(bytes.substr(0, 100));  // cuts inside the parameter payload
    sb::InputArchive ar(in);
    CHECK_THROWS_AS(ar("net", victim), sb::SerializationError);
    CHECK(victim.parameters() == before);  // nothing half-written
  }
  SUBCASE("wrong name") {
    std::stringstream in(bytes);
    sb::InputArchive ar(in);
    sb::MLP victim(4, 2, {.hidden = {8}}, rng2);
    try {
      ar("policy", victim);
      FAIL("expected SerializationError");
    } catch (const sb::SerializationError& e) {
      CHECK(std::string(e.what()).find("'policy'") != std::string::npos);
    }
  }
  SUBCASE("shape mismatch") {
    std::stringstream in(bytes);
    sb::InputArchive ar(in);
    sb::MLP wider(4, 2, {.hidden = {9}}, rng2);
    CHECK_THROWS_AS(ar("net", wider), sb::SerializationError);
  }
  SUBCASE("corrupt name length") {
    std::string bad = bytes;
    bad[0] = '\x7f';
    bad[1] = '\x7f';
    std::stringstream in(bad);
    sb::InputArchive ar(in);
    sb::MLP victim(4, 2, {.hidden = {8}}, rng2);
    CHECK_THROWS_AS(ar("net", victim), sb::SerializationError);
  }
}

namespace core_test {
// Writes the given entries under one object entry `name` (an archive of a fake component).
template <class Fill>
std::string object_entry(const char* name, Fill fill) {
  struct Fake {
    Fill fill;
    void serialize(sb::OutputArchive& ar) { fill(ar); }
  } fake{fill};
  std::stringstream ss;
  sb::OutputArchive out(ss);
  out(name, fake);
  return ss.str();
}
// The message of the SerializationError that reading `bytes` into `value` as `name` throws.
template <class T>
std::string read_error(const std::string& bytes, const char* name, T& value) {
  std::stringstream in(bytes);
  sb::InputArchive ar(in);
  try {
    ar(name, value);
  } catch (const sb::SerializationError& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace core_test

// Found by fuzz_checkpoint (tests/fuzz/): each corrupt field below used to reach an allocation of
// the claimed size (std::bad_alloc or length_error instead of SerializationError), a signed
// overflow, or a state that crashed the next training step.
TEST_CASE("serialization: corrupt lengths, shapes and counts are refused before allocating (fuzzer regressions)") {
  using core_test::object_entry;
  using core_test::read_error;
  const std::int64_t huge = 1000000000000;  // 10^12 elements
  auto raw_entry = [](const char* name, std::uint8_t tag, std::vector<std::int64_t> fields) {
    std::string b;
    const std::uint32_t len = std::uint32_t(std::strlen(name));
    b.append(reinterpret_cast<const char*>(&len), 4);
    b += name;
    b.push_back(char(tag));
    for (std::int64_t f : fields) b.append(reinterpret_cast<const char*>(&f), 8);
    return b + std::string(64, '\0');  // a few payload bytes, far fewer than claimed
  };
  SUBCASE("vector lengths") {
    std::vector<double> d;
    CHECK(read_error(raw_entry("v", 9, {huge}), "v", d).find("corrupt length") != std::string::npos);
    std::vector<sb::Index> ids;
    CHECK(read_error(raw_entry("v", 8, {huge}), "v", ids).find("corrupt length") != std::string::npos);
    std::vector<std::uint8_t> bytes;
    CHECK(read_error(raw_entry("v", 11, {huge}), "v", bytes).find("corrupt length") != std::string::npos);
    CHECK(d.empty());
  }
  SUBCASE("matrix shapes") {
    sb::Matrix<float> m;
    // 2^32 x 2^32 overflowed the element count to 0 and passed the old check.
    CHECK(read_error(raw_entry("m", 6, {std::int64_t(1) << 32, std::int64_t(1) << 32}), "m", m).find("invalid shape") !=
          std::string::npos);
    CHECK(read_error(raw_entry("m", 6, {1000000, 1000}), "m", m).find("corrupt length") != std::string::npos);
    CHECK(read_error(raw_entry("m", 6, {-1, 3}), "m", m).find("invalid shape") != std::string::npos);
    CHECK(m.size() == 0);
  }
  SUBCASE("meta-episode buffer counts and shapes") {
    sb::MetaEpisodeBuffer<float> buffer(1, 3, 2, 4, 8);  // 1 task, d_o 3, d_a 2, T 4: 2 episodes
    const std::string counted = object_entry("vae", [&](sb::OutputArchive& ar) {
      ar("task0_count", huge);
      ar("task0_next", std::int64_t(0));
    });
    CHECK(read_error(counted, "vae", buffer).find("inconsistent count") != std::string::npos);
    const std::string negative = object_entry("vae", [&](sb::OutputArchive& ar) {
      ar("task0_count", std::int64_t(-1));
      ar("task0_next", std::int64_t(0));
    });
    CHECK(read_error(negative, "vae", buffer).find("inconsistent count") != std::string::npos);
    const std::string misshapen = object_entry("vae", [&](sb::OutputArchive& ar) {
      ar("task0_count", std::int64_t(1));
      ar("task0_next", std::int64_t(1));
      ar("task0_a0", sb::Matrix<float>(sb::Matrix<float>::Zero(2, 4)));
      ar("task0_o0", sb::Matrix<float>(sb::Matrix<float>::Zero(3, 4)));
      ar("task0_r0", sb::Matrix<float>(sb::Matrix<float>::Zero(1, 3)));  // T = 3, not 4
    });
    CHECK(read_error(misshapen, "vae", buffer).find("wrong shape") != std::string::npos);
  }
  SUBCASE("trainer task draw") {
    sb::Rng rng(5);
    sb::MetaTrainer<sb::PointRobotTasks> trainer(trainer_test::small_tasks(rng), trainer_test::tiny_config(), rng);
    const std::string bad = object_entry("trainer", [&](sb::OutputArchive& ar) {
      ar("iteration", std::int64_t(1));
      ar("env_steps", std::int64_t(10));
      ar("update_tasks", std::vector<sb::Index>{0, 999});  // 8 train tasks
    });
    CHECK(read_error(bad, "trainer", trainer).find("update task 999 is not a train slot") != std::string::npos);
    const std::string negative = object_entry("trainer", [&](sb::OutputArchive& ar) {
      ar("iteration", std::int64_t(-3));
      ar("env_steps", std::int64_t(10));
      ar("update_tasks", std::vector<sb::Index>{0});
    });
    CHECK(read_error(negative, "trainer", trainer).find("iteration -3 or env_steps 10 is outside [0, 2^53]") !=
          std::string::npos);
    const std::string huge = object_entry("trainer", [&](sb::OutputArchive& ar) {
      ar("iteration", std::int64_t(1));
      ar("env_steps", std::int64_t(9223372036854775807));  // would overflow at the next collection
      ar("update_tasks", std::vector<sb::Index>{0});
    });
    CHECK(read_error(huge, "trainer", trainer).find("is outside [0, 2^53]") != std::string::npos);
    // An optimizer step count at the top of int64 (found by the fuzzer: ++steps overflowed).
    sb::Adam adam(3, {});
    const std::string adam_huge = object_entry("adam", [&](sb::OutputArchive& ar) {
      ar("steps", std::int64_t(9223372036854775807));
      ar("m", sb::Vector<float>(sb::Vector<float>::Zero(3)));
      ar("v", sb::Vector<float>(sb::Vector<float>::Zero(3)));
    });
    CHECK(read_error(adam_huge, "adam", adam).find("Adam: step count 9223372036854775807 is outside [0, 2^53]") !=
          std::string::npos);
    CHECK(adam.steps() == 0);  // nothing kept from the refused entry
    // A trainer before its first iteration (empty buffers) stored as if it had run one.
    sb::MetaTrainer<sb::PointRobotTasks> fresh(trainer_test::small_tasks(rng), trainer_test::tiny_config(), rng);
    std::stringstream ss;
    sb::OutputArchive out(ss);
    out("trainer", fresh);
    std::string empty = ss.str();
    const std::size_t at = 4 + 7 + 1 + 4 + 9 + 1;  // "trainer" object header, then the "iteration" value
    REQUIRE(empty.substr(4 + 7 + 1 + 4, 9) == "iteration");
    const std::int64_t one = 1;
    std::memcpy(empty.data() + at, &one, 8);
    CHECK(read_error(empty, "trainer", fresh).find("has no data at iteration 1") != std::string::npos);
  }
}
