#pragma once
/// @file
/// StageGraph: the stages of one iteration as a DAG, built from what each stage declares it
/// reads and writes.
///
/// Meaning. The stages, in insertion order, are a program: running them one after another in
/// that order is what the graph means, and any schedule the graph allows gives the same buffers
/// (given stages that touch only what they declare). A read sees the buffer as the last stage
/// inserted before it that writes it left it, or, when no earlier stage writes it, the value
/// the buffer held when the run started (an input: what the caller emplaced, or the previous
/// run's value of a buffer carried from run to run). A stage that reads and writes a buffer
/// updates it in place. A buffer may have several writers; they apply in insertion order.
///
/// Edges, each from an earlier- to a later-inserted stage (so there is never a cycle):
/// - read after write: a reader waits for the last earlier writer of what it reads;
/// - write after read: a writer waits for the earlier readers of the buffer (they must see the
///   value from before it);
/// - write after write: a writer waits for the previous writer of the buffer.
/// Independent stages (no such edge between them, directly or not) may run side by side.
///
/// Rules (checked by the constructor):
/// - Stage names are non-empty and unique (they key report.json's stage_ms and trace.json).
/// - A stage that reads a buffer before any stage writes it must have it among `inputs`.
///
/// The graph does not own its stages: every Stage passed in must outlive the graph. reads()
/// and writes() are called once, by the constructor; a stage's declarations must not change
/// afterwards.

#include <cstddef>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "stages/stage.h"

namespace insitu {

class StageGraph {
 public:
  /// Builds and validates the graph of `stages` (non-owning, in program order). `inputs` are
  /// the buffers whose value at the start of a run the stages may read (the scan, the map
  /// carried from the previous iteration).
  /// @throws std::invalid_argument with one of these messages (the first problem found, in
  ///   this order of checks; stages in insertion order):
  ///   - "stage 3 is null"
  ///   - "stage 2 has an empty name"
  ///   - "two stages are named 'mesh' (stages 1 and 4)"
  ///   - "stage 'mesh' declares a buffer with an empty name"
  ///   - "stage 'nbv' reads 'targets' before any stage writes it, and it is not an input"
///   - "stage 'next_view' declares 'plan' an optional read, but does not read it"
  explicit StageGraph(std::vector<Stage*> stages, std::set<std::string> inputs = {});

  /// Number of stages. Stage indices below are insertion indices in [0, size()).
  std::size_t size() const { return stages_.size(); }

  /// The stage at insertion index `index` (precondition: index < size()).
  Stage& stage(std::size_t index) const { return *stages_[index]; }
  const std::string& name(std::size_t index) const { return names_[index]; }
  /// What stage `index` declared, duplicates removed, in declaration order.
  const std::vector<std::string>& reads(std::size_t index) const { return reads_[index]; }
  const std::vector<std::string>& writes(std::size_t index) const { return writes_[index]; }
  /// For each of reads(index), in the same order: the stages inserted before `index` that
  /// write that buffer, ascending. Empty: the read sees the value from the start of the run.
  const std::vector<std::vector<std::size_t>>& read_sources(std::size_t index) const {
    return read_sources_[index];
  }
  /// read_sources(index) of the reads that are not Stage::optional_reads(): a stage is skipped
  /// when, for one of these, every source was skipped (scheduler.h).
  const std::vector<std::vector<std::size_t>>& required_sources(std::size_t index) const {
    return required_sources_[index];
  }

  /// Stages that must finish before stage `index` starts, ascending insertion index (all
  /// inserted before it).
  const std::vector<std::size_t>& predecessors(std::size_t index) const {
    return predecessors_[index];
  }
  /// Stages that wait for stage `index`, ascending (all inserted after it).
  const std::vector<std::size_t>& successors(std::size_t index) const {
    return successors_[index];
  }

  const std::set<std::string>& inputs() const { return inputs_; }

  /// The stage named `name`, if any.
  std::optional<std::size_t> find(const std::string& name) const;
  /// The stages that write `buffer`, ascending; empty for a buffer no stage writes.
  std::vector<std::size_t> writers(const std::string& buffer) const;

  /// Every buffer the graph names (inputs, reads, writes), sorted, without duplicates.
  std::vector<std::string> buffers() const;
  /// The buffers of buffers() that `store` does not contain, sorted. BufferStore requires
  /// every buffer to exist before a run (stages only look buffers up), so a Scheduler refuses
  /// to run while this is non-empty.
  std::vector<std::string> missing_buffers(const BufferStore& store) const;

 private:
  std::vector<Stage*> stages_;
  std::set<std::string> inputs_;
  std::vector<std::string> names_;
  std::vector<std::vector<std::string>> reads_;
  std::vector<std::vector<std::string>> writes_;
  std::vector<std::vector<std::vector<std::size_t>>> read_sources_;
  std::vector<std::vector<std::vector<std::size_t>>> required_sources_;
  std::vector<std::vector<std::size_t>> predecessors_;
  std::vector<std::vector<std::size_t>> successors_;
  std::map<std::string, std::vector<std::size_t>> writers_of_;
};

}  // namespace insitu
