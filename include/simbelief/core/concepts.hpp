// SPDX-License-Identifier: MIT
/// @file
/// @brief Every public concept of simbelief, each with its contract. This is the contract page.
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/env/environment.hpp>

#include <concepts>
#include <vector>

namespace simbelief {

/// Leading check for the nested types every numeric building block declares.
template <class T>
concept HasScalarAndConfig = requires {
  typename T::Scalar;
  typename T::Config;
} && std::floating_point<typename T::Scalar>;

/// A differentiable feed-forward block mapping `in x B` to `out x B` (one sample per column).
///
/// Syntactic: `Scalar`, `Config`, constructor `(Index in, Index out, Config, Rng&)`, `forward`,
/// `backward`, `zero_grad`, `input_dim`, `output_dim`, `parameters`, `gradients`, copyable.
///
/// Semantic (not checked by the compiler):
/// - `forward(x)` caches what `backward` needs; `backward(dy)` follows a `forward` on the same batch,
///   returns dL/dx and *accumulates* dL/dtheta into `gradients()` (which `zero_grad()` clears).
/// - `parameters()` and `gradients()` are flat vectors of equal length; the optimizer updates the
///   former in place and the module sees the change on its next forward.
/// - Copies are deep (a copy shares nothing), so a target network is a plain copy.
/// - Returned references stay valid until the next call on the same object.
///
/// Optional capabilities, used when present (`if constexpr (requires ...)`):
/// `predict(x)` (forward without touching the training cache), `backward_input(dy)` (dL/dx only, no
/// parameter gradients: frozen critics in the actor step), `backward_parameters(dy)` (parameter
/// gradients only), `serialize(Archive&)`.
///
/// Models: BasicLinear, BasicMLP, BasicLayerNorm, BasicBatchNorm1d.
template <class M>
concept Module = HasScalarAndConfig<M> && std::copyable<M> &&
    std::constructible_from<M, Index, Index, typename M::Config, Rng&> &&
    requires(M m, const M cm, ConstMatrixRef<typename M::Scalar> x) {
      { m.forward(x) } -> std::same_as<const Matrix<typename M::Scalar>&>;
      { m.backward(x) } -> std::same_as<const Matrix<typename M::Scalar>&>;
      m.zero_grad();
      { cm.input_dim() } -> std::same_as<Index>;
      { cm.output_dim() } -> std::same_as<Index>;
      { m.parameters() } -> std::same_as<Vector<typename M::Scalar>&>;
      { m.gradients() } -> std::same_as<Vector<typename M::Scalar>&>;
    };

/// Leading check for the hidden-state type of a recurrent block.
template <class T>
concept HasHiddenState = requires { typename T::State; };

/// A recurrent block over sequences, e.g. BasicGRU.
///
/// A batch of `B` sequences of `T` steps is an `in x (T*B)` matrix whose column `t*B + b` is step
/// `t` of sequence `b`. `forward_sequence(x, B, reset)` starts from h_0 = 0 and returns all hidden
/// states, `hidden x ((T+1)*B)` with h_0 first; `reset` is a `T x B` mask (or empty for "never")
/// and, where it is 0 at (t, b), the hidden state is zeroed *before* step t consumes its input
/// (the reference's reset-before-encode rule). `backward_sequence(dH)` takes dL/dH for all T+1
/// states, runs back-propagation through time, accumulates parameter gradients and returns dL/dx.
/// `step(x, state)` is the single-step acting mode (no cache, no gradients).
///
/// Not a refinement of Module: a sequence needs its batch size, which `forward(x)` cannot carry.
/// Models: BasicGRU.
template <class R>
concept RecurrentModule = HasScalarAndConfig<R> && HasHiddenState<R> && std::copyable<R> &&
    std::constructible_from<R, Index, Index, typename R::Config, Rng&> &&
    requires(R r, const R cr, ConstMatrixRef<typename R::Scalar> x, Index batch, typename R::State& state) {
      { cr.initial_state(batch) } -> std::same_as<typename R::State>;
      { r.step(x, state) } -> std::same_as<const Matrix<typename R::Scalar>&>;
      { r.forward_sequence(x, batch, x) } -> std::same_as<const Matrix<typename R::Scalar>&>;
      { r.backward_sequence(x) } -> std::same_as<const Matrix<typename R::Scalar>&>;
      r.zero_grad();
      { cr.input_dim() } -> std::same_as<Index>;
      { cr.hidden_dim() } -> std::same_as<Index>;
      { r.parameters() } -> std::same_as<Vector<typename R::Scalar>&>;
      { r.gradients() } -> std::same_as<Vector<typename R::Scalar>&>;
    };

/// Actions and their log-probabilities for a batch (action_dim x B and 1 x B).
template <class S>
struct PolicySample {
  Matrix<S> action;
  Matrix<S> log_prob;
};

/// A reparameterised stochastic policy over a bounded action box [-1, 1]^A, e.g. TanhGaussianPolicy.
///
/// - `sample(obs, rng)` draws a ~ pi(.|obs) and caches for `backward`.
/// - `backward(d_action, d_log_prob)` accumulates parameter gradients of a loss whose partials with
///   respect to the sampled actions (A x B) and log-probs (1 x B) are given, through the
///   reparameterisation; returns dL/dobs.
/// - `sample_detached(obs, rng)` samples without touching the cache (bootstrap targets, acting).
/// - `mean_action(obs)` is the deterministic action used in evaluation.
/// Models: TanhGaussianPolicy.
template <class P>
concept StochasticPolicy = HasScalarAndConfig<P> && std::copyable<P> &&
    std::constructible_from<P, Dims, typename P::Config, Rng&> &&
    requires(P p, const P cp, ConstMatrixRef<typename P::Scalar> m, Rng& rng) {
      { p.sample(m, rng) } -> std::same_as<const PolicySample<typename P::Scalar>&>;
      { p.sample_detached(m, rng) } -> std::same_as<const PolicySample<typename P::Scalar>&>;
      { p.backward(m, m) } -> std::same_as<const Matrix<typename P::Scalar>&>;
      { p.mean_action(m) } -> std::same_as<const Matrix<typename P::Scalar>&>;
      p.zero_grad();
      { p.parameters() } -> std::same_as<Vector<typename P::Scalar>&>;
      { p.gradients() } -> std::same_as<Vector<typename P::Scalar>&>;
      { cp.action_dim() } -> std::same_as<Index>;
    };

/// Twin Q-functions with target copies, e.g. TwinCritic.
///
/// - `forward(obs, act)` returns a 2 x B matrix (row 0 = Q1, row 1 = Q2) and caches for backward.
/// - `backward(dq)` accumulates parameter gradients of both critics from dL/dQ (2 x B).
/// - `backward_action(dq)` returns dL/d(act) (A x B) without touching parameter gradients (frozen
///   critics in the actor step); `obs_gradient()` then holds dL/d(obs) from the same pass.
/// - `min_target_q(obs, act)` is min(Q1', Q2') of the target copies (1 x B), without caching.
/// - `soft_update(tau)`: theta' <- (1 - tau) theta' + tau theta for both targets.
/// - `parameters(i)` / `gradients(i)` for critic i in {0, 1}.
/// Models: TwinCritic.
template <class C>
concept TwinQFunction = HasScalarAndConfig<C> && std::copyable<C> &&
    std::constructible_from<C, Dims, typename C::Config, Rng&> &&
    requires(C c, ConstMatrixRef<typename C::Scalar> m, typename C::Scalar tau, int i) {
      { c.forward(m, m) } -> std::same_as<const Matrix<typename C::Scalar>&>;
      c.backward(m);
      { c.backward_action(m) } -> std::same_as<const Matrix<typename C::Scalar>&>;
      { c.min_target_q(m, m) } -> std::same_as<const Matrix<typename C::Scalar>&>;
      c.soft_update(tau);
      c.zero_grad();
      { c.parameters(i) } -> std::same_as<Vector<typename C::Scalar>&>;
      { c.gradients(i) } -> std::same_as<Vector<typename C::Scalar>&>;
    };

/// One MDP of a task family. Works in double; actions are in the environment's own box
/// [action_low, action_high] (the BAMDP wrapper maps policy actions in [-1, 1] into it).
///
/// - `reset(rng)` starts an episode of the current task and returns the first observation.
/// - `step(action)` advances one step; the new observation is `observation()`.
/// - `set_task(task)` switches the task; it takes effect at the next `reset`.
/// - `episode_length()` is H; `done` is reported on step H at the latest.
/// Models: PointRobot, BamdpWrapper<Env>.
template <class E>
concept Environment = std::copyable<E> && requires { typename E::Task; } &&
    requires(E e, const E ce, Rng& rng, const Eigen::VectorXd& a, const typename E::Task& task) {
      { ce.observation_dim() } -> std::same_as<Index>;
      { ce.action_dim() } -> std::same_as<Index>;
      { ce.episode_length() } -> std::same_as<Index>;
      { ce.action_low() } -> std::same_as<const Eigen::VectorXd&>;
      { ce.action_high() } -> std::same_as<const Eigen::VectorXd&>;
      { e.reset(rng) } -> std::same_as<const Eigen::VectorXd&>;
      { e.step(a) } -> std::same_as<StepResult>;
      { ce.observation() } -> std::same_as<const Eigen::VectorXd&>;
      e.set_task(task);
    };

/// A fixed, seeded set of tasks with a disjoint train/eval split, e.g. PointRobotTasks.
///
/// - `task(i)` for i in [0, num_tasks()); `train_tasks()` and `eval_tasks()` are disjoint index
///   lists that together exhaust the set (the reference's permutation split).
/// - `make_environment()` returns an environment of this family (task not yet set).
template <class D>
concept TaskDistribution = requires { typename D::Environment; typename D::Task; } &&
    Environment<typename D::Environment> &&
    requires(const D d, Index i) {
      { d.num_tasks() } -> std::same_as<Index>;
      { d.task(i) } -> std::convertible_to<const typename D::Task&>;
      { d.train_tasks() } -> std::same_as<const std::vector<Index>&>;
      { d.eval_tasks() } -> std::same_as<const std::vector<Index>&>;
      { d.make_environment() } -> std::same_as<typename D::Environment>;
    };

/// Anything whose complete state round-trips through an archive (see core/serialization.hpp).
template <class T, class Archive>
concept Checkpointable = requires(T t, Archive& ar) { t.serialize(ar); };

/// A component made of several modules, each with its own flat parameter and gradient vector
/// ("blocks"), e.g. ContextEncoder, LatentDynamics. An optimizer over the component keeps one set
/// of moments per block (BlockAdam); elementwise optimizers make this identical to one optimizer
/// over the concatenation.
template <class C>
concept ParameterBlocks = requires(C c, const C cc, std::size_t i) {
  typename C::Scalar;
  { cc.num_parameter_blocks() } -> std::same_as<std::size_t>;
  { c.parameters(i) } -> std::same_as<Vector<typename C::Scalar>&>;
  { c.gradients(i) } -> std::same_as<Vector<typename C::Scalar>&>;
  c.zero_grad();
};

}  // namespace simbelief
