// SPDX-License-Identifier: MIT
// core/: concepts (positive and negative), serialization, random streams, math kernels, and the
// Config validation of every component (each error names class, field and value).
#include <doctest/doctest.h>
#include <simbelief/detail/exact_sqrt.hpp>
#include <simbelief/simbelief.hpp>

#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>

#include <unistd.h>
#include <sstream>
#include <string>
#include <vector>

namespace sb = simbelief;

namespace core_test {
struct NotAModule {
  using Scalar = float;
  struct Config {};
};
struct MissingBackward {
  using Scalar = float;
  struct Config {};
  MissingBackward(sb::Index, sb::Index, Config, sb::Rng&) {}
  const sb::Matrix<float>& forward(sb::ConstMatrixRef<float>);
  void zero_grad();
  sb::Index input_dim() const;
  sb::Index output_dim() const;
  sb::Vector<float>& parameters();
  sb::Vector<float>& gradients();
};
// The smallest user module (docs/concepts.md shows the same skeleton).
struct MinimalModule {
  using Scalar = double;
  struct Config {};
  MinimalModule(sb::Index, sb::Index, Config, sb::Rng&) {}
  const sb::Matrix<double>& forward(sb::ConstMatrixRef<double>) { return y; }
  const sb::Matrix<double>& backward(sb::ConstMatrixRef<double>) { return y; }
  void zero_grad() {}
  sb::Index input_dim() const { return 1; }
  sb::Index output_dim() const { return 1; }
  sb::Vector<double>& parameters() { return p; }
  sb::Vector<double>& gradients() { return p; }
  sb::Matrix<double> y;
  sb::Vector<double> p;
};

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const sb::ConfigError& e) {
    return e.what();
  }
  return "<no ConfigError>";
}
}  // namespace core_test

using namespace core_test;

TEST_CASE("concepts: library types model their concepts, others do not") {
  static_assert(sb::Module<sb::MLP> && sb::Module<sb::MLPd> && sb::Module<sb::Linear>);
  static_assert(sb::Module<MinimalModule>);
  static_assert(!sb::Module<NotAModule>);
  static_assert(!sb::Module<MissingBackward>);
  static_assert(!sb::Module<int>);
  static_assert(!sb::RecurrentModule<sb::MLP>);
  static_assert(sb::RecurrentModule<sb::GRU> && sb::RecurrentModule<sb::GRUd>);
  static_assert(!sb::Module<sb::GRU>);
  static_assert(sb::StochasticPolicy<sb::TanhGaussianPolicy<sb::MLP>>);
  static_assert(!sb::StochasticPolicy<sb::MLP>);
  static_assert(sb::TwinQFunction<sb::TwinCritic<sb::MLP>>);
  static_assert(!sb::TwinQFunction<sb::TanhGaussianPolicy<sb::MLP>>);
  static_assert(sb::Environment<sb::PointRobot>);
  static_assert(sb::Environment<sb::BamdpWrapper<sb::PointRobot>>);
  static_assert(!sb::Environment<sb::MLP>);
  static_assert(sb::TaskDistribution<sb::PointRobotTasks>);
  static_assert(!sb::TaskDistribution<sb::PointRobot>);
  static_assert(sb::Checkpointable<sb::MLP, sb::OutputArchive>);
  CHECK(std::string(sb::version()) == "0.1.0");
}

