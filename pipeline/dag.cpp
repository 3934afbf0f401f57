#include "pipeline/dag.h"

#include <algorithm>
#include <functional>
#include <queue>
#include <stdexcept>

namespace insitu {
namespace {

[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument(message); }

std::string quoted(const std::string& name) { return "'" + name + "'"; }

// Keeps the first occurrence of each name: a stage that lists a buffer twice means it once.
std::vector<std::string> unique_in_order(std::vector<std::string> names) {
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (auto& name : names)
    if (seen.insert(name).second) out.push_back(std::move(name));
  return out;
}

}  // namespace

StageGraph::StageGraph(std::vector<Stage*> stages, std::set<std::string> inputs)
    : stages_(std::move(stages)), inputs_(std::move(inputs)) {
  const std::size_t n = stages_.size();
  for (std::size_t i = 0; i < n; ++i)
    if (stages_[i] == nullptr) fail("stage " + std::to_string(i) + " is null");

  std::map<std::string, std::size_t> index_of_name;
  names_.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    names_.push_back(stages_[i]->name());
    if (names_[i].empty()) fail("stage " + std::to_string(i) + " has an empty name");
    auto [it, inserted] = index_of_name.emplace(names_[i], i);
    if (!inserted)
      fail("two stages are named " + quoted(names_[i]) + " (stages " +
           std::to_string(it->second) + " and " + std::to_string(i) + ")");
  }

  for (std::size_t i = 0; i < n; ++i) {
    reads_.push_back(unique_in_order(stages_[i]->reads()));
    writes_.push_back(unique_in_order(stages_[i]->writes()));
    const auto empty = [](const std::string& b) { return b.empty(); };
    if (std::any_of(reads_[i].begin(), reads_[i].end(), empty) ||
        std::any_of(writes_[i].begin(), writes_[i].end(), empty))
      fail("stage " + quoted(names_[i]) + " declares a buffer with an empty name");
  }

  for (std::size_t i = 0; i < n; ++i) {
    for (const auto& buffer : writes_[i]) {
      if (inputs_.count(buffer) != 0)
        fail("buffer " + quoted(buffer) + " is an input, so no stage may write it, but stage " +
             quoted(names_[i]) + " does");
      auto [it, inserted] = writer_of_.emplace(buffer, i);
      if (!inserted)
        fail("buffer " + quoted(buffer) + " has two writers: " + names_[it->second] + " and " +
             names_[i]);
    }
  }

  std::vector<std::set<std::size_t>> predecessors(n), successors(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (const auto& buffer : reads_[i]) {
      auto it = writer_of_.find(buffer);
      if (it == writer_of_.end()) {
        if (inputs_.count(buffer) == 0)
          fail("stage " + quoted(names_[i]) + " reads " + quoted(buffer) +
               ", which no stage writes and is not an input");
        continue;
      }
      if (it->second == i) continue;  // in-place update: no edge to itself
      predecessors[i].insert(it->second);
      successors[it->second].insert(i);
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    predecessors_.emplace_back(predecessors[i].begin(), predecessors[i].end());
    successors_.emplace_back(successors[i].begin(), successors[i].end());
  }

  // Kahn's algorithm; the min-heap makes ties go to the earliest-inserted stage.
  std::vector<std::size_t> missing(n);
  std::priority_queue<std::size_t, std::vector<std::size_t>, std::greater<>> ready;
  for (std::size_t i = 0; i < n; ++i) {
    missing[i] = predecessors_[i].size();
    if (missing[i] == 0) ready.push(i);
  }
  std::vector<char> placed(n, 0);
  order_.reserve(n);
  while (!ready.empty()) {
    const std::size_t v = ready.top();
    ready.pop();
    placed[v] = 1;
    order_.push_back(v);
    for (std::size_t s : successors_[v])
      if (--missing[s] == 0) ready.push(s);
  }
  if (order_.size() == n) return;

  // Every unplaced stage has an unplaced predecessor, so walking predecessors from one of them
  // must come back to a stage already on the walk: that loop is a cycle.
  std::size_t v = static_cast<std::size_t>(std::find(placed.begin(), placed.end(), 0) -
                                           placed.begin());
  std::vector<std::size_t> walk;
  std::vector<std::ptrdiff_t> position(n, -1);
  while (position[v] < 0) {
    position[v] = static_cast<std::ptrdiff_t>(walk.size());
    walk.push_back(v);
    v = *std::find_if(predecessors_[v].begin(), predecessors_[v].end(),
                      [&](std::size_t p) { return !placed[p]; });
  }
  // The walk runs against the edges; reverse it, then start at the earliest-inserted stage.
  std::vector<std::size_t> cycle(walk.begin() + position[v], walk.end());
  std::reverse(cycle.begin(), cycle.end());
  std::rotate(cycle.begin(), std::min_element(cycle.begin(), cycle.end()), cycle.end());

  std::string stages_text, buffers_text;
  for (std::size_t k = 0; k < cycle.size(); ++k) {
    const std::size_t from = cycle[k], to = cycle[(k + 1) % cycle.size()];
    stages_text += names_[from] + " -> ";
    const auto& read = reads_[to];
    const auto carried = std::find_if(read.begin(), read.end(), [&](const std::string& b) {
      auto it = writer_of_.find(b);
      return it != writer_of_.end() && it->second == from;
    });
    buffers_text += (k == 0 ? "" : ", ") + quoted(*carried);
  }
  fail("cycle: " + stages_text + names_[cycle.front()] + " (through " + buffers_text + ")");
}

std::optional<std::size_t> StageGraph::find(const std::string& name) const {
  const auto it = std::find(names_.begin(), names_.end(), name);
  if (it == names_.end()) return std::nullopt;
  return static_cast<std::size_t>(it - names_.begin());
}

std::optional<std::size_t> StageGraph::writer(const std::string& buffer) const {
  const auto it = writer_of_.find(buffer);
  if (it == writer_of_.end()) return std::nullopt;
  return it->second;
}

std::vector<std::string> StageGraph::buffers() const {
  std::set<std::string> all(inputs_.begin(), inputs_.end());
  for (std::size_t i = 0; i < size(); ++i) {
    all.insert(reads_[i].begin(), reads_[i].end());
    all.insert(writes_[i].begin(), writes_[i].end());
  }
  return {all.begin(), all.end()};
}

std::vector<std::string> StageGraph::missing_buffers(const BufferStore& store) const {
  std::vector<std::string> missing;
  for (auto& buffer : buffers())
    if (!store.contains(buffer)) missing.push_back(std::move(buffer));
  return missing;
}

}  // namespace insitu
