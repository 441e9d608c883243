// Starts for the refinement from the particle map matcher.

#include "iloc/solvers/global_start.h"
#include "iloc/solvers/track_builder.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "piecewise_path.h"

namespace iloc {

bool ParticleStartOptions::IsValid(std::string* error) const {
  std::string inner;
  if (!matcher.IsValid(&inner)) {
    if (error != nullptr) *error = "ParticleStartOptions: matcher: " + inner;
    return false;
  }
  return true;
}

std::size_t AddParticleStarts(const WalkableGrid& plan, const LandmarkMap* map,
                              const ParticleStartOptions& options, Track* track) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  Track& t = *track;
  if (t.marks.empty() || t.dr_t_ns.size() < 3 || t.num_nodes() < 2) return 0;
  // From the first mark, at its time, the steps the particles follow and
  // the scans that weigh them: the session as `iloc track --method particle`
  // reads it when the track kept it, else the full-rate dead reckoning and
  // the track's readings grouped by node, one scan each.
  const TrackMark& first = t.marks.front();
  const TimeNs t0 = t.node_t_ns[static_cast<std::size_t>(first.node)];
  const bool same = t.particle_input.has_value() && t.particle_input->start_t_ns == t0;
  std::vector<MatcherStep> after;
  if (same) {
    after = t.particle_input->steps;
  } else {
    for (std::size_t k = 1; k < t.dr_t_ns.size(); ++k) {
      if (t.dr_t_ns[k] <= t0) continue;
      const Eigen::Vector2d d = t.dr_path_xy_m[k] - t.dr_path_xy_m[k - 1];
      after.push_back({t.dr_t_ns[k], d.norm(), std::atan2(d.y(), d.x())});
    }
  }
  if (after.empty()) return 0;
  // The particles' heading bias is about their steps' headings; the solver's
  // is about the track's dead reckoning (another PDR run, or a dead
  // reckoning given by the caller): the mean turn between the two along the
  // walk (about 0 for TrackFromSession's two runs of one session).
  double yaw_offset = 0;
  if (same) {
    double c = 0, sn = 0;
    TimeNs prev = t0;
    for (const MatcherStep& st : after) {
      const Eigen::Vector2d d = internal::PathAt(t.dr_t_ns, t.dr_path_xy_m, st.t_ns) -
                                internal::PathAt(t.dr_t_ns, t.dr_path_xy_m, prev);
      prev = st.t_ns;
      if (d.norm() < 0.05) continue;
      const double turn = st.yaw_radians - std::atan2(d.y(), d.x());
      c += std::cos(turn);
      sn += std::sin(turn);
    }
    if (c != 0 || sn != 0) yaw_offset = std::atan2(sn, c);
  }
  WifiEvidence wifi;
  if (map != nullptr && options.with_wifi) {
    // Without the session: the track's readings grouped by node, one scan each.
    std::vector<ParticleInput::Scan> by_node;
    if (!same) {
      std::vector<ParticleInput::Scan> nodes(t.num_nodes());
      for (const TrackReading& r : t.readings) {
        nodes[static_cast<std::size_t>(r.node)].readings.push_back({r.landmark, r.value});
      }
      for (std::size_t n = 0; n < nodes.size(); ++n) {
        if (nodes[n].readings.empty() || t.node_t_ns[n] < t0) continue;
        nodes[n].t_ns = t.node_t_ns[n];
        by_node.push_back(std::move(nodes[n]));
      }
    }
    wifi = WifiEvidenceFromMap(same ? t.particle_input->scans : by_node, *map, t.device);
  }
  // Nodes up to the first mark: its position, shifted by the dead reckoning
  // (the particles start there); the same in every start.
  const Eigen::Vector2d dr0 = internal::PathAt(t.dr_t_ns, t.dr_path_xy_m, t0);
  std::vector<Eigen::Vector2d> before;
  for (std::size_t n = 0; n < t.num_nodes() && t.node_t_ns[n] <= t0; ++n) {
    before.push_back(first.xy_m + internal::PathAt(t.dr_t_ns, t.dr_path_xy_m, t.node_t_ns[n]) -
                     dr0);
  }
  std::size_t added = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const bool use_wifi = pass == 1;
    if (use_wifi && wifi.scans.empty()) continue;
    const MapMatchedPath path =
        MatchParticles(after, t0, first.xy_m, {&plan, use_wifi ? &wifi : nullptr}, options.matcher);
    Track::Start s;
    s.how = use_wifi ? "particles+plan+wifi" : "particles+plan";
    s.heading_bias_radians = path.heading_bias_radians + yaw_offset;
    s.step_scale = path.step_scale;
    // Its path as `iloc track --method particle` reports it (SessionTrack):
    // from the first mark, then each step's pose; the nodes from the first
    // mark on lie on it.
    s.path_t_ns = {t0};
    s.path_xy_m = {first.xy_m};
    for (std::size_t k = 1; k < path.t_ns.size(); ++k) {
      s.path_t_ns.push_back(path.t_ns[k]);
      s.path_xy_m.push_back(path.xy_m[k]);
    }
    s.node_xy_m = before;
    for (std::size_t n = before.size(); n < t.num_nodes(); ++n) {
      s.node_xy_m.push_back(internal::PathAt(s.path_t_ns, s.path_xy_m, t.node_t_ns[n]));
    }
    t.starts.push_back(std::move(s));
    ++added;
  }
  return added;
}

}  // namespace iloc