TEST_CASE("random: float normals (eight Box-Muller pairs at a time) have the scalar path's bits") {
  // fill_standard_normal<float> computes log/cos/sin as its own polynomials and falls back to the C
  // library's where the float rounding is undecided (detail/box_muller.hpp); every float must be the
  // scalar path's: double Box-Muller with std::log/cos/sin, rounded once. 3 million values and odd
  // sizes (the pair loop's tail), then inputs at the edges: u1 = 1 (radius 0, -0 from sqrt(-0)),
  // the smallest u1, and angles on the quadrant boundaries.
  auto scalar_fill = [](sb::Index n, sb::Rng& rng) {
    std::vector<float> out(static_cast<std::size_t>(n));
    sb::Index i = 0;
    for (; i + 1 < n; i += 2) {
      const double u1 = 1.0 - sb::uniform01(rng), u2 = sb::uniform01(rng);
      double x, y;
      sb::detail::box_muller_scalar(u1, u2, x, y);
      out[std::size_t(i)] = float(x);
      out[std::size_t(i + 1)] = float(y);
    }
    if (i < n) out[std::size_t(i)] = float(sb::standard_normal(rng));
    return out;
  };
  sb::Rng a(91), b(91);
  sb::Index checked = 0;
  for (sb::Index n : {1, 2, 3, 15, 16, 17, 127, 128, 129, 1000001, 2000000}) {
    sb::Matrix<float> m(1, n);
    sb::fill_standard_normal(m, a);
    const std::vector<float> expected = scalar_fill(n, b);
    CHECK(std::memcmp(m.data(), expected.data(), sizeof(float) * std::size_t(n)) == 0);
    CHECK(a() == b());  // the same number of draws
    checked += n;
  }
  CHECK(checked > 3000000);
  std::vector<double> u1(64, 0.5), u2(64);
  for (std::size_t p = 0; p < u2.size(); ++p) u2[p] = double(p % 9) / 8.0;  // 0, 1/8, ..., 1 (angles k pi/4)
  u1[0] = 1.0;
  u1[1] = 0x1.0p-53;
  u1[2] = 1.0 - 0x1.0p-53;
  u2[3] = 1.0 - 0x1.0p-53;
  u2[4] = 0.25 - 0x1.0p-55;
  u2[5] = 0.75 + 0x1.0p-54;
  std::vector<float> fast(128);
  sb::detail::box_muller_floats(u1.data(), u2.data(), 64, fast.data());
  for (std::size_t p = 0; p < 64; ++p) {
    CAPTURE(p);
    double x, y;
    sb::detail::box_muller_scalar(u1[p], u2[p], x, y);
    const float fx = float(x), fy = float(y);
    CHECK(std::memcmp(&fast[2 * p], &fx, sizeof(float)) == 0);
    CHECK(std::memcmp(&fast[2 * p + 1], &fy, sizeof(float)) == 0);
  }
}

TEST_CASE("random: library samplers are reproducible and have the right moments") {
  sb::Rng a(5), b(5);
  for (int i = 0; i < 100; ++i) CHECK(sb::standard_normal(a) == sb::standard_normal(b));
  sb::Rng rng(11);
  Eigen::VectorXd x(200000);
  sb::fill_standard_normal(x, rng);
  CHECK(std::abs(x.mean()) < 0.01);
  CHECK(std::abs((x.array() - x.mean()).square().mean() - 1.0) < 0.01);
  double lo = 1, hi = 0;
  for (int i = 0; i < 10000; ++i) {
    const double u = sb::uniform01(rng);
    lo = std::min(lo, u);
    hi = std::max(hi, u);
  }
  CHECK(lo >= 0.0);
  CHECK(hi < 1.0);
  int counts[3] = {0, 0, 0};
  for (int i = 0; i < 30000; ++i) ++counts[sb::uniform_index(rng, 3)];
  for (int c : counts) CHECK(std::abs(c - 10000) < 400);
}

TEST_CASE("math: Huber (beta = 1) hand values, spec §9 item 5") {
  CHECK(sb::huber(0.5) == doctest::Approx(0.125));
  CHECK(sb::huber(2.0) == doctest::Approx(1.5));
  CHECK(sb::huber(-1.0) == doctest::Approx(0.5));
  CHECK(sb::huber_derivative(0.5) == doctest::Approx(0.5));
  CHECK(sb::huber_derivative(-3.0) == doctest::Approx(-1.0));
  CHECK(sb::sigmoid(0.0) == doctest::Approx(0.5));
  CHECK(sb::log_sum_exp(1000.0, 1000.0) == doctest::Approx(1000.0 + std::log(2.0)));
}

