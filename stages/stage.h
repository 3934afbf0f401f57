#pragma once
/// @file
/// Stage and BufferStore: the unit of work of an iteration and the named buffers between stages.

#include <any>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <typeinfo>
#include <vector>

namespace insitu {

/// The name and the type of one buffer of a BufferStore. Every buffer of the iteration has one
/// key, declared once in stages/buffer_keys.h; BufferStore takes its type from the key, so a
/// stage cannot name a buffer with a mistyped string or read it as another type.
/// An empty name (a default-constructed key) stands for no buffer: the optional inputs of a
/// stage's *StageBuffers struct.
template <class T>
struct BufferKey {
  std::string_view name;  ///< the buffer's name in the store and in the DAG's declarations
  constexpr bool empty() const { return name.empty(); }
};

/// The names of `keys`, in order: for Stage::reads() and writes(), GatedStage's condition
/// reads and a graph's inputs, which the DAG (pipeline/dag.h) compares as names.
template <class... T>
std::vector<std::string> buffer_names(BufferKey<T>... keys) {
  return {std::string(keys.name)...};
}

/// Named, typed buffers shared by the stages of one pipeline. Every buffer is created
/// (emplace) before the scheduler runs; while it runs the map is only read, so stages on
/// different threads may look up buffers concurrently. A buffer may have several writer stages
/// (pipeline/dag.h: they apply in the graph's insertion order), and a stage runs only after the
/// earlier writers of what it reads have finished.
class BufferStore {
 public:
  /// Creates (or replaces) the buffer of `key` holding a T built from `args`.
  template <class T, class... Args>
  T& emplace(BufferKey<T> key, Args&&... args) {
    auto slot = std::make_unique<std::any>(std::in_place_type<T>, std::forward<Args>(args)...);
    T* value = std::any_cast<T>(slot.get());
    slots_[std::string(key.name)] = std::move(slot);
    return *value;
  }

  /// By name: the DAG checks its graph's inputs against the store with the names stages declare.
  bool contains(std::string_view name) const { return slots_.find(name) != slots_.end(); }

  /// @throws std::logic_error if there is no such buffer or it holds another type.
  template <class T>
  T& get(BufferKey<T> key) {
    return *std::any_cast<T>(&find(key.name, typeid(T)));
  }
  template <class T>
  const T& get(BufferKey<T> key) const {
    return *std::any_cast<T>(&find(key.name, typeid(T)));
  }

 private:
  std::any& find(std::string_view name, const std::type_info& type) const {
    auto it = slots_.find(name);
    if (it == slots_.end()) throw std::logic_error("no buffer named '" + std::string(name) + "'");
    if (it->second->type() != type)
      throw std::logic_error("buffer '" + std::string(name) + "' holds " +
                             it->second->type().name() + ", not " + type.name());
    return *it->second;
  }
  std::map<std::string, std::unique_ptr<std::any>, std::less<>> slots_;
};

/// One step of an iteration. A stage declares the buffers it reads and writes; the pipeline
/// builds the DAG from those declarations alone, so run() must touch no other buffer.
/// A stage owns its scratch memory and reuses it from one run to the next.
class Stage {
 public:
  virtual ~Stage() = default;
  /// The name used in report.json's stage_ms and in trace.json (contract §4).
  virtual std::string name() const = 0;
  virtual std::vector<std::string> reads() const = 0;
  virtual std::vector<std::string> writes() const = 0;
  /// Whether run() is called in this run of the graph, decided from the buffers the stage
  /// reads (their values are final when it is asked). A stage that says no is skipped: it
  /// writes nothing, so its buffers keep the values they had. A stage is also skipped, without
  /// being asked, when every earlier writer of something it reads was skipped (the Scheduler).
  virtual bool should_run(const BufferStore& buffers) const { return true; }
  /// Reads (among reads()) that do not make the stage skip when no earlier writer of them ran:
  /// the stage then sees the value the buffer kept, and tells from its other reads whether it
  /// is this run's (the stage that joins the branches of a choice, only one of which ran).
  virtual std::vector<std::string> optional_reads() const { return {}; }
  virtual void run(BufferStore& buffers) = 0;
};

/// Another stage under its own name, run only when a condition holds: for a stage that one graph
/// uses twice (the second tier's view configurations, roadmap update and path search), or one
/// that runs only in some iterations. It declares what `inner` declares, plus `condition_reads`,
/// the buffers `condition` looks at (and nothing else). `inner` must outlive it.
class GatedStage final : public Stage {
 public:
  using Condition = std::function<bool(const BufferStore&)>;
  GatedStage(std::string name, Stage& inner, std::vector<std::string> condition_reads,
             Condition condition)
      : name_(std::move(name)), inner_(&inner), condition_reads_(std::move(condition_reads)),
        condition_(std::move(condition)) {}
  std::string name() const override { return name_; }
  std::vector<std::string> reads() const override {
    std::vector<std::string> r = inner_->reads();
    r.insert(r.end(), condition_reads_.begin(), condition_reads_.end());
    return r;
  }
  std::vector<std::string> writes() const override { return inner_->writes(); }
  std::vector<std::string> optional_reads() const override { return inner_->optional_reads(); }
  bool should_run(const BufferStore& buffers) const override {
    return condition_(buffers) && inner_->should_run(buffers);
  }
  void run(BufferStore& buffers) override { inner_->run(buffers); }

 private:
  std::string name_;
  Stage* inner_;
  std::vector<std::string> condition_reads_;
  Condition condition_;
};

}  // namespace insitu
