// SPDX-License-Identifier: MIT
// libFuzzer target for the checkpoint loader (built with SIMBELIEF_BUILD_FUZZERS=ON and clang).
//
// Each input is tried twice:
//  1. as is: the loader must refuse it (or accept it) without crashing; random bytes rarely
//     get past the magic number and the per-section FNV-1a checksums;
//  2. with every section checksum recomputed (the layout is walked as far as it parses), so that
//     mutations inside the payloads reach the archive readers and the full deserialization of a real
//     MetaTrainer: names, tags, shapes, length fields and the trainer's own consistency checks.
// The load takes the examples' path (CheckpointReader: the container scanned, then the trainer
// section read through its own seekable window). A load may only end in SerializationError; any
// other exception, a crash, an overflow or an allocation beyond the input's size is a finding. A
// state that loads must also be usable: one training iteration runs on it.
//
// A custom mutator alternates libFuzzer's own mutations with structure-aware ones: it walks the
// sections' archive entries and overwrites an integer field (a counter, a matrix shape, a vector
// length) with an interesting value (0, -1, 2^32, 10^12, INT64_MAX, the old value +-1, ...), which
// byte-level mutation alone almost never produces at the right offset.
//
// Seed corpus: with SIMBELIEF_FUZZ_SEED_DIR set, the target writes a valid checkpoint of its
// trainer (the example's section layout) into that folder before fuzzing starts.
#include <simbelief/core/checkpoint.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/env/point_robot.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {
namespace sb = simbelief;
using Trainer = sb::MetaTrainer<sb::PointRobotTasks>;

Trainer::Config fuzz_config() {
  Trainer::Config c;
  c.learner.vae.encoder = {.hidden_dim = 8, .latent_dim = 2, .action_embedding = 2, .state_embedding = 4, .reward_embedding = 2};
  c.learner.vae.decoder = {.state_embedding = 4, .hidden = {8}};
  c.learner.dynamics.reward = {.hidden = {8}};
  c.learner.dynamics.transition = {.hidden = {8}, .output_activation = sb::Activation::relu};
  c.learner.dynamics.inverse = {.hidden = {8}};
  c.learner.dynamics.action_embedding = 0;
  c.learner.dynamics.latent_state_dim = 4;
  c.learner.dynamics.transition_width = 8;
  c.learner.latent_belief_hidden = {8};
  c.learner.belief.offset_hidden = {8};
  c.agent.policy.net = {.hidden = {8}};
  c.agent.critic.net = {.hidden = {8}};
  c.wrapper.episodes_per_task = 1;
  c.iterations = 1 << 30;  // a loaded state can always take one more iteration
  c.initial_rollouts = 1;
  c.tasks_per_iteration = 1;
  c.rollouts_per_task = 1;
  c.rl_updates_per_iteration = 1;
  c.vae_updates_per_iteration = 1;
  c.meta_batch = 2;
  c.batch_per_task = 4;
  c.policy_buffer_capacity = 512;
  c.vae_buffer_capacity = 512;
  return c;
}

struct Prototype {
  sb::Rng rng{1234};
  sb::PointRobotTasks tasks{{.num_tasks = 4, .num_train = 3, .num_eval = 1, .env = {.episode_length = 8}}, rng};
  Trainer trainer{tasks, fuzz_config(), rng};
  Prototype() { trainer.step(rng); }  // buffers and optimizer moments filled
};

Prototype& prototype() {
  static Prototype p;
  return p;
}

// A checkpoint in the example's layout (examples/common/meta_run.hpp): config, trainer, results.
std::string valid_checkpoint() {
  Prototype& p = prototype();
  std::stringstream state, results;
  sb::OutputArchive ar(state), log(results);
  ar("trainer", p.trainer);
  ar("rng", p.rng);
  ar("eval_rng", p.rng);
  log("csv", std::vector<std::uint8_t>{'i', 't', '\n'});
  log("elapsed", 1.5);
  return sb::encode_checkpoint({{"config", "{\"seed\": 1}"}, {"trainer", state.str()}, {"results", results.str()}});
}

