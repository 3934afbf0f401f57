#pragma once
/// @file
/// Stage and BufferStore: the unit of work of an iteration and the named buffers between stages.

#include <any>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <typeinfo>
#include <vector>

namespace insitu {

/// Named, typed buffers shared by the stages of one pipeline. Every buffer is created
/// (emplace) before the scheduler runs; while it runs the map is only read, so stages on
/// different threads may look up buffers concurrently. Each buffer has at most one writer
/// stage (the DAG checks it), and readers run only after their writers have finished.
class BufferStore {
 public:
  /// Creates (or replaces) buffer `name` holding a T built from `args`.
  template <class T, class... Args>
  T& emplace(const std::string& name, Args&&... args) {
    auto slot = std::make_unique<std::any>(std::in_place_type<T>, std::forward<Args>(args)...);
    T* value = std::any_cast<T>(slot.get());
    slots_[name] = std::move(slot);
    return *value;
  }

  bool contains(const std::string& name) const { return slots_.count(name) != 0; }

  /// @throws std::logic_error if there is no such buffer or it holds another type.
  template <class T>
  T& get(const std::string& name) {
    return *std::any_cast<T>(&find(name, typeid(T)));
  }
  template <class T>
  const T& get(const std::string& name) const {
    return *std::any_cast<T>(&find(name, typeid(T)));
  }

 private:
  std::any& find(const std::string& name, const std::type_info& type) const {
    auto it = slots_.find(name);
    if (it == slots_.end()) throw std::logic_error("no buffer named '" + name + "'");
    if (it->second->type() != type)
      throw std::logic_error("buffer '" + name + "' holds " + it->second->type().name() +
                             ", not " + type.name());
    return *it->second;
  }
  std::map<std::string, std::unique_ptr<std::any>> slots_;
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