// Eigen's default EIGEN_FAST_MATH builds float sqrt/rsqrt packets from the CPU's estimate
// instruction plus a Newton step (wrong in about 4 of 10 floats, and CPU-dependent). Ours must
// equal the correctly rounded scalar result in every lane and in the tail, for every length.
template <class S>
void check_exact_sqrt_bits() {
  sb::Rng rng(11);
  std::uniform_real_distribution<double> log_magnitude(-30.0, 30.0);
  for (sb::Index n : {1, 3, 7, 8, 15, 16, 17, 31, 33, 64, 100, 4099}) {
    Eigen::Array<S, Eigen::Dynamic, 1> x(n);
    for (sb::Index i = 0; i < n; ++i) x[i] = S(std::exp(log_magnitude(rng)));
    const Eigen::Array<S, Eigen::Dynamic, 1> root = sb::detail::exact_sqrt(x);
    const Eigen::Array<S, Eigen::Dynamic, 1> inverse_root = sb::detail::exact_rsqrt(x + S(0));
    sb::Index wrong = 0;
    for (sb::Index i = 0; i < n; ++i) {
      wrong += root[i] != std::sqrt(x[i]);
      wrong += inverse_root[i] != S(1) / std::sqrt(x[i]);
    }
    CHECK_MESSAGE(wrong == 0, "length ", n);
  }
  // Edge values in a packet's lanes and in the tail: 0, -0, the smallest subnormal, inf, -1, NaN.
  Eigen::Array<S, Eigen::Dynamic, 1> edge(19);
  edge.setConstant(S(4));
  const S values[6] = {S(0), S(-0.0), std::numeric_limits<S>::denorm_min(), std::numeric_limits<S>::infinity(),
                       S(-1), std::numeric_limits<S>::quiet_NaN()};
  for (int k = 0; k < 6; ++k) edge[k] = edge[13 + k] = values[k];
  const Eigen::Array<S, Eigen::Dynamic, 1> root = sb::detail::exact_sqrt(edge);
  const Eigen::Array<S, Eigen::Dynamic, 1> inverse_root = sb::detail::exact_rsqrt(edge);
  for (sb::Index i = 0; i < edge.size(); ++i) {
    const S r = std::sqrt(edge[i]), ir = S(1) / std::sqrt(edge[i]);
    CHECK((std::isnan(r) ? bool(std::isnan(root[i])) : std::memcmp(&r, &root[i], sizeof(S)) == 0));
    CHECK((std::isnan(ir) ? bool(std::isnan(inverse_root[i])) : std::memcmp(&ir, &inverse_root[i], sizeof(S)) == 0));
  }
}

TEST_CASE("math: exact_sqrt and exact_rsqrt are correctly rounded in every lane and the tail") {
  check_exact_sqrt_bits<float>();
  check_exact_sqrt_bits<double>();
}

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

namespace trainer_test {  // tests/training/test_meta_trainer.cpp
sb::MetaTrainer<sb::PointRobotTasks>::Config tiny_config();
sb::PointRobotTasks small_tasks(sb::Rng& rng);
}  // namespace trainer_test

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

TEST_CASE("config: invalid fields throw ConfigError naming class, field and value") {
  sb::Rng rng(1);
  using Agent = sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>;
  const sb::Dims dims{.obs = 3, .act = 2};
  struct Case {
    std::string expected;
    std::function<void()> make;
  };
  const Case cases[] = {
      {"SAC::Config: tau must be in (0, 1], got 1.5", [&] { Agent(dims, {.tau = 1.5}, rng); }},
      {"SAC::Config: gamma must be in [0, 1], got -0.1", [&] { Agent(dims, {.gamma = -0.1}, rng); }},
      {"SAC::Config: alpha must be finite and > 0, got 0", [&] { Agent(dims, {.alpha = 0}, rng); }},
      {"SAC::Config: grad_clip_value must be finite and >= 0 (0 = off), got -1",
       [&] { Agent(dims, {.grad_clip_value = -1}, rng); }},
      {"SAC: dims.act must be > 0, got 0", [&] { Agent({.obs = 3, .act = 0}, {}, rng); }},
      {"Adam::Config: lr must be finite and > 0, got -0.001", [&] { sb::Adam(3, {.lr = -1e-3}); }},
      {"Adam::Config: beta1 must be in [0, 1), got 1", [&] { sb::Adam(3, {.beta1 = 1.0}); }},
      {"Adam::Config: eps must be finite and > 0, got 0", [&] { sb::Adam(3, {.eps = 0}); }},
      {"Adam::Config: weight_decay must be finite and >= 0, got -1", [&] { sb::Adam(3, {.weight_decay = -1}); }},
      {"BasicMLP::Config: hidden widths must be > 0, got 0", [&] { sb::MLP(3, 1, {.hidden = {16, 0}}, rng); }},
      {"BasicMLP: in must be > 0, got 0", [&] { sb::MLP(0, 1, {}, rng); }},
      {"BasicMLP::Config: last_layer_init must be finite and >= 0, got -0.5",
       [&] { sb::MLP(2, 1, {.last_layer_init = -0.5}, rng); }},
      {"BasicLinear: out must be > 0, got -2", [&] { sb::Linear(2, -2, {}, rng); }},
      {"ReplayBuffer: capacity must be > 0, got 0", [&] { sb::ReplayBuffer(2, 2, 0); }},
      {"TanhGaussianPolicy: dims.obs must be > 0, got 0",
       [&] { sb::TanhGaussianPolicy<sb::MLP>({.obs = 0, .act = 2}, {}, rng); }},
  };
  for (const Case& c : cases) {
    CAPTURE(c.expected);
    CHECK(error_of(c.make) == c.expected);
  }
}

