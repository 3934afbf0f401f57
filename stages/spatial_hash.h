#pragma once
/// @file
/// CellHash: an open-addressing hash from cubic grid cells to a uint32 (a point index), the voxel
/// hash behind IntegrateStage's duplicate test and TargetStage's merge of near-duplicates.
/// Internal to those stages (not a kernel: it allocates as it grows).

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

namespace insitu {

/// The cell (floor(p / cell_m) per axis) of a point, packed as a 63-bit key: 21 bits per axis,
/// offset by 2^20, so cells within +-2^20 of the origin (+-2 km at 2 mm) are distinct. Points
/// farther out are clamped to the outermost cells (still correct as a hash, just slower).
struct CellIndex {
  double inverse_cell_m = 1.0;

  explicit CellIndex(double cell_m = 1.0) : inverse_cell_m(1.0 / cell_m) {}

  Eigen::Vector3i cell_of(const float* p) const {
    Eigen::Vector3i c;
    for (int a = 0; a < 3; ++a) {
      const double v = std::floor(static_cast<double>(p[a]) * inverse_cell_m);
      c[a] = v < -1048575.0 ? -1048575 : (v > 1048575.0 ? 1048575 : static_cast<int>(v));
    }
    return c;
  }
  static std::uint64_t key(int i, int j, int k) {
    return (static_cast<std::uint64_t>(i + (1 << 20)) << 42) |
           (static_cast<std::uint64_t>(j + (1 << 20)) << 21) |
           static_cast<std::uint64_t>(k + (1 << 20));
  }
  static std::uint64_t key(const Eigen::Vector3i& c) { return key(c.x(), c.y(), c.z()); }
};

/// Key -> value map with linear probing; capacity a power of two, at most half full. Key and
/// value share a slot (one cache line visit per probe).
class CellHash {
 public:
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

  /// Empties the map, keeping (and if needed growing) its memory for `expected` keys.
  void clear(std::size_t expected = 0) {
    std::size_t capacity = 16;
    while (capacity < 2 * expected) capacity *= 2;
    if (capacity < slots_.size()) capacity = slots_.size();
    slots_.assign(capacity, Slot{});
    size_ = 0;
  }

  std::size_t size() const { return size_; }

  /// The value of `key`, or kNone.
  std::uint32_t find(std::uint64_t key) const {
    if (slots_.empty()) return kNone;
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t i = hash(key) & mask;; i = (i + 1) & mask) {
      const Slot& slot = slots_[i];
      if (slot.key == key) return slot.value;
      if (slot.key == kEmpty) return kNone;
    }
  }

  /// Sets the value of `key` (inserting it if absent).
  void set(std::uint64_t key, std::uint32_t value) {
    if (2 * (size_ + 1) > slots_.size()) grow();
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t i = hash(key) & mask;; i = (i + 1) & mask) {
      Slot& slot = slots_[i];
      if (slot.key == key) {
        slot.value = value;
        return;
      }
      if (slot.key == kEmpty) {
        slot = {key, value};
        ++size_;
        return;
      }
    }
  }

 private:
  static constexpr std::uint64_t kEmpty = std::numeric_limits<std::uint64_t>::max();
  struct Slot {
    std::uint64_t key = kEmpty;
    std::uint32_t value = kNone;
  };

  static std::size_t hash(std::uint64_t key) {
    // SplitMix64's finaliser: the packed keys of neighbouring cells differ in few bits.
    key ^= key >> 30;
    key *= 0xbf58476d1ce4e5b9ULL;
    key ^= key >> 27;
    key *= 0x94d049bb133111ebULL;
    key ^= key >> 31;
    return static_cast<std::size_t>(key);
  }

  void grow() {
    std::vector<Slot> old = std::move(slots_);
    slots_.assign(old.empty() ? 16 : 2 * old.size(), Slot{});
    size_ = 0;
    for (const Slot& slot : old)
      if (slot.key != kEmpty) set(slot.key, slot.value);
  }

  std::vector<Slot> slots_;
  std::size_t size_ = 0;
};

}  // namespace insitu
