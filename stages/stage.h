#pragma once
/// @file
/// Stage and BufferStore: the unit of work of an iteration and the named buffers between stages.

#include <any>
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
  virtual void run(BufferStore& buffers) = 0;
};

}  // namespace insitu
