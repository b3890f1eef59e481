// SPDX-License-Identifier: MIT
// rl/task_replay.hpp: TaskReplay (one transition ring per train task) and MetaEpisodeBuffer (a FIFO
// of whole meta-episodes per task for the VAE). Every stored row encodes its (task, index), so each
// test names exactly which rows a batch must hold; the expected draw positions come from a copy of
// the generator (uniform_index, one draw per sampled row, tasks in the listed order).
#include <doctest/doctest.h>
#include <simbelief/core/random.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/rl/task_replay.hpp>

#include <algorithm>
#include <cstdint>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace sb = simbelief;

namespace task_replay_test {
// Row `index` of task `task`: obs (task, index), action index + 0.5, reward 100 task + index,
// next_obs (task, index + 1), terminal on every third row.
void add_row(sb::TaskReplay<float>& replay, sb::Index task, sb::Index index) {
  const Eigen::Vector2d obs(static_cast<double>(task), static_cast<double>(index));
  const Eigen::Vector2d next_obs(static_cast<double>(task), static_cast<double>(index + 1));
  Eigen::Matrix<double, 1, 1> action;
  action << double(index) + 0.5;
  replay.task(task).add(obs, action, 100.0 * double(task) + double(index), next_obs, index % 3 == 0);
}

// Whether column `c` of `batch` is exactly row `index` of task `task` (all five fields).
bool holds_row(const sb::Batch<float>& batch, sb::Index c, sb::Index task, sb::Index index) {
  return batch.obs(0, c) == float(task) && batch.obs(1, c) == float(index) &&
         batch.action(0, c) == float(index) + 0.5f && batch.reward(0, c) == float(100 * task + index) &&
         batch.next_obs(0, c) == float(task) && batch.next_obs(1, c) == float(index + 1) &&
         batch.terminal(0, c) == (index % 3 == 0 ? 1.0f : 0.0f);
}

// Meta-episode `episode` of task `task` with T steps: action 1000 task + 10 episode + t,
// next_obs (task, episode), reward 100 episode + t.
struct MetaEpisode {
  sb::Matrix<float> actions, next_obs, rewards;
};
MetaEpisode meta_episode(sb::Index task, sb::Index episode, sb::Index steps) {
  MetaEpisode e{sb::Matrix<float>(1, steps), sb::Matrix<float>(2, steps), sb::Matrix<float>(1, steps)};
  for (sb::Index t = 0; t < steps; ++t) {
    e.actions(0, t) = float(1000 * task + 10 * episode + t);
    e.next_obs(0, t) = float(task);
    e.next_obs(1, t) = float(episode);
    e.rewards(0, t) = float(100 * episode + t);
  }
  return e;
}
void add_episode(sb::MetaEpisodeBuffer<float>& buffer, sb::Index task, sb::Index episode) {
  const MetaEpisode e = meta_episode(task, episode, buffer.steps());
  buffer.add(task, e.actions, e.next_obs, e.rewards);
}

// Whether sequence `s` of `batch` is exactly meta-episode `episode` of task `task`, at every step.
bool holds_episode(const sb::SequenceBatch<float>& batch, sb::Index s, sb::Index task, sb::Index episode) {
  const MetaEpisode e = meta_episode(task, episode, batch.steps);
  for (sb::Index t = 0; t < batch.steps; ++t) {
    const sb::Index c = t * batch.sequences + s;  // step-major columns
    if (batch.actions.col(c) != e.actions.col(t) || batch.next_obs.col(c) != e.next_obs.col(t) ||
        batch.rewards(0, c) != e.rewards(0, t))
      return false;
  }
  return true;
}

template <class T>
std::string archived(const char* name, T& value) {
  std::stringstream ss;
  sb::OutputArchive out(ss);
  out(name, value);
  return ss.str();
}
template <class T>
void restore(const std::string& bytes, const char* name, T& value) {
  std::stringstream in(bytes);
  sb::InputArchive ar(in);
  ar(name, value);
}
}  // namespace task_replay_test

