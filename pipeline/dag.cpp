#include "pipeline/dag.h"

#include <algorithm>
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

  // One pass in program order: for each buffer, its writers so far and its readers since the
  // last of them.
  std::vector<std::set<std::size_t>> predecessors(n);
  std::map<std::string, std::vector<std::size_t>> readers_since_write;
  read_sources_.resize(n);
  required_sources_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::vector<std::string> optional = unique_in_order(stages_[i]->optional_reads());
    for (const auto& buffer : optional)
      if (std::find(reads_[i].begin(), reads_[i].end(), buffer) == reads_[i].end())
        fail("stage " + quoted(names_[i]) + " declares " + quoted(buffer) +
             " an optional read, but does not read it");
    for (const auto& buffer : reads_[i]) {
      const std::vector<std::size_t>& earlier = writers_of_[buffer];
      if (earlier.empty() && inputs_.count(buffer) == 0)
        fail("stage " + quoted(names_[i]) + " reads " + quoted(buffer) +
             " before any stage writes it, and it is not an input");
      read_sources_[i].push_back(earlier);
      if (std::find(optional.begin(), optional.end(), buffer) == optional.end())
        required_sources_[i].push_back(earlier);
      if (!earlier.empty()) predecessors[i].insert(earlier.back());
    }
    for (const auto& buffer : writes_[i]) {
      std::vector<std::size_t>& earlier = writers_of_[buffer];
      if (!earlier.empty()) predecessors[i].insert(earlier.back());
      for (std::size_t reader : readers_since_write[buffer]) predecessors[i].insert(reader);
      readers_since_write[buffer].clear();
      earlier.push_back(i);
    }
    // The next writer of a buffer waits for its readers since this one; an in-place update
    // needs no entry there, since the next writer waits for it as the previous writer.
    for (const auto& buffer : reads_[i])
      if (std::find(writes_[i].begin(), writes_[i].end(), buffer) == writes_[i].end())
        readers_since_write[buffer].push_back(i);
  }
  for (auto it = writers_of_.begin(); it != writers_of_.end();)
    it = it->second.empty() ? writers_of_.erase(it) : std::next(it);

  std::vector<std::set<std::size_t>> successors(n);
  for (std::size_t i = 0; i < n; ++i) {
    predecessors[i].erase(i);
    for (std::size_t p : predecessors[i]) successors[p].insert(i);
  }
  for (std::size_t i = 0; i < n; ++i) {
    predecessors_.emplace_back(predecessors[i].begin(), predecessors[i].end());
    successors_.emplace_back(successors[i].begin(), successors[i].end());
  }
}

std::optional<std::size_t> StageGraph::find(const std::string& name) const {
  const auto it = std::find(names_.begin(), names_.end(), name);
  if (it == names_.end()) return std::nullopt;
  return static_cast<std::size_t>(it - names_.begin());
}

std::vector<std::size_t> StageGraph::writers(const std::string& buffer) const {
  const auto it = writers_of_.find(buffer);
  if (it == writers_of_.end()) return {};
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
