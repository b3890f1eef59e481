// SPDX-License-Identifier: MIT
/// @file
/// @brief Per-task buffers of meta-RL (docs/algorithm.md §5.2): TaskReplay (transition buffers, one per train
/// task) and MetaEpisodeBuffer (FIFOs of whole meta-episodes for the VAE).
#pragma once
#include <simbelief/core/batch.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/rl/replay_buffer.hpp>

#include <vector>

namespace simbelief {

/// One transition buffer per task; a batch is `per_task` uniform samples (with replacement) from
/// each listed task, laid out task-major (columns [m * per_task, (m + 1) * per_task) are task m).
/// @tparam S storage scalar
template <class S>
class TaskReplay {
 public:
  TaskReplay(Index num_tasks, Index obs_dim, Index act_dim, Index capacity_per_task) {
    detail::require(num_tasks > 0, "TaskReplay", "num_tasks", "must be > 0", num_tasks);
    buffers_.reserve(std::size_t(num_tasks));
    for (Index i = 0; i < num_tasks; ++i) buffers_.emplace_back(obs_dim, act_dim, capacity_per_task);
  }
  BasicReplayBuffer<S>& task(Index i) { return buffers_[std::size_t(i)]; }
  const BasicReplayBuffer<S>& task(Index i) const { return buffers_[std::size_t(i)]; }
  Index num_tasks() const { return Index(buffers_.size()); }
  /// Rows stored over all tasks.
  Index size() const {
    Index n = 0;
    for (const auto& b : buffers_) n += b.size();
    return n;
  }

  void sample(const std::vector<Index>& tasks, Index per_task, Rng& rng, Batch<S>& batch) const {
    const auto& first = buffers_.front();
    batch.resize(first.obs_dim(), first.act_dim(), Index(tasks.size()) * per_task);
    for (std::size_t m = 0; m < tasks.size(); ++m)
      buffers_[std::size_t(tasks[m])].sample_into(per_task, rng, batch, Index(m) * per_task);
  }

  template <class Archive>
  void serialize(Archive& ar) {
    for (std::size_t i = 0; i < buffers_.size(); ++i) ar(("task" + std::to_string(i)).c_str(), buffers_[i]);
  }

 private:
  std::vector<BasicReplayBuffer<S>> buffers_;
};

/// Whole meta-episodes (T steps of a, o', r) per task, kept as a FIFO of the last
/// floor(capacity_rows / T) episodes (the reference's VAE buffer wraps exactly like this, B12).
/// Episode storage is allocated as episodes arrive.
/// @tparam S storage scalar
template <class S>
class MetaEpisodeBuffer {
 public:
  MetaEpisodeBuffer(Index num_tasks, Index obs_dim, Index act_dim, Index steps, Index capacity_rows)
      : obs_dim_(obs_dim), act_dim_(act_dim), steps_(steps), capacity_(capacity_rows / steps) {
    detail::require(num_tasks > 0, "MetaEpisodeBuffer", "num_tasks", "must be > 0", num_tasks);
    detail::require(steps > 0, "MetaEpisodeBuffer", "steps", "must be > 0", steps);
    detail::require(capacity_ > 0, "MetaEpisodeBuffer", "capacity_rows", "must hold at least one meta-episode",
                    capacity_rows);
    tasks_.resize(std::size_t(num_tasks));
  }

  /// Stores one meta-episode: actions (d_a x T), next observations (d_o x T), rewards (1 x T).
  void add(Index task, ConstMatrixRef<S> actions, ConstMatrixRef<S> next_obs, ConstMatrixRef<S> rewards) {
    auto& t = tasks_[std::size_t(task)];
    if (Index(t.episodes.size()) < capacity_) {
      t.episodes.push_back({actions, next_obs, rewards});
    } else {
      Episode& e = t.episodes[std::size_t(t.next)];
      e.actions = actions;
      e.next_obs = next_obs;
      e.rewards = rewards;
    }
    t.next = (t.next + 1) % capacity_;
  }

  Index episodes(Index task) const { return Index(tasks_[std::size_t(task)].episodes.size()); }
  Index capacity_episodes() const { return capacity_; }
  Index steps() const { return steps_; }

  /// `per_task` episodes drawn uniformly with replacement from each listed task, as a
  /// SequenceBatch (column t * S + s is step t of sequence s; sequences task-major).
  void sample(const std::vector<Index>& tasks, Index per_task, Rng& rng, SequenceBatch<S>& batch) const {
    const Index sequences = Index(tasks.size()) * per_task;
    batch.resize({.obs = obs_dim_, .act = act_dim_}, steps_, sequences);
    Index s = 0;
    for (Index task : tasks) {
      const auto& eps = tasks_[std::size_t(task)].episodes;
      SIMBELIEF_ASSERT(!eps.empty(), "MetaEpisodeBuffer::sample: task has no episode");
      for (Index k = 0; k < per_task; ++k, ++s) {
        const Episode& e = eps[std::size_t(uniform_index(rng, eps.size()))];
        for (Index t = 0; t < steps_; ++t) {
          batch.actions.col(t * sequences + s) = e.actions.col(t);
          batch.next_obs.col(t * sequences + s) = e.next_obs.col(t);
          batch.rewards(0, t * sequences + s) = e.rewards(0, t);
        }
      }
    }
  }

  template <class Archive>
  void serialize(Archive& ar) {
    for (std::size_t i = 0; i < tasks_.size(); ++i) {
      auto& t = tasks_[i];
      const std::string p = "task" + std::to_string(i);
      std::int64_t count = std::int64_t(t.episodes.size());
      Index next = t.next;
      ar((p + "_count").c_str(), count);
      ar((p + "_next").c_str(), next);
      // Checked before anything is resized: a reader must never allocate for a corrupt count.
      if (count < 0 || count > capacity_ || next < 0 || next >= capacity_)
        throw SerializationError("MetaEpisodeBuffer: " + p + " has an inconsistent count " + std::to_string(count) +
                                 " / next " + std::to_string(next) + " (capacity " + std::to_string(capacity_) + ")");
      t.next = next;
      t.episodes.resize(std::size_t(count));
      for (std::size_t e = 0; e < t.episodes.size(); ++e) {
        Episode& ep = t.episodes[e];
        ar((p + "_a" + std::to_string(e)).c_str(), ep.actions);
        ar((p + "_o" + std::to_string(e)).c_str(), ep.next_obs);
        ar((p + "_r" + std::to_string(e)).c_str(), ep.rewards);
        if (ep.actions.rows() != act_dim_ || ep.actions.cols() != steps_ || ep.next_obs.rows() != obs_dim_ ||
            ep.next_obs.cols() != steps_ || ep.rewards.rows() != 1 || ep.rewards.cols() != steps_)
          throw SerializationError("MetaEpisodeBuffer: " + p + " episode " + std::to_string(e) + " has the wrong shape");
      }
    }
  }

 private:
  struct Episode {
    Matrix<S> actions, next_obs, rewards;
  };
  struct PerTask {
    std::vector<Episode> episodes;
    Index next = 0;
  };
  Index obs_dim_, act_dim_, steps_, capacity_;
  std::vector<PerTask> tasks_;
};

}  // namespace simbelief
