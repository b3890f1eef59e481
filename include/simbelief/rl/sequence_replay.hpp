// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicSequenceReplay<S>: a replay buffer of whole meta-episodes for recurrent agents (RL²),
/// sampled as padded, masked batches of sequences.
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/core/types.hpp>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

namespace simbelief {

/// B sequences of (at most) T steps, time-major (column t*B + b is step t of sequence b), padded
/// with zeros after each sequence's end; mask 1 marks the valid steps.
template <class S>
struct MaskedSequenceBatch {
  Matrix<S> obs;       ///< d_o x ((T+1)*B): o_0..o_T (o_{L} after the last step of a sequence of L)
  Matrix<S> action;    ///< d_a x (T*B): a_t
  Matrix<S> reward;    ///< 1 x (T*B): r_t
  Matrix<S> terminal;  ///< 1 x (T*B): 1 stops bootstrapping after step t
  Matrix<S> mask;      ///< 1 x (T*B): 1 on valid steps
  Index sequences = 0;  ///< B
  Index steps = 0;      ///< T
};

/// Whole meta-episodes of one task family, each stored as it was collected: the observations
/// o_0..o_L the policy acted on (plus the last), the actions, rewards and terminal flags of its L
/// steps. Capacity is counted in steps (pomdp-baselines' buffer size); when a new sequence would
/// exceed it, the oldest sequences are dropped (first in, first out). Storage grows on demand.
/// Sampling draws sequences uniformly with replacement; the batch is as long as the longest
/// sequence stored, so its shape is fixed once the buffer holds full-length meta-episodes and
/// sampling then allocates nothing.
/// @tparam S float or double
template <class S>
class BasicSequenceReplay {
 public:
  using Scalar = S;

  BasicSequenceReplay(Index obs_dim, Index act_dim, Index capacity_steps)
      : obs_dim_(obs_dim), act_dim_(act_dim), capacity_(capacity_steps) {
    detail::require(obs_dim > 0, "SequenceReplay", "obs_dim", "must be > 0", obs_dim);
    detail::require(act_dim > 0, "SequenceReplay", "act_dim", "must be > 0", act_dim);
    detail::require(capacity_steps >= 1, "SequenceReplay", "capacity_steps", "must be >= 1", capacity_steps);
  }

  /// Appends one sequence of L >= 1 steps: obs d_o x (L+1), action d_a x L, reward and terminal
  /// 1 x L. Throws ConfigError on a shape mismatch or a sequence longer than the capacity.
  void add(ConstMatrixRef<S> obs, ConstMatrixRef<S> action, ConstMatrixRef<S> reward, ConstMatrixRef<S> terminal) {
    const Index L = action.cols();
    detail::require(L >= 1 && obs.rows() == obs_dim_ && obs.cols() == L + 1 && action.rows() == act_dim_ &&
                        reward.rows() == 1 && reward.cols() == L && terminal.rows() == 1 && terminal.cols() == L,
                    "SequenceReplay::add", "shapes", "must be obs d_o x (L+1), action d_a x L, reward/terminal 1 x L",
                    L);
    detail::require(L <= capacity_, "SequenceReplay::add", "sequence length", "must not exceed the capacity", L);
    while (!order_.empty() && steps_ + L > capacity_) drop_oldest();
    Sequence s;
    s.obs = obs;
    s.action = action;
    s.reward = reward;
    s.terminal = terminal;
    sequences_.push_back(std::move(s));
    order_.push_back(Index(sequences_.size()) - 1);
    steps_ += L;
    max_length_ = std::max(max_length_, L);
  }

  /// `count` sequences drawn uniformly with replacement, padded to the longest stored length.
  void sample(Index count, Rng& rng, MaskedSequenceBatch<S>& out) const {
    SIMBELIEF_ASSERT(size() > 0 && count > 0, "SequenceReplay::sample: the buffer is empty");
    const Index B = count, T = max_length_;
    out.sequences = B;
    out.steps = T;
    out.obs.resize(obs_dim_, (T + 1) * B);
    out.action.resize(act_dim_, T * B);
    out.reward.resize(1, T * B);
    out.terminal.resize(1, T * B);
    out.mask.resize(1, T * B);
    out.obs.setZero();
    out.action.setZero();
    out.reward.setZero();
    out.terminal.setZero();
    out.mask.setZero();
    for (Index b = 0; b < B; ++b) {
      const Sequence& s = sequences_[std::size_t(order_[std::size_t(uniform_index(rng, std::uint64_t(size())))])];
      const Index L = s.action.cols();
      for (Index t = 0; t < L; ++t) {
        const Index c = t * B + b;
        out.obs.col(c) = s.obs.col(t);
        out.action.col(c) = s.action.col(t);
        out.reward(0, c) = s.reward(0, t);
        out.terminal(0, c) = s.terminal(0, t);
        out.mask(0, c) = S(1);
      }
      out.obs.col(L * B + b) = s.obs.col(L);
    }
  }