// Recomputes the FNV-1a checksum of every section that lies inside `bytes`.
std::string with_checksums_fixed(std::string bytes) {
  std::size_t pos = 16;  // magic, version, section count
  if (bytes.size() < pos) return bytes;
  std::uint32_t count = 0;
  std::memcpy(&count, bytes.data() + 12, 4);
  for (std::uint32_t i = 0; i < count && i < 64; ++i) {
    std::uint32_t len = 0;
    if (bytes.size() - pos < 4) break;
    std::memcpy(&len, bytes.data() + pos, 4);
    pos += 4;
    if (bytes.size() - pos < std::uint64_t(len) + 16) break;
    const std::string name = bytes.substr(pos, len);
    pos += len;
    std::uint64_t size = 0;
    std::memcpy(&size, bytes.data() + pos, 8);
    if (size > bytes.size() - pos - 16) break;
    const std::uint64_t sum = sb::fnv1a64(name + bytes.substr(pos + 16, std::size_t(size)));
    std::memcpy(bytes.data() + pos + 8, &sum, 8);
    pos += 16 + std::size_t(size);
  }
  return bytes;
}

// Offsets of the 8-byte integer fields (scalars, matrix shapes, vector lengths) of the archive
// entries in bytes [pos, end) (core/serialization.hpp's layout; stops at the first unparsable entry).
void archive_fields(const std::string& s, std::size_t pos, std::size_t end, std::vector<std::size_t>& out) {
  auto i64 = [&](std::size_t at) {
    std::int64_t v = 0;
    std::memcpy(&v, s.data() + at, 8);
    return v;
  };
  while (end - pos >= 5 && out.size() < 100000) {
    std::uint32_t len = 0;
    std::memcpy(&len, s.data() + pos, 4);
    if (len > 4096 || end - pos - 4 < std::size_t(len) + 1) return;
    pos += 4 + len;
    const int tag = static_cast<unsigned char>(s[pos++]);
    std::uint64_t skip = 0;
    switch (tag) {
      case 1: case 2: if (end - pos < 8) return; out.push_back(pos); skip = 8; break;  // i64, u64
      case 3: skip = 4; break;
      case 4: skip = 8; break;
      case 5: skip = 1; break;
      case 6: case 7: {  // matrix: rows, cols, data
        if (end - pos < 16) return;
        out.push_back(pos);
        out.push_back(pos + 8);
        const std::int64_t r = i64(pos), c = i64(pos + 8);
        if (r < 0 || c < 0 || r > (1 << 24) || c > (1 << 24)) return;
        skip = 16 + std::uint64_t(r) * std::uint64_t(c) * (tag == 6 ? 4 : 8);
        break;
      }
      case 8: case 9: case 11: {  // vectors: length, data
        if (end - pos < 8) return;
        out.push_back(pos);
        const std::int64_t n = i64(pos);
        if (n < 0 || n > (1 << 26)) return;
        skip = 8 + std::uint64_t(n) * (tag == 11 ? 1 : 8);
        break;
      }
      case 10: break;  // object: its entries follow
      default: return;
    }
    if (skip > end - pos) return;
    pos += std::size_t(skip);
  }
}

// Integer fields of every section payload of a checkpoint.
std::vector<std::size_t> integer_fields(const std::string& bytes) {
  std::vector<std::size_t> fields;
  std::size_t pos = 16;
  if (bytes.size() < pos) return fields;
  std::uint32_t count = 0;
  std::memcpy(&count, bytes.data() + 12, 4);
  for (std::uint32_t i = 0; i < count && i < 64; ++i) {
    std::uint32_t len = 0;
    if (bytes.size() - pos < 4) break;
    std::memcpy(&len, bytes.data() + pos, 4);
    pos += 4;
    if (bytes.size() - pos < std::uint64_t(len) + 16) break;
    pos += len;
    std::uint64_t size = 0;
    std::memcpy(&size, bytes.data() + pos, 8);
    if (size > bytes.size() - pos - 16) break;
    archive_fields(bytes, pos + 16, pos + 16 + std::size_t(size), fields);
    pos += 16 + std::size_t(size);
  }
  return fields;
}

