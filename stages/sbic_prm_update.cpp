/// @file
/// SbicPrm::update(): the incremental re-check after a map update (stale free nodes and edges,
/// then L_u and the unknown edges whose witness changed). The roadmap's construction, its
/// connection of new nodes and its queries are in sbic_prm.cpp.

#include "stages/sbic_prm.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "stages/sbic_prm_internal.h"

namespace insitu {

using detail::for_each_strided;
using detail::pair_key;
using detail::sort_unique;

namespace {

/// True if the ascending lists a and b share an element.
bool intersects(const std::vector<std::uint32_t>& a, const std::vector<std::uint32_t>& b) {
  auto i = a.begin();
  auto j = b.begin();
  while (i != a.end() && j != b.end()) {
    if (*i < *j) {
      ++i;
    } else if (*j < *i) {
      ++j;
    } else {
      return true;
    }
  }
  return false;
}

}  // namespace

void SbicPrm::Impl::uncommit_edge(int id) {
  const Edge& edge = edges[id];
  for (const int end : {edge.a, edge.b}) {
    auto& list = adjacency[end];
    list.erase(std::remove_if(list.begin(), list.end(),
                              [id](const std::pair<int, int>& entry) { return entry.second == id; }),
               list.end());
  }
}

void SbicPrm::Impl::remove_node(int id) {
  removed[id] = 1;
  nn->remove(id);
  for (const auto& [v, edge] : adjacency[id]) {
    edges[edge].status = ConfigStatus::kCollision;
    std::vector<std::uint32_t>().swap(edges[edge].cells);
    auto& list = adjacency[v];
    list.erase(std::remove_if(list.begin(), list.end(),
                              [id](const std::pair<int, int>& entry) { return entry.first == id; }),
               list.end());
  }
  adjacency[id].clear();
  knn[id].clear();
  std::vector<std::uint32_t>().swap(node_cells[id]);
}

void SbicPrm::Impl::invalidate(const std::vector<std::uint32_t>& blocked,
                               const ConfigOracle& oracle, Parallelism parallelism,
                               RoadmapStats* stats) {
  std::vector<int> suspects;
  for (int id = 0; id < num_nodes_int(); ++id)
    if (!removed[id] && intersects(node_cells[id], blocked)) suspects.push_back(id);
  std::vector<ConfigCheck> results(suspects.size());
  std::vector<std::vector<std::uint32_t>> cells(suspects.size());
  for_each_strided(suspects.size(), parallelism, [&](std::size_t, std::size_t i) {
    results[i] = oracle.recheck_with_cells(nodes[suspects[i]], &cells[i]);
  });
  stats->stale_nodes_rechecked += suspects.size();
  stats->config_checks += suspects.size();
  bool changed = false;
  for (std::size_t i = 0; i < suspects.size(); ++i) {
    if (results[i].status == ConfigStatus::kFree) {
      sort_unique(&cells[i]);
      node_cells[suspects[i]] = std::move(cells[i]);
      continue;
    }
    remove_node(suspects[i]);
    ++stats->stale_nodes_removed;
    changed = true;
  }

  // Free edges: again from the first step. Unknown ones: their free steps may be stale.
  std::vector<int> recheck;
  for (int id = 0; id < static_cast<int>(edges.size()); ++id) {
    Edge& edge = edges[id];
    if (edge.status == ConfigStatus::kCollision || !intersects(edge.cells, blocked)) continue;
    edge.resume = 0;
    edge.cells.clear();
    if (edge.status == ConfigStatus::kFree) recheck.push_back(id);
  }
  stats->stale_edges_rechecked += recheck.size();
  stats->config_checks += check_edges(recheck, oracle, parallelism, /*were_free=*/true);
  for (int id : recheck) {
    Edge& edge = edges[id];
    if (edge.status == ConfigStatus::kFree) continue;
    uncommit_edge(id);
    ++stats->stale_edges_removed;
    changed = true;
    if (edge.status == ConfigStatus::kUnknown)
      unknown_edges.insert(std::upper_bound(unknown_edges.begin(), unknown_edges.end(), id), id);
  }
  if (!changed) return;
  std::vector<std::pair<int, int>> kept;
  kept.reserve(free_edge_list.size());
  for (const auto& [a, b] : free_edge_list)
    if (edges[edge_of_pair.at(pair_key(a, b))].status == ConfigStatus::kFree)
      kept.emplace_back(a, b);
  free_edge_list = std::move(kept);
}

RoadmapStats SbicPrm::update(const ConfigOracle& oracle, Parallelism parallelism) {
  Impl& m = *impl_;
  RoadmapStats stats;
  const std::vector<std::uint32_t>& blocked = oracle.blocked_cells();
  if (!blocked.empty()) m.invalidate(blocked, oracle, parallelism, &stats);

  // L_u: re-check the samples whose witness changed.
  std::vector<std::size_t> recheck;
  for (std::size_t i = 0; i < m.unknown_samples.size(); ++i)
    if (oracle.witness_changed(m.unknown_samples[i].check)) recheck.push_back(i);
  std::vector<ConfigCheck> results(recheck.size());
  std::vector<std::vector<std::uint32_t>> cells(recheck.size());
  for_each_strided(recheck.size(), parallelism, [&](std::size_t, std::size_t i) {
    results[i] = oracle.check_with_cells(m.unknown_samples[recheck[i]].q_rad, &cells[i]);
  });
  stats.samples_checked = recheck.size();
  stats.config_checks += recheck.size();
  const int first_new = m.num_nodes_int();
  {
    std::vector<Impl::UnknownSample> kept;
    kept.reserve(m.unknown_samples.size());
    std::size_t r = 0;
    for (std::size_t i = 0; i < m.unknown_samples.size(); ++i) {
      Impl::UnknownSample& sample = m.unknown_samples[i];
      if (r < recheck.size() && recheck[r] == i) {
        std::vector<std::uint32_t>& sample_cells = cells[r];
        const ConfigCheck& result = results[r++];
        if (result.status == ConfigStatus::kFree) {
          m.push_node(sample.q_rad, std::move(sample_cells));
          ++stats.samples_newly_free;
          continue;
        }
        if (result.status == ConfigStatus::kCollision) {
          ++stats.samples_discarded;
          continue;
        }
        sample.check = result;
      }
      kept.push_back(sample);
    }
    m.unknown_samples = std::move(kept);
  }
  m.add_to_nn(first_new);

  // Unknown edges whose witness changed, then the pairs of the new nodes; one parallel pass.
  std::vector<int> to_check;
  std::vector<int> still_unknown;
  for (int id : m.unknown_edges) {
    Impl::Edge& edge = m.edges[id];
    if (m.removed[edge.a] || m.removed[edge.b]) {
      edge.status = ConfigStatus::kCollision;
      std::vector<std::uint32_t>().swap(edge.cells);
      continue;
    }
    if (oracle.witness_changed(edge.blocker))
      to_check.push_back(id);
    else
      still_unknown.push_back(id);
  }
  stats.edges_rechecked = to_check.size();
  m.connect_new_nodes(first_new, parallelism, &to_check);
  stats.edges_new = to_check.size() - stats.edges_rechecked;
  stats.config_checks += m.check_edges(to_check, oracle, parallelism);

  const std::vector<int> rechecked(to_check.begin(), to_check.begin() + stats.edges_rechecked);
  const std::vector<int> added(to_check.begin() + stats.edges_rechecked, to_check.end());
  std::vector<int> unknown_after;
  stats.edges_newly_free = m.file_edges(rechecked, &unknown_after);
  stats.edges_new_free = m.file_edges(added, &unknown_after);
  unknown_after.insert(unknown_after.end(), still_unknown.begin(), still_unknown.end());
  std::sort(unknown_after.begin(), unknown_after.end());
  m.unknown_edges = std::move(unknown_after);
  return stats;
}

}  // namespace insitu
