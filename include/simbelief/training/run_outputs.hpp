// SPDX-License-Identifier: MIT
/// @file
/// @brief The text of a run's files (docs/workflow.md lists their columns and keys): eval.csv rows,
/// metrics.jsonl lines, the evaluation entries of summary.json, and the per-step belief dumps.
#pragma once
#include <simbelief/belief/learner_types.hpp>
#include <simbelief/belief/vae.hpp>
#include <simbelief/io/json_value.hpp>
#include <simbelief/io/process.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/training/iteration_stats.hpp>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace simbelief {

// ---- metrics.jsonl: each statistics type names its fields (a visitor, found by ADL) ----------
// A learner or agent with statistics of its own adds overloads of the same form beside them.

/// An iteration's SAC updates: means, and the largest gradient norms (before clipping).
template <class V>
void describe_metrics(V& v, const SACStats& mean, const SACStats& max) {
  v("q_loss", mean.q_loss), v("policy_loss", mean.policy_loss), v("alpha", mean.alpha);
  v("alpha_loss", mean.alpha_loss), v("q_mean", mean.q_mean), v("log_prob_mean", mean.log_prob_mean);
  v("critic_grad_norm", mean.critic_grad_norm), v("critic_grad_norm_max", max.critic_grad_norm);
  v("policy_grad_norm", mean.policy_grad_norm), v("policy_grad_norm_max", max.policy_grad_norm);
}
/// An iteration's latent steps (paper eqs. 4, 5, 8): means, and the largest gradient norms.
template <class V>
void describe_metrics(V& v, const LatentStats& mean, const LatentStats& max) {
  v("transition_loss", mean.transition), v("reward_loss", mean.reward), v("inverse_loss", mean.inverse);
  v("dynamics_loss", mean.dynamics), v("bisim_loss", mean.bisim), v("latent_kl", mean.kl);
  v("offset_loss", mean.offset), v("latent_grad_norm", mean.latent_grad_norm);
  v("latent_grad_norm_max", max.latent_grad_norm), v("state_encoder_grad_norm", mean.state_encoder_grad_norm);
  v("state_encoder_grad_norm_max", max.state_encoder_grad_norm);
}
/// An iteration's VAE updates: mean ELBO parts.
template <class V>
void describe_metrics(V& v, const ElboStats& mean) {
  v("elbo_reconstruction", mean.reconstruction), v("elbo_kl", mean.kl), v("elbo", mean.total);
}

/// One metrics.jsonl line: one iteration, i.e. one block of updates (losses and gradient norms
/// are means over the block, *_max its largest gradient norms). Non-finite numbers are null.
template <class AgentStats, class LearnerStats, class SequenceStats>
std::string metrics_line(const BasicIterationStats<AgentStats, LearnerStats, SequenceStats>& st) {
  JsonValue m = JsonValue::object();
  auto number = [&m](const char* key, double v) { m[key] = v; };  // JsonValue writes NaN/Inf as null
  m["iteration"] = st.iteration;
  m["env_steps"] = st.env_steps;
  m["rl_updates"] = st.rl_updates;
  m["vae_updates"] = st.vae_updates;
  number("seconds_collection", st.collection_seconds);
  number("seconds_rl_updates", st.rl_seconds);
  number("seconds_vae_updates", st.vae_seconds);
  describe_metrics(number, st.sac_mean, st.sac_max);
  describe_metrics(number, st.latent_mean, st.latent_max);
  describe_metrics(number, st.elbo_mean);
  m["finite"] = st.finite;
  m["peak_rss_bytes"] = peak_rss_bytes();
  return m.dump() + "\n";
}

// ---- eval.csv and summary.json ----------------------------------------------------------------

inline std::string eval_csv_header(Index episodes) {
  std::string csv = "iteration,env_steps,wall_seconds,split,success,return_mean";
  for (Index k = 0; k < episodes; ++k) csv += ",return_ep" + std::to_string(k + 1);
  return csv + "\n";
}

/// One eval.csv row: an evaluation of one split (train, eval, ood_<name>).
inline std::string eval_csv_row(long iteration, long env_steps, double seconds, const std::string& split,
                                const EvaluationResult& r) {
  std::ostringstream row;  // default stream formatting (6 significant digits), as the files always had
  row << iteration << ',' << env_steps << ',' << seconds << ',' << split << ',' << r.success << ',' << r.return_mean;
  for (double v : r.episode_returns) row << ',' << v;
  return row.str() + "\n";
}

/// An evaluation as summary.json of an evaluation-only run holds it.
inline JsonValue evaluation_json(const EvaluationResult& r) {
  JsonValue j = JsonValue::object();
  j["success"] = r.success;
  j["return"] = r.return_mean;
  JsonValue episodes = JsonValue::array();
  for (double v : r.episode_returns) episodes.push_back(v);
  j["episode_returns"] = episodes;
  j["tasks"] = r.tasks;
  return j;
}

