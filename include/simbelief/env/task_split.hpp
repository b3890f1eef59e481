// SPDX-License-Identifier: MIT
/// @file
/// @brief TaskSplit, permutation_split (the reference's train/eval split) and fisher_yates_shuffle.
///
/// The reference splits a fixed task set with `np.random.permutation(num_tasks)`: the first `num_train`
/// ids of the permutation are the training tasks, the last `num_eval` the evaluation tasks (docs/algorithm.md §5.1).
/// The permutation here is drawn with simbelief's own `uniform_index`, so it is bitwise reproducible on
/// every standard library (it is not numpy's stream).
#pragma once
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>

#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace simbelief {

/// Disjoint lists of task ids. With num_train + num_eval == num_tasks they exhaust the task set.
struct TaskSplit {
  std::vector<Index> train;  ///< training task ids, in permutation order
  std::vector<Index> eval;   ///< evaluation task ids, in permutation order
};

/// Shuffles `values` in place by Fisher-Yates (i from n-1 down to 1, j ~ uniform_index(i + 1)).
/// Consumes one `uniform_index` per position i >= 1 (plus its rejection redraws).
template <class T, class Alloc>
void fisher_yates_shuffle(std::vector<T, Alloc>& values, Rng& rng) {
  for (std::size_t i = values.size(); i > 1; --i) {
    const std::size_t j = static_cast<std::size_t>(uniform_index(rng, static_cast<std::uint64_t>(i)));
    using std::swap;
    swap(values[i - 1], values[j]);
  }
}

/// Random permutation of the ids 0..num_tasks-1 (Fisher-Yates on the identity).
inline std::vector<Index> random_permutation(Index num_tasks, Rng& rng) {
  if (num_tasks < 0) {
    throw std::invalid_argument("random_permutation: num_tasks must be >= 0, got " + std::to_string(num_tasks));
  }
  std::vector<Index> ids(static_cast<std::size_t>(num_tasks));
  std::iota(ids.begin(), ids.end(), Index(0));
  fisher_yates_shuffle(ids, rng);
  return ids;
}

/// The reference's split: a random permutation of the task ids; its first `num_train` entries are the
/// training tasks and its last `num_eval` entries the evaluation tasks. Throws std::invalid_argument
/// unless num_tasks >= 1, num_train >= 0, num_eval >= 0 and num_train + num_eval <= num_tasks.
inline TaskSplit permutation_split(Index num_tasks, Index num_train, Index num_eval, Rng& rng) {
  if (num_tasks < 1 || num_train < 0 || num_eval < 0 || num_train + num_eval > num_tasks) {
    throw std::invalid_argument("permutation_split: need num_tasks >= 1, num_train >= 0, num_eval >= 0 and "
                                "num_train + num_eval <= num_tasks, got num_tasks = " +
                                std::to_string(num_tasks) + ", num_train = " + std::to_string(num_train) +
                                ", num_eval = " + std::to_string(num_eval));
  }
  const std::vector<Index> perm = random_permutation(num_tasks, rng);
  TaskSplit split;
  split.train.assign(perm.begin(), perm.begin() + num_train);
  split.eval.assign(perm.end() - num_eval, perm.end());
  return split;
}

}  // namespace simbelief
