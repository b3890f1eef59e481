// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicReplayBuffer<S>: a transition ring buffer that grows on demand (fills a Batch<S>).
#pragma once
#include <simbelief/core/batch.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>

#include <algorithm>

namespace simbelief {

/// Ring buffer of transitions with a fixed capacity whose storage grows geometrically as rows
/// arrive (nothing is pre-allocated up to the capacity). Sampling is uniform with replacement over
/// the filled part, as the reference's SimpleReplayBuffer.
/// @tparam S storage scalar (float in training)
/// @throws ConfigError on a non-positive dimension or capacity
template <class S>
class BasicReplayBuffer {
 public:
  using Scalar = S;

  BasicReplayBuffer(Index obs_dim, Index act_dim, Index capacity)
      : obs_dim_(obs_dim), act_dim_(act_dim), capacity_(capacity) {
    detail::require(obs_dim > 0, "ReplayBuffer", "obs_dim", "must be > 0", obs_dim);
    detail::require(act_dim > 0, "ReplayBuffer", "act_dim", "must be > 0", act_dim);
    detail::require(capacity > 0, "ReplayBuffer", "capacity", "must be > 0", capacity);
  }

  /// Appends one transition (columns of the given vectors), overwriting the oldest when full.
  template <class DO, class DA, class DN>
  void add(const Eigen::MatrixBase<DO>& obs, const Eigen::MatrixBase<DA>& action, double reward,
           const Eigen::MatrixBase<DN>& next_obs, bool terminal) {
    if (size_ < capacity_ && size_ == allocated_) grow();
    const Index row = next_;
    obs_.col(row) = obs.template cast<S>();
    action_.col(row) = action.template cast<S>();
    reward_(0, row) = S(reward);
    next_obs_.col(row) = next_obs.template cast<S>();
    terminal_(0, row) = terminal ? S(1) : S(0);
    next_ = (next_ + 1) % capacity_;
    size_ = std::min(size_ + 1, capacity_);
  }

  /// Fills `batch` with `rows` transitions drawn uniformly with replacement. Requires size() > 0.
  void sample(Index rows, Rng& rng, Batch<S>& batch) const {
    batch.resize(obs_dim_, act_dim_, rows);
    sample_into(rows, rng, batch, 0);
  }

  /// Writes `rows` samples into columns [offset, offset + rows) of an already shaped batch
  /// (meta-RL: one block of columns per task).
  void sample_into(Index rows, Rng& rng, Batch<S>& batch, Index offset) const {
    SIMBELIEF_ASSERT(size_ > 0, "ReplayBuffer::sample on an empty buffer");
    for (Index k = 0; k < rows; ++k) {
      const Index i = static_cast<Index>(uniform_index(rng, static_cast<std::uint64_t>(size_)));
      batch.obs.col(offset + k) = obs_.col(i);
      batch.action.col(offset + k) = action_.col(i);
      batch.reward(0, offset + k) = reward_(0, i);
      batch.next_obs.col(offset + k) = next_obs_.col(i);
      batch.terminal(0, offset + k) = terminal_(0, i);
    }
  }

  /// Forgets every row (PEARL's encoder buffer before a task is collected again); the storage stays.
  void clear() noexcept {
    size_ = 0;
    next_ = 0;
  }
  Index size() const noexcept { return size_; }
  Index capacity() const noexcept { return capacity_; }
  Index allocated_rows() const noexcept { return allocated_; }
  Index obs_dim() const noexcept { return obs_dim_; }
  Index act_dim() const noexcept { return act_dim_; }

  /// Stores only the filled rows; reading restores the same allocation and ring position.
  template <class Archive>
  void serialize(Archive& ar) {
    ar("size", size_);
    ar("next", next_);
    ar("allocated", allocated_);
    if (size_ < 0 || size_ > capacity_ || allocated_ < size_ || allocated_ > capacity_ || next_ < 0 || next_ >= capacity_)
      throw SerializationError("ReplayBuffer: inconsistent size " + std::to_string(size_) + " / allocated " +
                               std::to_string(allocated_) + " / next " + std::to_string(next_));
    filled("obs", obs_, obs_dim_, ar);
    filled("action", action_, act_dim_, ar);
    filled("reward", reward_, 1, ar);
    filled("next_obs", next_obs_, obs_dim_, ar);
    filled("terminal", terminal_, 1, ar);
  }

 private:
  template <class Archive>
  void filled(const char* name, Matrix<S>& storage, Index rows, Archive& ar) {
    Matrix<S> part(rows, 0);  // rows x 0 also for a buffer that never stored a row
    if (storage.cols() >= size_ && storage.rows() == rows) part = storage.leftCols(size_);
    ar(name, part);
    if (part.rows() != rows || part.cols() != size_)
      throw SerializationError(std::string("ReplayBuffer: entry '") + name + "' has the wrong shape");
    storage.resize(rows, allocated_);
    storage.leftCols(size_) = part;
  }

  void grow() {
    const Index target = std::min(capacity_, std::max<Index>(1024, allocated_ * 2));
    obs_.conservativeResize(obs_dim_, target);
    action_.conservativeResize(act_dim_, target);
    reward_.conservativeResize(1, target);
    next_obs_.conservativeResize(obs_dim_, target);
    terminal_.conservativeResize(1, target);
    allocated_ = target;
  }

  Index obs_dim_, act_dim_, capacity_;
  Index size_ = 0, next_ = 0, allocated_ = 0;
  Matrix<S> obs_, action_, reward_, next_obs_, terminal_;
};

using ReplayBuffer = BasicReplayBuffer<float>;

}  // namespace simbelief