void load(const std::string& bytes) {
  // The examples' path (CheckpointReader): the container checked as it streams past, then the
  // trainer section read through its own seekable window on the same bytes.
  sb::detail::MemoryInputBuffer source(bytes.data(), bytes.size());
  std::vector<sb::detail::CheckpointSection> sections;
  try {
    sections = sb::detail::scan_checkpoint(source, bytes.size(), "fuzz input");
  } catch (const sb::SerializationError&) {
    return;
  }
  const sb::detail::CheckpointSection* trainer_section = sb::detail::find_section(sections, "trainer");
  if (trainer_section == nullptr) return;
  // One real MetaTrainer of the checkpoint's shapes serves every input: a successful load overwrites
  // every serialized member, and a failed one is never used.
  static Trainer trainer = [] {
    sb::Rng init{99};
    return Trainer(prototype().tasks, fuzz_config(), init);
  }();
  sb::Rng rng{99}, eval_rng;
  try {
    sb::detail::SectionInputBuffer section(&source, trainer_section->offset, trainer_section->size);
    std::istream state(&section);
    sb::InputArchive ar(state);
    ar("trainer", trainer);
    ar("rng", rng);
    ar("eval_rng", eval_rng);
  } catch (const sb::SerializationError&) {
    return;
  }
  // The state loaded: it must be usable (buffers, task draw and counters consistent). Weights are
  // any floats, so acting may produce a non-finite action, which the BAMDP wrapper refuses with
  // std::invalid_argument: a clear error, not a loader fault.
  try {
    trainer.step(rng);
  } catch (const std::invalid_argument&) {
  }
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("SIMBELIEF_FUZZ_SEED_DIR")) {
    std::filesystem::create_directories(dir);
    sb::write_file_atomically(std::filesystem::path(dir) / "valid_checkpoint.bin", valid_checkpoint());
  }
  return 0;
}

extern "C" std::size_t LLVMFuzzerMutate(std::uint8_t* data, std::size_t size, std::size_t max_size);

extern "C" std::size_t LLVMFuzzerCustomMutator(std::uint8_t* data, std::size_t size, std::size_t max_size,
                                               unsigned int seed) {
  std::minstd_rand r(seed);
  if (r() % 2 == 0) return LLVMFuzzerMutate(data, size, max_size);
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const std::vector<std::size_t> fields = integer_fields(bytes);
  if (fields.empty()) return LLVMFuzzerMutate(data, size, max_size);
  const std::size_t at = fields[r() % fields.size()];
  std::int64_t old = 0;
  std::memcpy(&old, data + at, 8);
  auto wrap = [](std::uint64_t u) { return static_cast<std::int64_t>(u); };  // no signed overflow here
  const std::uint64_t u = static_cast<std::uint64_t>(old);
  const std::int64_t values[] = {0, 1, -1, 2, 3, wrap(u + 1), wrap(u - 1), wrap(u * 2), std::int64_t(1) << 31,
                                 std::int64_t(1) << 32, 1000000000000, (std::int64_t(1) << 40) - 1,
                                 std::int64_t(1) << 62, std::numeric_limits<std::int64_t>::max(),
                                 std::numeric_limits<std::int64_t>::min()};
  const std::int64_t v = values[r() % (sizeof values / sizeof values[0])];
  std::memcpy(data + at, &v, 8);
  return size;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  load(bytes);
  load(with_checksums_fixed(bytes));
  return 0;
}