using namespace task_replay_test;

TEST_CASE("TaskReplay: a batch is per_task draws from each listed task, task-major, in draw order") {
  sb::TaskReplay<float> replay(4, 2, 1, 50);
  for (sb::Index task = 0; task < 4; ++task)
    for (sb::Index i = 0; i < 10 + task; ++i) add_row(replay, task, i);
  add_row(replay, 1, 0);  // task 1 now 12 rows; sizes 10, 12, 12, 13
  CHECK(replay.num_tasks() == 4);
  CHECK(replay.size() == 10 + 12 + 12 + 13);
  const std::vector<sb::Index> tasks{2, 0, 2, 3};  // a task may be listed twice
  const sb::Index per_task = 6;
  sb::Rng rng(17), expected_rng(17);
  sb::Batch<float> batch;
  replay.sample(tasks, per_task, rng, batch);
  REQUIRE(batch.size() == 24);
  for (std::size_t m = 0; m < tasks.size(); ++m)
    for (sb::Index k = 0; k < per_task; ++k) {
      const sb::Index column = sb::Index(m) * per_task + k;
      const auto index = sb::Index(sb::uniform_index(expected_rng, std::uint64_t(replay.task(tasks[m]).size())));
      CAPTURE(column);
      CHECK(holds_row(batch, column, tasks[m], index));
    }
  CHECK(rng() == expected_rng());  // exactly one draw per row
  for (sb::Index c = 0; c < batch.size(); ++c) CHECK(batch.obs(0, c) != 1.0f);  // task 1 was not asked for

  // A task holding a single row gives that row in every column of its block.
  sb::TaskReplay<float> single(2, 2, 1, 8);
  add_row(single, 1, 5);
  add_row(single, 0, 0);
  add_row(single, 0, 1);
  single.sample({1}, 7, rng, batch);
  REQUIRE(batch.size() == 7);
  for (sb::Index c = 0; c < 7; ++c) CHECK(holds_row(batch, c, 1, 5));
}

TEST_CASE("TaskReplay: a full task buffer overwrites its oldest rows in order; sizes saturate") {
  sb::TaskReplay<float> replay(2, 2, 1, 5);
  for (sb::Index i = 0; i < 12; ++i) add_row(replay, 0, i);
  for (sb::Index i = 0; i < 3; ++i) add_row(replay, 1, i);
  CHECK(replay.task(0).size() == 5);
  CHECK(replay.task(0).capacity() == 5);
  CHECK(replay.task(0).allocated_rows() == 5);  // growth stops at the capacity
  CHECK(replay.task(1).size() == 3);
  CHECK(replay.size() == 8);
  // Rows 0-4 filled slots 0-4, rows 5-9 overwrote them, rows 10 and 11 overwrote slots 0 and 1.
  auto check_slots = [&](const std::vector<sb::Index>& slot_rows) {
    sb::Rng rng(3), expected_rng(3);
    sb::Batch<float> batch;
    replay.sample({0}, 200, rng, batch);
    std::set<sb::Index> seen;
    for (sb::Index c = 0; c < 200; ++c) {
      const auto slot = std::size_t(sb::uniform_index(expected_rng, 5));
      CHECK(holds_row(batch, c, 0, slot_rows[slot]));
      seen.insert(slot_rows[slot]);
    }
    CHECK(seen.size() == 5);  // every slot drawn at least once
  };
  check_slots({10, 11, 7, 8, 9});
  add_row(replay, 0, 12);  // the next oldest, row 7 in slot 2, goes
  check_slots({10, 11, 12, 8, 9});
  CHECK(replay.task(0).size() == 5);
  CHECK(replay.task(1).size() == 3);  // the other task's ring is its own
}