  Index size() const noexcept { return Index(order_.size()); }  ///< sequences held
  Index steps() const noexcept { return steps_; }                ///< steps held
  Index capacity() const noexcept { return capacity_; }
  Index max_length() const noexcept { return max_length_; }
  Index observation_dim() const noexcept { return obs_dim_; }
  Index action_dim() const noexcept { return act_dim_; }

  /// The held sequences in order, oldest first, packed: their lengths, then all observations, actions,
  /// rewards and terminal flags side by side. Loading checks every length, shape and the capacity,
  /// and leaves the buffer unchanged when it throws.
  template <class Archive>
  void serialize(Archive& ar) {
    std::vector<std::int64_t> lengths;
    Matrix<S> obs, action, reward, terminal;
    if constexpr (!std::same_as<Archive, InputArchive>) {
      Index c = 0;
      obs.resize(obs_dim_, steps_ + size());
      action.resize(act_dim_, steps_);
      reward.resize(1, steps_);
      terminal.resize(1, steps_);
      for (Index slot : order_) {
        const Sequence& q = sequences_[std::size_t(slot)];
        const Index L = q.action.cols();
        lengths.push_back(L);
        obs.middleCols(c + Index(lengths.size()) - 1, L + 1) = q.obs;
        action.middleCols(c, L) = q.action;
        reward.middleCols(c, L) = q.reward;
        terminal.middleCols(c, L) = q.terminal;
        c += L;
      }
    }
    ar("lengths", lengths);
    ar("obs", obs);
    ar("action", action);
    ar("reward", reward);
    ar("terminal", terminal);
    std::int64_t total = 0;
    for (std::int64_t L : lengths) {
      if (L < 1 || L > std::int64_t(capacity_) || total + L > std::int64_t(capacity_))
        throw SerializationError("SequenceReplay: sequence length " + std::to_string(L) +
                                 " is outside [1, capacity " + std::to_string(capacity_) + "] or overflows it");
      total += L;
    }
    const Index n = Index(lengths.size()), steps = Index(total);
    const bool empty_ok = n == 0 && obs.size() == 0 && action.size() == 0 && reward.size() == 0 && terminal.size() == 0;
    if (!empty_ok && (obs.rows() != obs_dim_ || obs.cols() != steps + n || action.rows() != act_dim_ ||
                      action.cols() != steps || reward.rows() != 1 || reward.cols() != steps ||
                      terminal.rows() != 1 || terminal.cols() != steps))
      throw SerializationError("SequenceReplay: the packed entries do not match the lengths (" + std::to_string(n) +
                               " sequences, " + std::to_string(steps) + " steps)");
    BasicSequenceReplay fresh(obs_dim_, act_dim_, capacity_);
    Index c = 0;
    for (Index i = 0; i < n; ++i) {
      const Index L = Index(lengths[std::size_t(i)]);
      Sequence q;
      q.obs = obs.middleCols(c + i, L + 1);
      q.action = action.middleCols(c, L);
      q.reward = reward.middleCols(c, L);
      q.terminal = terminal.middleCols(c, L);
      fresh.sequences_.push_back(std::move(q));
      fresh.order_.push_back(i);
      fresh.steps_ += L;
      fresh.max_length_ = std::max(fresh.max_length_, L);
      c += L;
    }
    *this = std::move(fresh);
  }

 private:
  struct Sequence {
    Matrix<S> obs, action, reward, terminal;
  };
  void drop_oldest() {
    const Index slot = order_.front();
    steps_ -= sequences_[std::size_t(slot)].action.cols();
    order_.erase(order_.begin());
    // Keep the storage dense: move the last slot into the freed one.
    const Index last = Index(sequences_.size()) - 1;
    if (slot != last) {
      sequences_[std::size_t(slot)] = std::move(sequences_[std::size_t(last)]);
      for (Index& o : order_)
        if (o == last) o = slot;
    }
    sequences_.pop_back();
  }

  Index obs_dim_, act_dim_, capacity_;
  std::vector<Sequence> sequences_;
  std::vector<Index> order_;  // slots, oldest first
  Index steps_ = 0, max_length_ = 0;
};

using SequenceReplay = BasicSequenceReplay<float>;

}  // namespace simbelief
