// SPDX-License-Identifier: MIT
/// @file
/// @brief Every public concept of simbelief, each with its contract. This is the contract page.
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/core/batch.hpp>
#include <simbelief/core/compute.hpp>
#include <simbelief/core/step_result.hpp>

#include <concepts>
#include <cstddef>
#include <type_traits>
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
/// - `forward(x, compute)` caches what `backward` needs; `backward(dy, compute)` follows a `forward`
///   on the same batch, returns dL/dx and *accumulates* dL/dtheta into `gradients()` (which
///   `zero_grad()` clears). `compute` (core/compute.hpp) says where the module's products may run
///   and at which precision; a module without products ignores it. Every call in this file that
///   takes a Compute does so last, and the library's own models default it to `Compute{}` (this
///   thread, float32), so `m.forward(x)` works on them too.
/// - `parameters()` and `gradients()` are flat vectors of equal length; the optimizer updates the
///   former in place and the module sees the change on its next forward.
/// - Copies are deep (a copy shares nothing), so a target network is a plain copy.
/// - Returned references stay valid until the next call on the same object.
///
/// Optional capabilities, used when present (`if constexpr (requires ...)`):
/// `predict(x, compute)` (forward without touching the training cache), `backward_input(dy,
/// compute)` (dL/dx only, no parameter gradients: frozen critics in the actor step),
/// `backward_parameters(dy, compute)` (parameter gradients only), `serialize(Archive&)`.
///
/// Models: BasicLinear, BasicMLP, BasicLayerNorm, BasicBatchNorm1d.
template <class M>
concept Module = HasScalarAndConfig<M> && std::copyable<M> &&
    std::constructible_from<M, Index, Index, typename M::Config, Rng&> &&
    requires(M m, const M cm, ConstMatrixRef<typename M::Scalar> x, const Compute& compute) {
      { m.forward(x, compute) } -> std::same_as<const Matrix<typename M::Scalar>&>;
      { m.backward(x, compute) } -> std::same_as<const Matrix<typename M::Scalar>&>;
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
/// `step(x, state)` is the single-step acting mode (no cache, no gradients). Each takes a trailing
/// Compute (see Module).
///
/// Not a refinement of Module: a sequence needs its batch size, which `forward(x)` cannot carry.
/// Models: BasicGRU.
template <class R>
concept RecurrentModule = HasScalarAndConfig<R> && HasHiddenState<R> && std::copyable<R> &&
    std::constructible_from<R, Index, Index, typename R::Config, Rng&> &&
    requires(R r, const R cr, ConstMatrixRef<typename R::Scalar> x, Index batch, typename R::State& state,
             const Compute& compute) {
      { cr.initial_state(batch) } -> std::same_as<typename R::State>;
      { r.step(x, state, compute) } -> std::same_as<const Matrix<typename R::Scalar>&>;
      { r.forward_sequence(x, batch, x, compute) } -> std::same_as<const Matrix<typename R::Scalar>&>;
      { r.backward_sequence(x, compute) } -> std::same_as<const Matrix<typename R::Scalar>&>;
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
/// Each takes a trailing Compute (see Module).
/// Models: TanhGaussianPolicy.
template <class P>
concept StochasticPolicy = HasScalarAndConfig<P> && std::copyable<P> &&
    std::constructible_from<P, Dims, typename P::Config, Rng&> &&
    requires(P p, const P cp, ConstMatrixRef<typename P::Scalar> m, Rng& rng, const Compute& compute) {
      { p.sample(m, rng, compute) } -> std::same_as<const PolicySample<typename P::Scalar>&>;
      { p.sample_detached(m, rng, compute) } -> std::same_as<const PolicySample<typename P::Scalar>&>;
      { p.backward(m, m, compute) } -> std::same_as<const Matrix<typename P::Scalar>&>;
      { p.mean_action(m, compute) } -> std::same_as<const Matrix<typename P::Scalar>&>;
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
/// The passes take a trailing Compute (see Module).
/// Models: TwinCritic.
template <class C>
concept TwinQFunction = HasScalarAndConfig<C> && std::copyable<C> &&
    std::constructible_from<C, Dims, typename C::Config, Rng&> &&
    requires(C c, ConstMatrixRef<typename C::Scalar> m, typename C::Scalar tau, int i, const Compute& compute) {
      { c.forward(m, m, compute) } -> std::same_as<const Matrix<typename C::Scalar>&>;
      c.backward(m, compute);
      { c.backward_action(m, compute) } -> std::same_as<const Matrix<typename C::Scalar>&>;
      { c.min_target_q(m, m, compute) } -> std::same_as<const Matrix<typename C::Scalar>&>;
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

/// The VAE's reward decoder p_phi over whole meta-episodes, e.g. BasicRewardDecoder.
///
/// - Constructed from (K, d_o, Config, Rng&).
/// - `pair_loss_and_gradients(z, o', r, sequences, decoding, scale)` returns the summed
///   reconstruction loss of beliefs z (K x (T+1)S, time-major) against the rewards r (1 x TS) with
///   their next observations o' (d_o x TS), accumulates `scale` times its parameter gradients, and
///   leaves dL/dz (already scaled) in `latent_gradient()`. `pair_loss(...)` is the same value without
///   gradients (same random draws: none). `decoding` is the decoder's pairing rule (RewardDecoding).
/// - Parameter blocks (ParameterBlocks) for the VAE's optimizer.
/// Both losses take a trailing Compute (see Module).
/// Optional: `naive_pair_loss(...)` (a slow oracle for tests, used by VAE::naive_loss).
template <class D, class Decoding = typename D::Decoding>
concept SequenceRewardDecoder = HasScalarAndConfig<D> && ParameterBlocks<D> && std::copyable<D> &&
    std::constructible_from<D, Index, Index, typename D::Config, Rng&> &&
    requires(D d, const D cd, ConstMatrixRef<typename D::Scalar> m, Index n, Decoding decoding,
             typename D::Scalar scale, const Compute& compute) {
      { d.pair_loss_and_gradients(m, m, m, n, decoding, scale, compute) } -> std::same_as<double>;
      { d.pair_loss(m, m, m, n, decoding, compute) } -> std::same_as<double>;
      { cd.latent_gradient() } -> std::same_as<const Matrix<typename D::Scalar>&>;
    };

/// Latent dynamics over [g(s), z] for the latent task belief, e.g. LatentDynamics (paper eq. 4).
///
/// - Constructed from (Dims, K, Config, Rng&); `Config::inverse_weight` (0 = no inverse model) is
///   set by the learner for the inverse-off ablation.
/// - Training pass in two parts: `encode_states(o, o')` (g on both), after which `encoded_state()`
///   and `encoded_next_state()` hold g(o), g(o'); then `loss_and_gradients_encoded(a, r, z, z')`
///   returns the loss parts and accumulates parameter gradients, leaving dL/dz, dL/dz' in
///   `grad_z()`, `grad_z_next()`.
/// - Predict paths without gradients for the bisimulation targets, on their own buffers (they may
///   run beside the training pass): `predict_transition(g, z, a, mean, std)`, `predict_reward(g', z',
///   a)`, `predict_inverse(g, z, g', z')`.
/// - Parameter blocks, each tagged with the model it belongs to by `block_part(i)` (DynamicsPart),
///   so that the learner gives g, T_l/R_l and I_l their own optimizers.
/// The passes take a trailing Compute (see Module).
template <class D>
concept LatentDynamicsModel = HasScalarAndConfig<D> && ParameterBlocks<D> &&
    std::constructible_from<D, Dims, Index, typename D::Config, Rng&> &&
    requires(D d, const D cd, typename D::Config config, ConstMatrixRef<typename D::Scalar> m,
             Matrix<typename D::Scalar>& out, std::size_t i, const Compute& compute) {
      config.inverse_weight = 0.0;
      d.encode_states(m, m, compute);
      { d.loss_and_gradients_encoded(m, m, m, m, compute).total } -> std::convertible_to<double>;
      { cd.grad_z() } -> std::same_as<const Matrix<typename D::Scalar>&>;
      { cd.grad_z_next() } -> std::same_as<const Matrix<typename D::Scalar>&>;
      { cd.encoded_state() } -> std::same_as<const Matrix<typename D::Scalar>&>;
      { cd.encoded_next_state() } -> std::same_as<const Matrix<typename D::Scalar>&>;
      d.predict_transition(m, m, m, out, out, compute);
      { d.predict_reward(m, m, m, compute) } -> std::same_as<const Matrix<typename D::Scalar>&>;
      { d.predict_inverse(m, m, m, m, compute) } -> std::same_as<const Matrix<typename D::Scalar>&>;
      cd.block_part(i);
    };

/// The belief the agent conditions on, built from the specific belief b_r = (mu_r, lv_r), the latent
/// belief b_l = (mu_l, lv_l) and the encoder state h (each K x N, h H x N), e.g.
/// GaussianMixtureBelief (paper eqs. 6, 7 and 9).
///
/// - Constructed from (K, H, Config, Rng&). `Config::weight_specific` and `weight_latent` are the
///   mixture weights (the learner sets 1 and 0 for the latent-off ablation); `Config::offset` names
///   where an offset network acts (its value `OffsetMode::none` means nowhere).
/// - `combine(...)` caches for `backward(d_mean, d_log_variance)`, which accumulates the parameter
///   gradients of the offset network; `predict(...)` does not cache. Both leave the result in
///   `mean()` and `log_variance()` (K x N).
/// - `offset_loss_and_gradients(h, mu_r, lv_r)`: the offset network's own loss (paper eq. 9 as the
///   reference trains it), accumulating its gradients.
/// Each takes a trailing Compute (see Module).
template <class B>
concept MixtureBelief = HasScalarAndConfig<B> && ParameterBlocks<B> &&
    std::constructible_from<B, Index, Index, typename B::Config, Rng&> &&
    requires(B b, const B cb, typename B::Config config, ConstMatrixRef<typename B::Scalar> m,
             const Compute& compute) {
      config.weight_specific = 1.0;
      config.weight_latent = 0.0;
      config.offset;
      b.combine(m, m, m, m, m, compute);
      b.predict(m, m, m, m, m, compute);
      b.backward(m, m, compute);
      { cb.mean() } -> std::same_as<const Matrix<typename B::Scalar>&>;
      { cb.log_variance() } -> std::same_as<const Matrix<typename B::Scalar>&>;
      { b.offset_loss_and_gradients(m, m, m, compute) } -> std::same_as<double>;
    };

/// A causal task encoder over sequences of inputs x_k = (o_k, a_{k-1}, r_{k-1}), e.g.
/// RecurrentBeliefEncoder or SnailBeliefEncoder (MetaCURE's).
///
/// - Constructed from (Dims, Config, Rng&); `latent_dim()` is K.
/// - `forward(prev_action, prev_reward, obs, B, compute)` over B sequences of L inputs (time-major
///   columns, k*B + b) sets `mean()` and `variance()` (K x LB): the belief after input k has seen
///   inputs 0..k only. It caches for `backward(d_mean, d_variance, compute)`, which accumulates the
///   parameter gradients (ParameterBlocks).
/// - Acting: `step(prev_action, prev_reward, obs, state, compute)` appends one input per sequence of
///   `state` (from `initial_state(B)`) and sets `step_mean()`, `step_variance()` (K x B): the beliefs
///   `forward` gives for the inputs so far.
template <class E>
concept CausalBeliefEncoder = HasScalarAndConfig<E> && HasHiddenState<E> && ParameterBlocks<E> && std::copyable<E> &&
    std::constructible_from<E, Dims, typename E::Config, Rng&> &&
    requires(E e, const E ce, ConstMatrixRef<typename E::Scalar> m, Index batch, typename E::State& state,
             const Compute& compute) {
      e.forward(m, m, m, batch, compute);
      e.backward(m, m, compute);
      e.step(m, m, m, state, compute);
      { ce.initial_state(batch) } -> std::same_as<typename E::State>;
      { ce.mean() } -> std::same_as<const Matrix<typename E::Scalar>&>;
      { ce.variance() } -> std::same_as<const Matrix<typename E::Scalar>&>;
      { ce.step_mean() } -> std::same_as<const Matrix<typename E::Scalar>&>;
      { ce.step_variance() } -> std::same_as<const Matrix<typename E::Scalar>&>;
      { ce.latent_dim() } -> std::same_as<Index>;
    };

/// Statistics a learner reports per update, which the trainer averages and maximises over an
/// iteration: a `finite` flag (false when any value was NaN or infinite) and two functions found by
/// argument-dependent lookup, `accumulate_stats(sum, x, weight)` (sum += weight * x, fieldwise, with
/// `finite` and-ed) and `keep_maxima(max, x)` (fieldwise maximum that keeps a NaN).
template <class T>
concept UpdateStatistics = std::default_initializable<T> && std::copyable<T> &&
    requires(T t, const T ct, double w) {
      { ct.finite } -> std::convertible_to<bool>;
      accumulate_stats(t, ct, w);
      keep_maxima(t, ct);
    };

/// The critic step that the trainer hands to a learner's update, e.g. MetaTrainer's. `run(true,
/// compute)` runs the SAC critic step and returns dL_Q/dx, the critics' loss gradient with respect
/// to the agent input x (agent_input_dim x B); `run(false, compute)` runs it without that gradient
/// (the returned matrix is then unspecified). A learner calls `run` exactly once per update, at any
/// point before it returns, and may run it on another core beside its own work when
/// `may_run_beside()` says so (the step reads the batch's agent inputs, writes only the agent, and
/// has its own random stream); it then passes `compute.without_lane()`.
template <class C, class S>
concept CriticStep = requires(C c, const C cc, bool input_gradient, const Compute& compute) {
  { c.run(input_gradient, compute) } -> std::same_as<const Matrix<S>&>;
  { cc.may_run_beside() } -> std::same_as<bool>;
};

namespace detail {
/// The least type that models CriticStep, for checking learners against BeliefLearner.
template <class S>
struct CriticStepArchetype {
  const Matrix<S>& run(bool, const Compute&);
  bool may_run_beside() const;
};
}  // namespace detail

/// The belief side that MetaTrainer drives: everything the trainer calls, and nothing else, e.g.
/// BisimBeliefLearner (SimBelief; with `latent_belief = false` the off-policy VariBAD form). The
/// trainer owns the buffers and the schedule; the learner owns its networks, optimizers and the
/// meaning of what it stores.
///
/// Acting (one meta-episode at a time, batch 1; `ActingState` carries the belief across the N
/// inner episodes):
/// - `begin_meta_episode(state)`: the prior belief of a new meta-episode.
/// - `observe(a, o', r, reset_first, state)`: the belief after the transition (a, o', r); with
///   `reset_first` the recurrent state is zeroed before the transition is encoded (the trainer's B4
///   rule, docs/algorithm.md §8).
/// - `agent_input(o, state, x)`: the agent's input x (agent_input_dim() x 1) for observation o.
/// - `store_row(o, state, row)`: what the policy buffers keep for o under this belief
///   (stored_dim() x 1); a batch of such rows is what `prepare_agent_batch` and `update` read.
/// Optional: `reference_evaluation_prior(state)`, the prior the reference code uses at evaluation
/// (SimBelief's B8 quirk); the trainer calls it where its `fix_eval_prior` is false.
///
/// Training (one RL update on a batch of stored rows laid out task-major, `tasks` blocks of
/// `per_task` rows; each call takes a trailing Compute, the trainer's ExecutionContext's):
/// 1. `prepare_agent_batch(stored, agent_batch)`: x, x' and everything else the critic step reads
///    (action, reward, terminal), from the stored rows.
/// 2. `update(stored, tasks, per_task, rng, critic)`: the learner's own step; it runs the critic
///    step (CriticStep) exactly once inside, wherever its gradient routing needs it. Returns
///    `UpdateStats` (UpdateStatistics).
/// 3. `rebuild_actor_input(stored, x)`: x for the actor step, after the learner's step.
/// Sequences (the VAE side): `sequence_update(sequences, rng, compute)` on whole meta-episodes, returning
/// `SequenceStats` (UpdateStatistics). It touches nothing that the RL-side calls read, so the
/// trainer may run it on another thread beside the RL updates.
/// Optional hooks, for learners that shape rewards or train extra nets (HyperXLearner); the trainer
/// calls them where they exist and draws nothing extra where they do not:
/// - `begin_iteration(progress, episodes, tasks, rng, compute)`: at the start of every iteration's
///   updates, with the TrainingProgress, the sequence buffers and the iteration's update tasks;
///   nothing runs beside it.
/// - `observe_collected_meta_episode(rows, rewards, rng, compute)`: after every collected (not
///   evaluated) meta-episode, with its stored rows after each step (stored_dim() x T) and rewards.
/// Checkpoints: `serialize(archive)` with every trained parameter and optimizer moment.
template <class L>
concept BeliefLearner = HasScalarAndConfig<L> &&
    std::constructible_from<L, Dims, typename L::Config, Rng&> &&
    requires { typename L::ActingState; typename L::UpdateStats; typename L::SequenceStats; } &&
    UpdateStatistics<typename L::UpdateStats> && UpdateStatistics<typename L::SequenceStats> &&
    requires(L l, const L cl, typename L::ActingState& state, ConstMatrixRef<typename L::Scalar> m,
             Matrix<typename L::Scalar>& out, const Batch<typename L::Scalar>& stored,
             Batch<typename L::Scalar>& agent_batch, const SequenceBatch<typename L::Scalar>& sequences,
             detail::CriticStepArchetype<typename L::Scalar>& critic, Index n, bool flag, Rng& rng,
             const Compute& compute) {
      { cl.agent_input_dim() } -> std::same_as<Index>;
      { cl.stored_dim() } -> std::same_as<Index>;
      l.begin_meta_episode(state);
      l.observe(m, m, m, flag, state);
      l.agent_input(m, state, out);
      l.store_row(m, state, out);
      l.prepare_agent_batch(stored, agent_batch, compute);
      { l.update(stored, n, n, rng, critic, compute) } -> std::same_as<typename L::UpdateStats>;
      l.rebuild_actor_input(stored, out, compute);
      { l.sequence_update(sequences, rng, compute) } -> std::same_as<typename L::SequenceStats>;
    };

/// What MetaTrainer needs of its agent, e.g. SAC: constructed from (Dims of the agent input and the
/// action, Config, Rng&); `policy()` (a StochasticPolicy) for acting; the critic step on a batch of
/// agent inputs (`update_critic(batch, rng, stats, input_gradient, compute)`, with dL_Q/dx then in
/// `critic_obs_gradient()`); the actor step on x (`update_actor(x, rng, stats, input_gradient,
/// compute)`); a learning-rate scale for schedules. `Stats` is what the steps fill.
/// Optional: `begin_actor_update(x, rng, compute)` and `finish_actor_update(x, stats,
/// input_gradient, compute)`, the actor step in two parts (the draws, then the rest), so that the
/// trainer can draw the next batch beside the second.
template <class A>
concept MetaTrainerAgent = HasScalarAndConfig<A> && requires { typename A::Stats; } &&
    std::constructible_from<A, Dims, typename A::Config, Rng&> &&
    requires(A a, const Batch<typename A::Scalar>& batch, ConstMatrixRef<typename A::Scalar> x, Rng& rng,
             typename A::Stats& stats, bool flag, double scale, const Compute& compute) {
      requires StochasticPolicy<std::remove_cvref_t<decltype(a.policy())>>;
      a.update_critic(batch, rng, stats, flag, compute);
      { a.critic_obs_gradient() } -> std::convertible_to<const Matrix<typename A::Scalar>&>;
      a.update_actor(x, rng, stats, flag, compute);
      a.set_learning_rate_scale(scale);
    };

}  // namespace simbelief