TEST_CASE("TaskReplay: storage grows on demand up to the capacity without losing a row") {
  sb::TaskReplay<float> replay(1, 2, 1, 3000);
  CHECK(replay.task(0).allocated_rows() == 0);  // nothing reserved up front
  std::vector<sb::Index> allocated_after;
  for (sb::Index i = 0; i < 3000; ++i) {
    add_row(replay, 0, i);
    if (i == 0 || i == 1023 || i == 1024 || i == 2047 || i == 2048 || i == 2999)
      allocated_after.push_back(replay.task(0).allocated_rows());
  }
  // 1024 rows first, then doubling, capped at the capacity.
  CHECK(allocated_after == std::vector<sb::Index>{1024, 1024, 2048, 2048, 3000, 3000});
  CHECK(replay.task(0).size() == 3000);
  // Nothing wrapped, so slot i holds row i: every draw must give back the row of its slot, and all
  // 3000 rows (those copied by both growth steps included) must be drawn.
  sb::Rng rng(8), expected_rng(8);
  sb::Batch<float> batch;
  replay.sample({0}, 60000, rng, batch);
  std::vector<bool> seen(3000, false);
  sb::Index wrong = 0;
  for (sb::Index c = 0; c < batch.size(); ++c) {
    const auto slot = sb::Index(sb::uniform_index(expected_rng, 3000));
    wrong += !holds_row(batch, c, 0, slot);
    seen[std::size_t(slot)] = true;
  }
  CHECK(wrong == 0);
  CHECK(std::count(seen.begin(), seen.end(), true) == 3000);
  add_row(replay, 0, 3000);  // wraps into slot 0 without growing
  CHECK(replay.task(0).allocated_rows() == 3000);
  CHECK(replay.task(0).size() == 3000);
}

TEST_CASE("TaskReplay: serialisation restores every task's rows, ring position and allocation") {
  sb::TaskReplay<float> replay(3, 2, 1, 5);
  for (sb::Index i = 0; i < 7; ++i) add_row(replay, 0, i);  // wrapped: next slot is 2
  for (sb::Index i = 0; i < 3; ++i) add_row(replay, 2, i);  // task 1 stays empty
  const std::string bytes = archived("replay", replay);
  sb::TaskReplay<float> restored(3, 2, 1, 5);
  add_row(restored, 1, 99);  // overwritten by the empty stored task
  restore(bytes, "replay", restored);
  for (sb::Index task = 0; task < 3; ++task) {
    CAPTURE(task);
    CHECK(restored.task(task).size() == replay.task(task).size());
    CHECK(restored.task(task).allocated_rows() == replay.task(task).allocated_rows());
  }
  CHECK(restored.task(1).size() == 0);
  // The ring position too: the next row lands in the same slot in both (slot 2, over row 2).
  add_row(replay, 0, 7);
  add_row(restored, 0, 7);
  sb::Rng a(5), b(5);
  sb::Batch<float> original_batch, restored_batch;
  replay.sample({0, 2}, 100, a, original_batch);
  restored.sample({0, 2}, 100, b, restored_batch);
  CHECK(restored_batch.obs == original_batch.obs);
  CHECK(restored_batch.action == original_batch.action);
  CHECK(restored_batch.reward == original_batch.reward);
  CHECK(restored_batch.next_obs == original_batch.next_obs);
  CHECK(restored_batch.terminal == original_batch.terminal);
  std::set<float> task0_rows;
  for (sb::Index c = 0; c < 100; ++c) task0_rows.insert(restored_batch.obs(1, c));
  CHECK(task0_rows == std::set<float>{3, 4, 5, 6, 7});  // rows 0-2 are gone, 7 replaced 2
  // A replay with another observation size refuses the entry.
  sb::TaskReplay<float> wider(3, 3, 1, 5);
  CHECK_THROWS_AS(restore(bytes, "replay", wider), sb::SerializationError);
}