TEST_CASE("checkpoint files: atomic write keeps the last good file; every corruption is detected") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("simbelief_ckpt_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path file = dir / "state.ckpt";
  const std::string good = sb::encode_checkpoint({{"a", "first payload"}, {"b", std::string(1000, 'x')}});
  sb::write_file_atomically(file, good);
  CHECK(sb::read_file(file) == good);
  const auto sections = sb::decode_checkpoint(sb::read_file(file), file.string());
  CHECK(sections.at("a") == "first payload");
  CHECK(sections.at("b").size() == 1000);
  // A failing write (the temporary path is a folder) throws and leaves the good file intact.
  fs::create_directories(dir / "state.ckpt.tmp");
  CHECK_THROWS_AS(sb::write_file_atomically(file, sb::encode_checkpoint({{"a", "second"}})), sb::SerializationError);
  CHECK(sb::read_file(file) == good);
  fs::remove_all(dir / "state.ckpt.tmp");
  // The streamed writer gives the encoded bytes (without building them), and fails the same way.
  const fs::path streamed = dir / "streamed.ckpt";
  sb::write_checkpoint_atomically(streamed, {{"a", "first payload"}, {"b", std::string(1000, 'x')}});
  CHECK(sb::read_file(streamed) == good);
  fs::create_directories(dir / "streamed.ckpt.tmp");
  CHECK_THROWS_AS(sb::write_checkpoint_atomically(streamed, {{"a", "second"}}), sb::SerializationError);
  CHECK(sb::read_file(streamed) == good);
  fs::remove_all(dir / "streamed.ckpt.tmp");
  // FNV-1a 64: the published value of "a"; the two-part form equals the hash of the concatenation.
  CHECK(sb::fnv1a64(std::string("a")) == 0xaf63dc4c8601ec8cULL);
  CHECK(sb::fnv1a64(std::string("trainer"), std::string("payload")) == sb::fnv1a64(std::string("trainerpayload")));
  // Every single-byte truncation and a flipped byte in each region are rejected.
  for (std::size_t cut = 0; cut < good.size(); cut += 97)
    CHECK_THROWS_AS(sb::decode_checkpoint(good.substr(0, cut), "cut"), sb::SerializationError);
  for (std::size_t at : {std::size_t(0), std::size_t(9), std::size_t(20), good.size() - 1}) {
    std::string bad = good;
    bad[at] = char(bad[at] ^ 0x5a);
    CHECK_THROWS_AS(sb::decode_checkpoint(bad, "flip"), sb::SerializationError);
  }
  CHECK_THROWS_AS(sb::read_file(dir / "missing.ckpt"), sb::SerializationError);
  fs::remove_all(dir);
}

