#pragma once
/// @file
/// StageGraph: the stages of one iteration as a DAG, built from what each stage declares it
/// reads and writes.
///
/// Rules (checked by the constructor):
/// - Every buffer has at most one writer. A buffer named in `inputs` is written by the caller
///   between runs, so no stage may write it.
/// - Every buffer a stage reads is written by some stage or is an input.
/// - Stage B depends on stage A when B reads a buffer A writes; the dependencies have no cycle.
/// - In-place update: a stage may list one buffer in both reads() and writes(). It is then that
///   buffer's (only) writer; it sees the value the buffer held before it ran (the previous
///   iteration's, or what the caller emplaced), and every other reader runs after it and sees
///   the updated value. There is one version of a buffer per run: no stage can read the value
///   from before its writer ran. An in-place read adds no edge (a stage never waits for itself).
/// - Stage names are non-empty and unique (they key report.json's stage_ms and trace.json).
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
  /// Builds and validates the graph of `stages` (non-owning; their order is the "insertion
  /// order" that breaks ties). `inputs` are the buffers the caller provides (e.g. the scan).
  /// @throws std::invalid_argument with one of these messages (the first problem found, in
  ///   this order of checks; stage and buffer lists in insertion order):
  ///   - "stage 3 is null"
  ///   - "stage 2 has an empty name"
  ///   - "two stages are named 'mesh' (stages 1 and 4)"
  ///   - "stage 'mesh' declares a buffer with an empty name"
  ///   - "buffer 'scan' is an input, so no stage may write it, but stage 'register' does"
  ///   - "buffer 'model' has two writers: integrate and mesh"
  ///   - "stage 'nbv' reads 'targets', which no stage writes and is not an input"
  ///   - "cycle: register -> integrate -> register (through 'X_WS', 'model')": the stages on
  ///     one cycle, starting from its earliest-inserted stage, then the buffer carrying each
  ///     edge in turn.
  explicit StageGraph(std::vector<Stage*> stages, std::set<std::string> inputs = {});

  /// Number of stages. Stage indices below are insertion indices in [0, size()).
  std::size_t size() const { return stages_.size(); }

  /// The stage at insertion index `index` (precondition: index < size()).
  Stage& stage(std::size_t index) const { return *stages_[index]; }
  const std::string& name(std::size_t index) const { return names_[index]; }
  /// What stage `index` declared, duplicates removed, in declaration order.
  const std::vector<std::string>& reads(std::size_t index) const { return reads_[index]; }
  const std::vector<std::string>& writes(std::size_t index) const { return writes_[index]; }

  /// Stages that must finish before stage `index` starts (the writers of what it reads, other
  /// than itself), ascending insertion index.
  const std::vector<std::size_t>& predecessors(std::size_t index) const {
    return predecessors_[index];
  }
  /// Stages that read something stage `index` writes (other than itself), ascending.
  const std::vector<std::size_t>& successors(std::size_t index) const {
    return successors_[index];
  }

  /// All stages, each after its predecessors. Deterministic: among the stages whose
  /// predecessors are all placed, the earliest-inserted comes next (Kahn's algorithm with a
  /// min-heap on the insertion index). A single-worker Scheduler runs stages in this order.
  const std::vector<std::size_t>& topological_order() const { return order_; }

  const std::set<std::string>& inputs() const { return inputs_; }

  /// The stage named `name`, if any.
  std::optional<std::size_t> find(const std::string& name) const;
  /// The stage that writes `buffer`; none for an input or an unknown buffer.
  std::optional<std::size_t> writer(const std::string& buffer) const;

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
  std::vector<std::vector<std::size_t>> predecessors_;
  std::vector<std::vector<std::size_t>> successors_;
  std::vector<std::size_t> order_;
  std::map<std::string, std::size_t> writer_of_;
};

}  // namespace insitu