// ---- dumps/beliefs_iterNNNNNN.csv ---------------------------------------------------------------

/// Per-step trajectories and beliefs of evaluations, as CSV: iteration, split, task id and
/// parameters, episode, step, state, next state, action, reward, success, then the belief. For an
/// acting state with b_r and b_l (BisimBeliefLearner) the belief columns are mu_r, logvar_r, mu_l,
/// logvar_l and the mixture's mean and log-variance (the agent input's last 2K rows); for PEARL's
/// sampled task variable mu_z, var_z and z; for RL²'s recurrent state h_0..h_{H-1}.
class BeliefDump {
 public:
  /// A task's parameters for the dump: the entries of an Eigen vector task, else none.
  template <class Task>
  static std::vector<double> default_parameters(const Task& task) {
    std::vector<double> p;
    if constexpr (requires { task.size(); task[0]; })
      for (Eigen::Index i = 0; i < Eigen::Index(task.size()); ++i) p.push_back(double(task[i]));
    return p;
  }

  template <class Step>
  void add(long iteration, const std::string& split, Index task_id, const std::vector<double>& params, const Step& s) {
    const auto& obs = *s.observation;
    const auto& act = *s.action;
    if (header_.empty()) {
      header_ = header(params.size(), s);
      params_ = params.size();
    }
    if (params.size() != params_) throw std::logic_error("BeliefDump: tasks with different parameter counts");
    std::string row = std::to_string(iteration) + "," + split + "," + std::to_string(task_id);
    auto num = [&](double x) {
      char buf[32];
      std::snprintf(buf, sizeof buf, ",%.7g", x);
      row += buf;
    };
    for (double p : params) num(p);
    row += "," + std::to_string(s.episode) + "," + std::to_string(s.step);
    for (Index i = 0; i < obs.size(); ++i) num(obs[i]);
    for (Index i = 0; i < obs.size(); ++i) num((*s.next_observation)[i]);
    for (Index i = 0; i < act.size(); ++i) num(act[i]);
    num(s.result->reward);
    row += s.result->success ? ",1" : ",0";
    const auto& b = *s.belief;
    if constexpr (requires { b.mu_r; b.logvar_r; b.mu_l; b.logvar_l; }) {
      const Index k = b.mu_r.rows();
      for (const auto* m : {&b.mu_r, &b.logvar_r, &b.mu_l, &b.logvar_l})
        for (Index i = 0; i < k; ++i) num(double((*m)(i, 0)));
      const Index rows = s.agent_input->rows();
      for (Index i = 0; i < 2 * k; ++i) num(double((*s.agent_input)(rows - 2 * k + i, 0)));
    } else if constexpr (requires { b.mean; b.variance; b.z; }) {  // a sampled task variable (PEARL)
      for (const auto* m : {&b.mean, &b.variance, &b.z})
        for (Index i = 0; i < m->rows(); ++i) num(double((*m)(i, 0)));
    } else if constexpr (requires { b.hidden; }) {  // a recurrent agent's state (RL²)
      for (Index i = 0; i < b.hidden.rows(); ++i) num(double(b.hidden(i, 0)));
    }
    rows_ += row + "\n";
  }
  bool empty() const { return rows_.empty(); }
  std::string text() const { return header_ + rows_; }
  void clear() { rows_.clear(); }

 private:
  template <class Step>
  static std::string header(std::size_t params, const Step& s) {
    std::string h = "iteration,split,task_id";
    for (std::size_t i = 0; i < params; ++i) h += ",task_" + std::to_string(i);
    h += ",episode,step";
    for (Index i = 0; i < s.observation->size(); ++i) h += ",state_" + std::to_string(i);
    for (Index i = 0; i < s.observation->size(); ++i) h += ",next_state_" + std::to_string(i);
    for (Index i = 0; i < s.action->size(); ++i) h += ",action_" + std::to_string(i);
    h += ",reward,success";
    const auto& b = *s.belief;
    if constexpr (requires { b.mu_r; b.logvar_r; b.mu_l; b.logvar_l; })
      for (const char* name : {"mu_r", "logvar_r", "mu_l", "logvar_l", "mu_mix", "logvar_mix"})
        for (Index i = 0; i < b.mu_r.rows(); ++i) h += std::string(",") + name + "_" + std::to_string(i);
    else if constexpr (requires { b.mean; b.variance; b.z; })
      for (const char* name : {"mu_z", "var_z", "z"})
        for (Index i = 0; i < b.mean.rows(); ++i) h += std::string(",") + name + "_" + std::to_string(i);
    else if constexpr (requires { b.hidden; })
      for (Index i = 0; i < b.hidden.rows(); ++i) h += ",h_" + std::to_string(i);
    return h + "\n";
  }

  std::string header_, rows_;
  std::size_t params_ = 0;
};

}  // namespace simbelief