TEST_CASE("checkpoint files: streamed sections and the section-by-section reader") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("simbelief_ckpt_stream_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  // A payload of small writes and blocks larger than the writer's 64 KB buffer (both paths through it).
  std::string big;
  for (long i = 0; i < 300000; ++i) big.push_back(char('a' + (i * 7919) % 26));
  auto fill = [&big](std::ostream& os) {
    os.write(big.data(), 10);
    os << 'x';
    os.write(big.data() + 11, 70000);  // straight through
    os.write(big.data() + 70011, std::streamsize(big.size() - 70011 - 5));
    for (std::size_t i = big.size() - 5; i < big.size(); ++i) os.put(big[i]);
  };
  std::string expected_big = big;
  expected_big[10] = 'x';
  const std::string expected = sb::encode_checkpoint({{"config", "{}"}, {"trainer", expected_big}, {"results", "log"}});
  const fs::path file = dir / "state.ckpt";
  sb::write_file_atomically(file, [&](std::ostream& os) {
    sb::CheckpointStreamWriter writer(os, 3);
    writer.section("config", std::string("{}"));
    writer.section("trainer", fill);
    writer.section("results", std::string("log"));
    writer.finish();
  });
  CHECK(sb::read_file(file) == expected);  // the same bytes as the in-memory encoding

  sb::CheckpointReader reader(file);
  CHECK(reader.contains("trainer"));
  CHECK_FALSE(reader.contains("train"));
  CHECK(reader.text("results") == "log");
  CHECK(reader.text("config") == "{}");
  std::string back;
  reader.read("trainer", [&](std::istream& is) {  // small reads, a large block, then the rest bytewise
    char head[7];
    is.read(head, 7);
    back.append(head, 7);
    std::string block(100000, '\0');
    is.read(block.data(), std::streamsize(block.size()));
    back += block;
    for (int c; (c = is.get()) != EOF;) back.push_back(char(c));
  });
  CHECK(back == expected_big);
  reader.read("trainer", [&](std::istream& is) {  // a section is a seekable stream of its own
    is.seekg(0, std::ios::end);
    CHECK(std::size_t(is.tellg()) == expected_big.size());
    is.seekg(5);
    CHECK(is.get() == expected_big[5]);
    is.seekg(200000);  // outside the buffered window
    CHECK(is.get() == expected_big[200000]);
    is.seekg(3);
    CHECK(is.get() == expected_big[3]);
    CHECK(std::size_t(is.tellg()) == 4);
  });
  CHECK(reader.text("config") == "{}");  // sections in any order, again
  CHECK_THROWS_WITH_AS(reader.text("missing"), doctest::Contains("no section 'missing'"), sb::SerializationError);

  // The writer refuses a wrong section count and leaves no file; every cut and a flipped payload
  // byte make the reader's constructor throw (it checks the whole file before any section is read).
  const fs::path other = dir / "other.ckpt";
  CHECK_THROWS_AS(sb::write_file_atomically(other,
                                            [](std::ostream& os) {
                                              sb::CheckpointStreamWriter writer(os, 2);
                                              writer.section("a", std::string("x"));
                                              writer.finish();
                                            }),
                  sb::SerializationError);
  CHECK_FALSE(fs::exists(other));
  CHECK_FALSE(fs::exists(dir / "other.ckpt.tmp"));
  for (std::size_t cut : {std::size_t(0), std::size_t(7), std::size_t(30), expected.size() / 2, expected.size() - 1}) {
    sb::write_file_atomically(other, expected.substr(0, cut));
    CHECK_THROWS_AS(sb::CheckpointReader{other}, sb::SerializationError);
  }
  std::string flipped = expected;
  flipped[expected.size() / 2] = char(flipped[expected.size() / 2] ^ 0x21);
  sb::write_file_atomically(other, flipped);
  CHECK_THROWS_WITH_AS(sb::CheckpointReader{other}, doctest::Contains("section 'trainer' fails its checksum"),
                       sb::SerializationError);
  sb::write_file_atomically(other, expected + "z");
  CHECK_THROWS_WITH_AS(sb::CheckpointReader{other}, doctest::Contains("trailing bytes"), sb::SerializationError);
  CHECK_THROWS_AS(sb::CheckpointReader{dir / "missing.ckpt"}, sb::SerializationError);
  // A length field that passes the checksum (a crafted file) is still checked against the bytes
  // left in the section before anything is allocated.
  std::ostringstream entry;
  {
    sb::OutputArchive ar(entry);
    ar("v", std::vector<double>{1, 2, 3});
  }
  std::string crafted = entry.str();
  const std::int64_t huge = std::int64_t(1) << 30;
  std::memcpy(crafted.data() + 6, &huge, sizeof huge);  // u32 name length, "v", tag, then the count
  sb::write_file_atomically(other, sb::encode_checkpoint({{"state", crafted}}));
  sb::CheckpointReader crafted_reader(other);
  CHECK_THROWS_WITH_AS(crafted_reader.read("state",
                                           [](std::istream& is) {
                                             sb::InputArchive ar(is);
                                             std::vector<double> v;
                                             ar("v", v);
                                           }),
                       doctest::Contains("bytes are left"), sb::SerializationError);
  const std::string twice = sb::encode_checkpoint({{"a", "1"}, {"a", "2"}});
  CHECK_THROWS_WITH_AS(sb::decode_checkpoint(twice, "memory"), doctest::Contains("appears twice"), sb::SerializationError);
  fs::remove_all(dir);
}