TEST_CASE("MetaEpisodeBuffer: a FIFO of floor(C / T) meta-episodes per task, sampled step-major") {
  // T = 4 steps and C = 14 rows hold floor(14 / 4) = 3 meta-episodes per task.
  sb::MetaEpisodeBuffer<float> buffer(2, 2, 1, 4, 14);
  CHECK(buffer.capacity_episodes() == 3);
  CHECK(buffer.steps() == 4);
  for (sb::Index e = 0; e < 2; ++e) add_episode(buffer, 0, e);
  CHECK(buffer.episodes(0) == 2);
  for (sb::Index e = 2; e < 5; ++e) add_episode(buffer, 0, e);
  add_episode(buffer, 1, 0);
  CHECK(buffer.episodes(0) == 3);  // saturated
  CHECK(buffer.episodes(1) == 1);
  // Episodes 0-2 filled slots 0-2; 3 and 4 replaced the oldest (0, then 1): slots hold 3, 4, 2.
  const std::vector<sb::Index> slot_episodes{3, 4, 2};
  sb::Rng rng(21), expected_rng(21);
  sb::SequenceBatch<float> batch;
  buffer.sample({1, 0}, 30, rng, batch);
  REQUIRE(batch.sequences == 60);
  REQUIRE(batch.steps == 4);
  REQUIRE(batch.actions.cols() == 240);
  std::set<sb::Index> seen;
  for (sb::Index s = 0; s < 30; ++s) {
    CAPTURE(s);
    CHECK(sb::uniform_index(expected_rng, 1) == std::uint64_t(0));  // task 1's only episode, still one draw each
    CHECK(holds_episode(batch, s, 1, 0));
  }
  for (sb::Index s = 30; s < 60; ++s) {
    CAPTURE(s);
    const sb::Index episode = slot_episodes[std::size_t(sb::uniform_index(expected_rng, 3))];
    CHECK(holds_episode(batch, s, 0, episode));
    seen.insert(episode);
  }
  CHECK(seen == std::set<sb::Index>{2, 3, 4});
  CHECK(rng() == expected_rng());
  add_episode(buffer, 0, 5);  // replaces episode 2, the oldest left
  buffer.sample({0}, 40, rng, batch);
  seen.clear();
  for (sb::Index s = 0; s < 40; ++s)
    for (sb::Index episode : {3, 4, 5})
      if (holds_episode(batch, s, 0, episode)) seen.insert(episode);
  CHECK(seen == std::set<sb::Index>{3, 4, 5});
  CHECK(buffer.episodes(0) == 3);

  CHECK_THROWS_WITH_AS(sb::MetaEpisodeBuffer<float>(1, 2, 1, 4, 3),
                       "MetaEpisodeBuffer: capacity_rows must hold at least one meta-episode, got 3", sb::ConfigError);
}

TEST_CASE("MetaEpisodeBuffer: serialisation restores the episodes and the FIFO position") {
  sb::MetaEpisodeBuffer<float> buffer(2, 2, 1, 4, 12);  // 3 episodes per task
  for (sb::Index e = 0; e < 4; ++e) add_episode(buffer, 0, e);  // wrapped once: slots hold 3, 1, 2
  add_episode(buffer, 1, 0);
  const std::string bytes = archived("vae", buffer);
  sb::MetaEpisodeBuffer<float> restored(2, 2, 1, 4, 12);
  restore(bytes, "vae", restored);
  CHECK(restored.episodes(0) == 3);
  CHECK(restored.episodes(1) == 1);
  add_episode(buffer, 0, 4);  // both replace episode 1 (slot 1) if the position came back
  add_episode(restored, 0, 4);
  sb::Rng a(9), b(9);
  sb::SequenceBatch<float> original_batch, restored_batch;
  buffer.sample({0, 1}, 25, a, original_batch);
  restored.sample({0, 1}, 25, b, restored_batch);
  CHECK(restored_batch.actions == original_batch.actions);
  CHECK(restored_batch.next_obs == original_batch.next_obs);
  CHECK(restored_batch.rewards == original_batch.rewards);
  std::set<sb::Index> seen;
  for (sb::Index s = 0; s < 25; ++s)
    for (sb::Index episode = 0; episode < 5; ++episode)
      if (holds_episode(restored_batch, s, 0, episode)) seen.insert(episode);
  CHECK(seen == std::set<sb::Index>{2, 3, 4});
}
